# Set-up and entry points. `make demo` and `make test` each create .venv and install everything first.
PYTHON ?= python3
VENV := .venv
STAMP := $(VENV)/.installed-stamp

.PHONY: demo test test-all lint bench clean

# uv (Astral's installer, from PyPI) resolves and installs the ~80 wheels in about 10 s where pip takes
# about 75 s; where uv cannot be installed, pip does the same job.
$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	if $(VENV)/bin/python -m pip install --quiet uv; then \
	  $(VENV)/bin/python -m uv pip install --quiet --python $(VENV)/bin/python -e ".[test]"; \
	else \
	  $(VENV)/bin/python -m pip install --quiet -e ".[test]"; \
	fi
	touch $(STAMP)

demo: $(STAMP)  ## HyQ crosses the template course of Fig. 2 blind, with a video at 2x speed: runs/demo/video.mp4
	$(VENV)/bin/quadcrawl run template --video --video-speed 2 --out runs/demo

test: $(STAMP)  ## the CI suite: everything but the long simulations marked slow
	$(VENV)/bin/python -m pytest -m "not slow" -q -n auto

test-all: $(STAMP)  ## every test, long simulations included
	$(VENV)/bin/python -m pytest -q -n auto

lint: $(STAMP)
	$(VENV)/bin/ruff check src tests benchmarks

bench: $(STAMP)
	$(VENV)/bin/quadcrawl bench

clean:
	rm -rf $(VENV) runs .pytest_cache
