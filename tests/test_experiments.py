"""The experiment registry and the Fig. 12 rescheduling reproduction."""

from __future__ import annotations

import json

import pytest

from quadcrawl.errors import QuadcrawlError
from quadcrawl.experiments import EXPERIMENTS, Experiment, get_experiment, run_experiment


def test_registry_lists_rescheduling():
    assert "rescheduling" in EXPERIMENTS
    exp = get_experiment("rescheduling")
    assert isinstance(exp, Experiment)
    assert exp.name == "rescheduling" and exp.description


def test_unknown_experiment_names_the_available_ones():
    with pytest.raises(QuadcrawlError, match="no-such-figure") as info:
        get_experiment("no-such-figure")
    for name in EXPERIMENTS:
        assert name in str(info.value)
    with pytest.raises(QuadcrawlError):
        run_experiment("no-such-figure", "unused")


@pytest.fixture(scope="module")
def rescheduling_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("experiments")
    return out, run_experiment("rescheduling", out)


def test_rescheduling_writes_png_and_numbers(rescheduling_run):
    out, result = rescheduling_run
    folder = out / "rescheduling"
    png = folder / "rescheduling.png"
    assert png.is_file() and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    data = json.loads((folder / "numbers.json").read_text())
    assert set(data) >= {"numbers", "paper", "passed", "summary"}
    assert data["numbers"] == result.numbers
    assert data["passed"] is True and result.passed is True
    assert str(png) in result.files


@pytest.mark.parametrize("case, duration_new", [("fast", 0.7), ("slow", 1.5)])
def test_rescheduling_is_position_continuous_and_reaches_target(rescheduling_run, case, duration_new):
    _, result = rescheduling_run
    n = result.numbers[case]
    target = result.numbers["original"]["target_m"]
    assert n["duration_new_s"] == duration_new
    assert n["position_jump_m"] < 1e-9  # eq. (20): same point at the switch
    assert n["final_position_m"] == pytest.approx(target, abs=1e-9)
    assert n["final_velocity_mps"] == pytest.approx(0.0, abs=1e-9)
    # A shorter phase must move faster after the switch, a longer one slower.
    if duration_new < 1.0:
        assert n["velocity_after_switch_mps"] > n["velocity_before_switch_mps"]
    else:
        assert n["velocity_after_switch_mps"] < n["velocity_before_switch_mps"]
