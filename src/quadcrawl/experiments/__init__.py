"""Reproductions of the paper's figures and tables: a registry of named experiments.

Each experiment module defines one `Experiment` (``EXPERIMENT``) whose ``run(out_dir)`` writes its plots and
returns an `ExperimentResult`; `run_experiment` gives it a folder ``out_dir/<name>/`` and writes
``numbers.json`` there. An experiment whose full run is long also has a ``quick`` variant (shortened runs, the
same measurements; ``quadcrawl experiment NAME --quick`` and ``quadcrawl report --quick`` use it): its numbers
show that the pipeline works, they are not the paper's comparison. Experiment modules import only numpy at
module level (matplotlib inside ``run``), so importing this registry stays cheap.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

from quadcrawl.errors import QuadcrawlError

__all__ = ["EXPERIMENTS", "Experiment", "ExperimentResult", "get_experiment", "run_experiment"]


@dataclass(frozen=True)
class ExperimentResult:
    """What an experiment measured, next to what the paper reports.

    numbers: measured values (JSON-serialisable: floats, ints, bools, strings, lists, dicts);
    paper: the paper's values or claims for comparison (strings allowed);
    files: paths of the plots / JSON the experiment wrote;
    passed: whether the reproduction meets its own check, None where there is no pass/fail criterion.
    """

    name: str
    numbers: dict
    paper: dict
    files: list[str] = field(default_factory=list)
    passed: bool | None = None
    summary: str = ""


@dataclass(frozen=True)
class Experiment:
    """A named reproduction: ``run(out_dir)`` writes its files under ``out_dir`` (which exists); ``quick``, where
    given, is the same experiment on shortened runs (None: ``run`` is already cheap and serves both)."""

    name: str
    description: str
    run: Callable[[Path], ExperimentResult]
    quick: Callable[[Path], ExperimentResult] | None = None


# Imported after the classes above: each experiment module imports them from this (partly initialised) package.
from quadcrawl.experiments import compensation as _compensation  # noqa: E402
from quadcrawl.experiments import disturbance_bodies as _disturbance_bodies  # noqa: E402
from quadcrawl.experiments import observer as _observer  # noqa: E402
from quadcrawl.experiments import perception_quality as _perception_quality  # noqa: E402
from quadcrawl.experiments import rescheduling as _rescheduling  # noqa: E402
from quadcrawl.experiments import stairs as _stairs  # noqa: E402
from quadcrawl.experiments import terrain_estimation as _terrain_estimation  # noqa: E402

EXPERIMENTS: dict[str, Experiment] = {
    e.name: e
    for e in (
        _rescheduling.EXPERIMENT,
        _terrain_estimation.EXPERIMENT,
        _stairs.EXPERIMENT,
        _perception_quality.EXPERIMENT,
        _observer.EXPERIMENT,
        _compensation.EXPERIMENT,
        _disturbance_bodies.WHEELBARROW,
        _disturbance_bodies.PULL,
    )
}


def get_experiment(name: str) -> Experiment:
    """The registered experiment called ``name``; QuadcrawlError naming the available ones otherwise."""
    try:
        return EXPERIMENTS[name]
    except KeyError:
        names = ", ".join(sorted(EXPERIMENTS)) or "none"
        raise QuadcrawlError(f"experiment {name!r}: unknown (available: {names})") from None


def run_experiment(name: str, out_dir: Path | str, quick: bool = False) -> ExperimentResult:
    """Run experiment ``name`` (its ``quick`` variant where ``quick`` and it has one) in ``out_dir/name/``
    (created) and write ``numbers.json`` there.

    numbers.json holds name, numbers, paper, files (relative to that folder where possible), passed, summary
    and quick (whether the shortened variant ran). The returned result lists numbers.json among its files.
    """
    exp = get_experiment(name)
    folder = Path(out_dir) / exp.name
    folder.mkdir(parents=True, exist_ok=True)
    shortened = quick and exp.quick is not None
    result = (exp.quick if shortened else exp.run)(folder)
    json_path = folder / "numbers.json"
    files = [*result.files, str(json_path)]

    def _rel(p: str) -> str:
        try:
            return str(Path(p).relative_to(folder))
        except ValueError:
            return p

    payload = {
        "name": result.name,
        "numbers": result.numbers,
        "paper": result.paper,
        "files": [_rel(p) for p in files],
        "passed": result.passed,
        "summary": result.summary,
        "quick": shortened,
    }
    json_path.write_text(json.dumps(payload, indent=2, allow_nan=False) + "\n")
    return replace(result, files=files)
