"""System tests: scenarios in the real simulator (MuJoCo + the controller), asserting what a user cares about:
it stands, it rejects pushes and comes back, it falls when it must, torques stay within limits, metrics are
complete and finite, there are no MuJoCo warnings, and a rerun with the same seed gives the same result."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from quadcrawl.sim.runner import RunOptions, run_scenario
from quadcrawl.sim.scenario import apply_overrides, load_scenario
from quadcrawl.sim.world import World

SCENARIOS = Path(__file__).parent / "scenarios"
TORQUE_LIMIT_NM = 150.0

METRIC_KEYS = {
    "scenario", "seed", "robot", "perception", "success", "fell", "goal_reached", "time_to_goal_s",
    "distance_m", "mean_speed_mps", "sim_time_s", "wall_time_s", "realtime_factor", "controller_tick_us",
    "touchdowns", "reflexes", "final_pose", "max_torque_ratio", "com_tracking_rms_m", "grf_tracking_rms_n",
    "min_stability_margin_m", "warnings",
}  # fmt: skip
# no goal; no shin sensors (reflexes.shin is null then)
NULLABLE = {"goal_reached", "time_to_goal_s", "reflexes.step", "reflexes.height", "reflexes.shin", "safe_stop"}
NULLABLE |= {"perception", "height_map_wall_share"}  # null when blind
NULLABLE |= {f"height_map_scan_us.{k}" for k in ("median", "p99", "max")}


def _numbers(d: dict, prefix: str = ""):
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            yield from _numbers(v, key + ".")
        elif isinstance(v, bool) or isinstance(v, str | list):
            continue
        else:
            yield key, v


@pytest.fixture(scope="module")
def stand(tmp_path_factory):
    out = tmp_path_factory.mktemp("stand")
    scn = load_scenario("stand")
    assert scn.duration_s == 10.0
    return run_scenario(scn, RunOptions(out_dir=out)), out


@pytest.fixture(scope="module")
def push_lateral():
    return run_scenario(load_scenario("push-lateral"), RunOptions(write_log=False))


@pytest.fixture(scope="module")
def push_longitudinal():
    return run_scenario(load_scenario("push-longitudinal"), RunOptions(write_log=False))


# -- stand -------------------------------------------------------------------------------------------------
def test_stand_succeeds(stand) -> None:
    m = stand[0].metrics
    assert m["fell"] is False
    assert m["success"] is True
    assert m["sim_time_s"] == pytest.approx(10.0, abs=1e-6)
    assert m["com_tracking_rms_m"] < 0.01
    assert 0.0 < m["max_torque_ratio"] <= 1.0
    assert m["warnings"] == [], m["warnings"]
    assert m["goal_reached"] is None and m["time_to_goal_s"] is None
    assert abs(m["final_pose"]["x"]) < 0.01 and abs(m["final_pose"]["y"]) < 0.01
    assert abs(m["final_pose"]["yaw_deg"]) < 1.0
    assert m["min_stability_margin_m"] > 0.2  # CoM well inside the four-foot support polygon
    assert m["grf_tracking_rms_n"] < 50.0


def test_stand_metrics_complete_and_finite(stand) -> None:
    m = stand[0].metrics
    missing = METRIC_KEYS - set(m)
    assert not missing, f"missing metrics keys: {sorted(missing)}"
    assert set(m["controller_tick_us"]) >= {"median", "p99", "max"}
    assert set(m["reflexes"]) >= {"step", "height"}
    assert set(m["final_pose"]) >= {"x", "y", "yaw_deg"}
    assert (m["scenario"], m["seed"], m["robot"], m["perception"]) == ("stand", 0, "hyq", None)  # null: blind
    for key, value in _numbers(m):
        if key in NULLABLE:
            continue
        assert isinstance(value, int | float), (key, value)
        assert math.isfinite(value), (key, value)
    for key in ("controller_tick_us", "trunk_tick_us", "impedance_tick_us", "physics_step_us"):
        assert m[key]["median"] <= m[key]["p99"] <= m[key]["max"], key
    assert m["touchdowns"] == 0
    assert not any("MuJoCo warning" in w for w in m["warnings"])


def test_stand_outputs_written(stand) -> None:
    res, out = stand
    on_disk = json.loads((out / "metrics.json").read_text())
    assert on_disk == json.loads(json.dumps(res.metrics))
    log = np.load(out / "log.npz")
    np.testing.assert_array_equal(log["com"], res.series["com"])


def test_stand_series_within_limits(stand) -> None:
    s = stand[0].series
    n = len(s["t"])
    assert n == pytest.approx(10.0 * 250, abs=2)  # one sample per trunk tick
    for key, value in s.items():
        assert np.all(np.isfinite(value)), key
    assert np.max(np.abs(s["tau"])) <= TORQUE_LIMIT_NM
    settled = s["t"] > 0.5
    assert s["contacts"][settled].all()  # all four feet stay in contact (estimated GRF > threshold)
    assert np.max(np.abs(s["rpy"][settled, :2])) < np.deg2rad(2.0)
    np.testing.assert_allclose(s["grf_true"][settled].sum(axis=1)[:, 2], 86.774 * 9.81, rtol=0.05)
    assert np.all(s["dist_force"] == 0.0)


# -- pushes --------------------------------------------------------------------------------------------------
@pytest.mark.parametrize(("which", "axis"), [("push_lateral", 1), ("push_longitudinal", 0)])
def test_push_rejected_and_recovered(which, axis, request) -> None:
    res = request.getfixturevalue(which)
    m, s = res.metrics, res.series
    assert m["fell"] is False and m["success"] is True
    assert m["warnings"] == [], m["warnings"]
    assert m["max_torque_ratio"] <= 1.0
    assert "disturbance" in m
    t, dev = s["t"], s["com"] - s["com_des"]
    # the push acts: 100 N along the axis in its window [2.0, 2.3) s, zero outside (a sample at time t holds
    # the force of the physics step that ended at t; one tick of slack at each edge, see the xfail below)
    during = (t > 2.002) & (t < 2.299)
    assert during.sum() >= 70
    np.testing.assert_allclose(s["dist_force"][during, axis], 100.0)
    outside = (t < 1.999) | (t > 2.303)
    assert np.all(s["dist_force"][outside] == 0.0)
    # the trunk moves with the push (more than 1 mm, in the push's direction) ... (with the observer's
    # compensation, eq. 37, it moves 8.5 mm with the lateral push and swings back 11 mm after it as the
    # estimate decays; without it 22 mm and 12 mm)
    window = (t >= 2.0) & (t <= 3.0)
    assert dev[window][:, axis].max() > 1e-3
    assert np.linalg.norm(dev[window], axis=1).max() < 0.03
    # ... and returns within 1 cm of the reference after it
    assert np.linalg.norm(dev[t >= 5.0], axis=1).max() < 0.01
    assert np.max(np.abs(s["tau"])) <= TORQUE_LIMIT_NM


def test_push_starts_on_its_tick() -> None:
    """The push of push-lateral (t = 2.0 s, 0.3 s) acts on exactly the physics steps 2000..2299."""
    scn = load_scenario("push-lateral")
    world = World(scn, np.zeros(12))
    active = []
    for _ in range(2400):
        world.step(np.zeros(12))  # the robot's motion does not matter for the timing
        active.append(world.disturbances.last_force_in_world[1] != 0.0)
    ticks = np.flatnonzero(active)
    assert len(ticks) == 300
    assert (ticks[0], ticks[-1]) == (2000, 2299)


def test_push_lasts_its_duration() -> None:
    world = World(load_scenario("push-lateral"), np.zeros(12))
    active = []
    for _ in range(2400):
        world.step(np.zeros(12))
        active.append(world.disturbances.last_force_in_world[1] != 0.0)
    ticks = np.flatnonzero(active)
    assert len(ticks) == 300 and np.all(np.diff(ticks) == 1)
    assert 2000 <= ticks[0] <= 2001


def test_strong_push_makes_it_fall() -> None:
    """2000 N held 0.5 s: the fall is detected (fell True, success False, the run stops early)."""
    scn = load_scenario(str(SCENARIOS / "strong-lateral-push.toml"))
    m = run_scenario(scn, RunOptions(write_log=False)).metrics
    assert m["fell"] is True
    assert m["success"] is False
    assert m["sim_time_s"] < scn.duration_s
    assert any(w.startswith("fell:") for w in m["warnings"])


# -- determinism and noise --------------------------------------------------------------------------------
def test_same_seed_same_run() -> None:
    scn = apply_overrides(load_scenario("push"), duration_s=3.0, seed=3)
    a = run_scenario(scn, RunOptions(write_log=False))
    b = run_scenario(scn, RunOptions(write_log=False))
    assert a.metrics["final_pose"] == b.metrics["final_pose"]
    assert a.metrics["com_tracking_rms_m"] == b.metrics["com_tracking_rms_m"]
    assert a.metrics["grf_tracking_rms_n"] == b.metrics["grf_tracking_rms_n"]
    for key in ("com", "tau", "grf_true"):
        np.testing.assert_array_equal(a.series[key], b.series[key], err_msg=key)


NOISY = [
    "sensors.base_pos_noise_std_m=0.002",
    "sensors.base_vel_noise_std_mps=0.01",
    "sensors.base_ori_noise_std_rad=0.002",
    "sensors.gyro_noise_std_radps=0.01",
    "sensors.joint_pos_noise_std_rad=0.0005",
    "sensors.joint_vel_noise_std_radps=0.01",
    "sensors.joint_torque_noise_std_nm=0.5",
]


def test_stands_with_sensor_noise() -> None:
    scn = apply_overrides(load_scenario("stand"), duration_s=3.0, sets=NOISY)
    assert scn.sensors.base_pos_noise_std_m == 0.002
    res = run_scenario(scn, RunOptions(write_log=False))
    m = res.metrics
    assert m["fell"] is False and m["success"] is True
    assert m["com_tracking_rms_m"] < 0.01
    assert m["max_torque_ratio"] <= 1.0
    assert not any("MuJoCo warning" in w for w in m["warnings"])
    # the noise reaches the controller: the run differs from the noiseless one
    clean = run_scenario(apply_overrides(load_scenario("stand"), duration_s=0.2), RunOptions(write_log=False))
    assert not np.array_equal(res.series["tau"][:50], clean.series["tau"][:50])


@pytest.mark.slow
def test_push_full_scenario() -> None:
    m = run_scenario(load_scenario("push"), RunOptions(write_log=False)).metrics
    assert m["fell"] is False and m["success"] is True and m["warnings"] == []


@pytest.mark.slow
def test_stand_long_with_noise() -> None:
    scn = apply_overrides(load_scenario("stand"), duration_s=30.0, sets=NOISY)
    m = run_scenario(scn, RunOptions(write_log=False)).metrics
    assert m["fell"] is False and m["success"] is True
    assert m["com_tracking_rms_m"] < 0.01
