"""The README's Python API example runs as written, and the documents it points at exist in the repository."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def _api_example() -> str:
    section = README.split("## Python API", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```python\n(.*?)```", section, flags=re.S)
    assert len(blocks) == 1, "the Python API section holds one example"
    return blocks[0]


def test_the_python_api_example_runs(capsys: pytest.CaptureFixture[str]) -> None:
    code = _api_example()
    namespace: dict = {"__name__": "readme_example"}
    exec(compile(code, "README.md (Python API)", "exec"), namespace)  # noqa: S102 - our own README
    out = capsys.readouterr().out
    assert "PlannerStatus(" in out and "CoM height" in out
    controller = namespace["controller"]
    assert controller.planner.status.touchdowns >= 1  # the loop crawled (the course's 5 s, a few steps)
    assert namespace["metrics"]["fell"] is False


def test_the_readme_points_at_documents_in_the_repository() -> None:
    links = re.findall(r"\]\(([^)#]+)\)", README)
    assert links, "the README links its documents"
    for link in links:
        if not link.startswith("http"):
            assert (ROOT / link).is_file(), link
    assert "DESIGN.md" not in README  # the contract's documents live in the repository: docs/
    for doc in ("docs/scenario.md", "docs/parameters.md", "docs/metrics.md"):
        assert doc in README


def test_every_metric_of_a_run_is_documented() -> None:
    from quadcrawl import RunOptions, apply_overrides, load_scenario, run_scenario

    metrics = run_scenario(apply_overrides(load_scenario("push"), duration_s=1.0), RunOptions(write_log=False)).metrics
    doc = (ROOT / "docs" / "metrics.md").read_text()
    missing = [key for key in metrics if f"`{key}`" not in doc]
    assert not missing, f"metrics.json keys missing from docs/metrics.md: {missing}"
