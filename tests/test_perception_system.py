"""The height map in the closed loop: a vision run, the height_map faults (fall back to blind), the metrics."""

from __future__ import annotations

import numpy as np
import pytest

from quadcrawl.controller import build_controller
from quadcrawl.sim.loop import ClosedLoop, FallCheck, Observer, scenario_commands
from quadcrawl.sim.runner import RunOptions, run_scenario
from quadcrawl.sim.scenario import parse_scenario
from quadcrawl.sim.world import World


def _flat(duration_s: float, **extra) -> dict:
    return {
        "name": "flat-vision",
        "duration_s": duration_s,
        "command": {"vx": 0.1},
        "perception": {"mode": "vision"},
        **extra,
    }


class _Views(Observer):
    """(t, whether the planner got a map, its use) on every trunk tick."""

    def on_start(self, loop):
        self.rows = []

    def on_tick(self, loop):
        if loop.trunk:
            v = loop.controller.map_view
            self.rows.append((loop.world.time, v is not None, v.use if v is not None else None))
        return None


def _run(data: dict):
    scenario = parse_scenario(data, "test")
    p = scenario.perception
    ctrl = build_controller(scenario.controller_params, perception_mode=p.mode, map_age_s=p.map_age_s)
    world = World(scenario, ctrl.posture, robot=ctrl.robot)
    views, fall = _Views(), FallCheck()
    ClosedLoop(world, ctrl, scenario_commands(scenario)).run(scenario.duration_s, [views, fall])
    return ctrl, world, np.array([(t, got) for t, got, _ in views.rows]), fall


def test_vision_run_on_flat_ground_walks_with_the_map_and_measures_it():
    m = run_scenario(parse_scenario(_flat(8.0), "test"), RunOptions(write_log=False)).metrics
    assert not m["fell"] and m["success"]
    assert m["distance_m"] > 0.5
    assert m["perception"]["mode"] == "vision" and m["perception"]["switches"] == 0
    # a perfect map of flat ground: the touchdown residuals are the feet's sinking into MuJoCo's soft contact
    assert m["perception"]["map_error_rms_m"] < 0.01
    assert m["warnings"] == []


def test_a_frozen_map_goes_stale_and_the_planner_steps_blind_until_it_updates():
    fault = {"type": "freeze", "signal": "height_map", "t": 2.0, "duration_s": 2.0}
    ctrl, world, views, fall = _run(_flat(5.0, faults=[fault]))
    assert not fall.fell
    t, got = views[:, 0], views[:, 1].astype(bool)
    assert got[(t > 0.05) & (t < 2.0)].all()  # a fresh map from the first scan on
    # frozen at t = 2 with the scan of t = 1.9: stale once older than 0.1 s (a scan period) + the 0.5 s timeout
    assert got[(t > 2.0) & (t < 2.4)].all()
    assert not got[(t > 2.51) & (t < 4.0)].any()
    assert got[t > 4.01].all()  # the fault over: the next delivered map is fresh
    assert ctrl.safe_stop is None  # a stale map is no reason to stop: blind stepping goes on
    assert ctrl.stale_map_ticks == pytest.approx((4.0 - 2.5) * 250, abs=30)


def test_a_nan_map_is_no_map():
    fault = {"type": "nan", "signal": "height_map", "t": 1.0, "duration_s": 1.0}
    ctrl, world, views, fall = _run(_flat(2.5, faults=[fault]))
    t, got = views[:, 0], views[:, 1].astype(bool)
    assert not got[(t >= 1.0) & (t < 2.0)].any()
    assert got[t > 2.01].all()
    assert ctrl.stale_map_ticks == pytest.approx(250, abs=2)
    assert not fall.fell


def test_metrics_perception_null_when_blind_and_degradation_warned():
    data = {"name": "b", "duration_s": 0.3, "perception": {"mode": "blind", "noise_std_m": 0.02, "offset_m": 0.05}}
    m = run_scenario(parse_scenario(data, "test"), RunOptions(write_log=False)).metrics
    assert m["perception"] is None
    assert "perception is blind: perception.noise_std_m, perception.offset_m had no effect" in m["warnings"]


def test_auto_measures_an_offset_map_before_using_it_and_registers_it_away():
    data = _flat(8.0)
    data["perception"] = {"mode": "auto", "offset_m": 0.08}
    ctrl, world, views, fall = _run(data)
    q = ctrl.map_quality
    t, got = views[:, 0], views[:, 1].astype(bool)
    assert not got[t < 0.2].any()  # blind until the stance feet have checked min_scans maps
    assert got[t > 1.0].all()
    assert q.use == "full" and q.switches == 1  # blind -> full once, then full
    assert q.bias_m == pytest.approx(0.08, abs=0.005)  # measured by the stance feet
    assert q.rms_all_m == pytest.approx(0.08, abs=0.01)  # the map's own error, for the metrics
    assert q.rms_recent_m < 0.01  # after the re-registration
    assert not fall.fell


def test_auto_without_registration_drops_an_offset_map_before_using_it():
    data = _flat(3.0)
    data["perception"] = {"mode": "auto", "offset_m": 0.08}
    data["controller"] = {"perception_quality": {"register_vertically": False}}
    ctrl, world, views, fall = _run(data)
    assert ctrl.map_quality.use == "blind" and ctrl.map_quality.switches == 0
    assert not views[:, 1].astype(bool).any()  # the map was never used
    assert not fall.fell


def test_a_degraded_map_run_is_bit_identical_when_repeated():
    from quadcrawl.sim.metrics import without_wall_clock

    data = _flat(3.0)
    data["perception"] = {
        "mode": "auto",
        "noise_std_m": 0.01,
        "drift_m_per_step": 0.01,
        "xy_drift_m_per_step": 0.005,
        "dropout": 0.1,
        "latency_s": 0.1,
    }
    data["terrain"] = [{"type": "stones", "x": 0.3, "length": 1.0, "width": 1.0, "count": 20, "diameter": [0.03, 0.06]}]
    runs = [run_scenario(parse_scenario(data, "test"), RunOptions(write_log=False)).metrics for _ in range(2)]
    assert runs[0]["perception"]["map_error_rms_m"] is not None
    assert without_wall_clock(runs[0]) == without_wall_clock(runs[1])
