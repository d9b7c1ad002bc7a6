"""Sensor faults: their injection in the simulator, the controller's checks of its readings (non-finite, absurd,
frozen) and what replaces a bad reading, the fuzzed controller, and closed-loop runs: short faults ridden
through to the goal, long ones ending in a safe stop that does not fall, no false positive in nominal runs."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from quadcrawl import RunOptions, load_scenario, run_scenario
from quadcrawl.cli import main
from quadcrawl.config import SIM_DT, ControllerParams
from quadcrawl.controller import build_controller
from quadcrawl.estimation.sensor_check import FREEZE_REPEATS, SIGNALS, SensorCheck, stance_leg_velocity
from quadcrawl.interface import Command, JointReadings, PlannerOutput, Sensors
from quadcrawl.planning.safe_stop import (
    LANDING_DEPTH_M,
    LANDING_TIME_S,
    SEARCH_DEPTH_M,
    SETTLE_TIME_S,
    SafeStopPlanner,
    stance_plane,
)
from quadcrawl.sim.faults import SIGNAL_FIELDS, FaultInjector
from quadcrawl.sim.scenario import FreezeFault, NanFault, builtin_scenarios, parse_scenario, scenario_to_dict
from quadcrawl.sim.world import FALL_HEIGHT_M
from synthetic import synthetic_state

POSTURE = np.array([-0.2, 0.7, -1.4, -0.2, 0.7, -1.4, -0.2, -0.7, 1.4, -0.2, -0.7, 1.4])
TRUNK_DT = 0.004  # [s]


def moving_sensors(t: float, foot_forces: bool = True) -> Sensors:
    """A synthetic robot whose joints and trunk move smoothly (every reading changes from tick to tick)."""
    w = 2.0 * math.pi * 0.5  # [rad/s]
    phase = np.arange(12) * 0.3
    yaw = 0.1 * math.sin(w * t)
    quat = np.array([0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)])
    gyro = np.array([0.0, 0.0, 0.1 * w * math.cos(w * t)])
    return Sensors(
        t=t,
        joint_pos=POSTURE + 0.1 * np.sin(w * t + phase),
        joint_vel=0.1 * w * np.cos(w * t + phase),
        joint_torque=20.0 * np.cos(w * t + phase),
        imu_quat_xyzw=quat,
        imu_angvel_in_base=gyro,
        base_pos_in_world=np.array([0.1 * t, 0.0, 0.6 + 0.01 * math.sin(w * t)]),
        base_quat_xyzw=quat.copy(),
        base_linvel_in_base=np.array([0.1, 0.0, 0.01 * w * math.cos(w * t)]),
        base_angvel_in_base=gyro.copy(),
        foot_force_in_world=np.tile([0.0, 0.0, 200.0], (4, 1)) + math.sin(w * t) if foot_forces else None,
    )


def still_sensors(t: float) -> Sensors:
    """A synthetic robot standing perfectly still: every reading the same at every tick, velocities zero."""
    zero = np.zeros(3)
    return dataclasses.replace(
        moving_sensors(0.0), t=t, joint_vel=np.zeros(12), base_linvel_in_base=zero, base_angvel_in_base=zero
    )


# -- the scenario's faults ------------------------------------------------------------------------------
def test_faults_parse_and_round_trip() -> None:
    data = {
        "name": "f",
        "duration_s": 1.0,
        "faults": [
            {"type": "nan", "signal": "base_pose", "t": 10, "duration_s": 0.01},
            {"type": "freeze", "signal": "imu", "t": 20.0, "duration_s": 0.5},
        ],
    }
    s = parse_scenario(data, "x")
    assert s.faults == (NanFault("base_pose", 10.0, 0.01), FreezeFault("imu", 20.0, 0.5))
    assert parse_scenario(scenario_to_dict(s), "x") == s


def test_every_fault_signal_is_injectable_and_checked() -> None:
    # the height map is checked by the controller (stale or empty: no map, blind), not by the sensor checks
    assert set(SIGNAL_FIELDS) == {*SIGNALS, "height_map"}
    fields = {f.name for f in dataclasses.fields(Sensors)}
    assert all(set(names) <= fields for names in SIGNAL_FIELDS.values())


# -- injection -------------------------------------------------------------------------------------------
def _feed(injector: FaultInjector, duration_s: float) -> list[Sensors | JointReadings]:
    """The readings of a 1 kHz loop (full sensors every 4th tick) through ``injector``."""
    out = []
    for k in range(int(round(duration_s / SIM_DT))):
        s = moving_sensors(k * SIM_DT)
        if k % 4 == 0:
            out.append(injector.sensors(s))
        else:
            out.append(injector.joints(JointReadings(s.t, s.joint_pos, s.joint_vel)))
    return out


def test_injection_hits_exactly_the_fault_window() -> None:
    faults = [
        NanFault("joint_positions", 0.1, 0.05),
        NanFault("base_twist", 0.2, 0.05),
        NanFault("foot_forces", 0.3, 0.02),
    ]
    inj = FaultInjector(faults)
    readings = _feed(inj, 0.4)
    # joint positions: every 1 kHz reading in [0.1, 0.15), full and encoder ones alike; base twist: trunk ticks
    assert inj.counts == [50, 13, 5]
    for r in readings:
        assert np.isnan(r.joint_pos).all() == (0.1 <= r.t < 0.15 - 1e-9), r.t
        assert np.isnan(r.joint_pos).any() == np.isnan(r.joint_pos).all()
        assert not np.isnan(r.joint_vel).any()
        if isinstance(r, Sensors):
            assert np.isnan(r.base_linvel_in_base).all() == (0.2 <= r.t < 0.25 - 1e-9)
            assert np.isnan(r.base_angvel_in_base).all() == (0.2 <= r.t < 0.25 - 1e-9)
            assert np.isnan(r.foot_force_in_world).all() == (0.3 <= r.t < 0.32 - 1e-9)
            assert not np.isnan(r.base_pos_in_world).any() and not np.isnan(r.joint_torque).any()


def test_freeze_repeats_the_last_reading_before_its_start() -> None:
    inj = FaultInjector([FreezeFault("joint_velocities", 0.1005, 0.03), FreezeFault("base_pose", 0.1, 0.02)])
    readings = _feed(inj, 0.2)
    last_before = moving_sensors(0.100)  # the 1 kHz reading at t = 0.100 is the last before 0.1005
    for r in readings:
        if 0.1005 <= r.t < 0.1305 - 1e-9:
            np.testing.assert_array_equal(r.joint_vel, last_before.joint_vel)
        else:
            np.testing.assert_array_equal(r.joint_vel, moving_sensors(r.t).joint_vel)
        if isinstance(r, Sensors) and 0.1 <= r.t < 0.12 - 1e-9:
            np.testing.assert_array_equal(r.base_pos_in_world, moving_sensors(0.096).base_pos_in_world)
    assert inj.counts == [30, 5]


def test_no_fault_no_copy() -> None:
    inj = FaultInjector([NanFault("imu", 5.0, 0.1)])
    s = moving_sensors(0.1)
    assert inj.sensors(s) is s


# -- the checks ------------------------------------------------------------------------------------------
def _check_run(source, duration_s: float, check: SensorCheck | None = None, corrupt=None):
    """Drive a SensorCheck at 1 kHz from ``source(t)``; ``corrupt(s)`` may change each reading. Returns the
    check and the list of (t, checked sensors) of the trunk ticks and (t, q, qd) of every tick."""
    check = check or SensorCheck(POSTURE, TRUNK_DT)
    trunk, joints = [], []
    for k in range(int(round(duration_s / SIM_DT))):
        s = source(k * SIM_DT)
        if corrupt is not None:
            s = corrupt(s)
        if k % 4 == 0:
            out = check.check(s)
            trunk.append((s.t, out))
            joints.append((s.t, out.joint_pos, out.joint_vel))
        else:
            q, qd = check.check_joints(JointReadings(s.t, s.joint_pos, s.joint_vel))
            joints.append((s.t, q, qd))
    return check, trunk, joints


def test_good_readings_pass_unchanged() -> None:
    check, trunk, _ = _check_run(moving_sensors, 0.5)
    assert check.events == [] and check.bad_signals == ()
    assert all(out is moving_sensors(t) or out.t == t for t, out in trunk)


def test_a_robot_standing_still_is_never_frozen() -> None:
    check, _, _ = _check_run(still_sensors, 1.0)
    assert check.events == []


@pytest.mark.parametrize(
    ("signal", "value", "reason"),
    [
        ("base_pose", ("base_pos_in_world", np.array([np.nan, 0.0, 0.6])), "base position not finite"),
        ("base_pose", ("base_pos_in_world", np.array([0.0, 0.0, 1e12])), "base position absurd"),
        ("base_pose", ("base_pos_in_world", np.array([3.0, 0.0, 0.6])), "base position jumped"),
        ("base_pose", ("base_quat_xyzw", np.array([0.0, 0.0, 0.0, 2.0])), "quaternion of norm 2"),
        ("base_twist", ("base_linvel_in_base", np.array([np.inf, 0.0, 0.0])), "linear velocity not finite"),
        ("base_twist", ("base_angvel_in_base", np.array([0.0, 1e3, 0.0])), "angular velocity absurd"),
        ("imu", ("imu_quat_xyzw", np.zeros(4)), "quaternion of norm 0"),
        ("joint_positions", ("joint_pos", np.full(12, 100.0)), "joint positions absurd"),
        ("joint_velocities", ("joint_vel", np.full(12, -np.inf)), "joint velocities not finite"),
        ("joint_torques", ("joint_torque", np.full(12, 1e9)), "joint torques absurd"),
        ("foot_forces", ("foot_force_in_world", np.full((4, 3), np.nan)), "foot forces not finite"),
    ],
)
def test_bad_readings_are_seen_and_replaced(signal: str, value, reason: str) -> None:
    field, bad = value

    def corrupt(s: Sensors) -> Sensors:
        return dataclasses.replace(s, **{field: bad}) if 0.2 <= s.t < 0.21 else s

    check, trunk, joints = _check_run(moving_sensors, 0.3, corrupt=corrupt)
    (event,) = check.events
    assert event.signal == signal and event.reason.startswith(reason), event
    assert event.t_start == pytest.approx(0.2) and event.t_end == pytest.approx(
        0.212 if field != "joint_pos" and field != "joint_vel" else 0.21
    )
    for t, out in trunk:
        for f in (
            "base_pos_in_world",
            "base_quat_xyzw",
            "base_linvel_in_base",
            "joint_pos",
            "joint_vel",
            "joint_torque",
        ):
            x = getattr(out, f)
            assert np.isfinite(x).all() and np.linalg.norm(x) < 1e3, (t, f)
    assert all(np.isfinite(q).all() and np.isfinite(qd).all() for _, q, qd in joints)
    assert check.expired(0.3, 0.02) is None  # over: nothing left bad


def test_joint_positions_are_integrated_and_velocities_differentiated_while_bad() -> None:
    def corrupt(s: Sensors) -> Sensors:
        if 0.2 <= s.t < 0.3:
            return dataclasses.replace(s, joint_pos=np.full(12, np.nan))
        if 0.5 <= s.t < 0.6:
            return dataclasses.replace(s, joint_vel=np.full(12, np.nan))
        return s

    _, _, joints = _check_run(moving_sensors, 0.7, corrupt=corrupt)
    for t, q, qd in joints:
        truth = moving_sensors(t)
        # Euler integration of a 0.1 rad, 0.5 Hz sine over 0.1 s: error below 1e-4 rad; the backward difference
        # of the 1 kHz positions: below 2e-3 rad/s
        np.testing.assert_allclose(q, truth.joint_pos, atol=1e-4)
        np.testing.assert_allclose(qd, truth.joint_vel, atol=2e-3)


def test_a_frozen_reading_is_seen_while_the_joints_move() -> None:
    frozen = moving_sensors(0.196)

    def corrupt(s: Sensors) -> Sensors:
        return (
            dataclasses.replace(s, imu_quat_xyzw=frozen.imu_quat_xyzw, imu_angvel_in_base=frozen.imu_angvel_in_base)
            if 0.2 <= s.t < 0.3
            else s
        )

    check = SensorCheck(POSTURE, TRUNK_DT)
    _check_run(moving_sensors, 0.2 + FREEZE_REPEATS * TRUNK_DT, check, corrupt)  # up to the third repetition
    assert check.bad_signals == ("imu",)
    (event,) = check.events
    assert event.reason == "imu frozen" and event.t_start == pytest.approx(0.2)  # from its first repetition
    assert check.expired(0.2 + 0.02, 0.02) is not None and check.expired(0.2 + 0.016, 0.02) is None


def test_frozen_joint_positions_are_replaced_by_the_integrated_velocities() -> None:
    def corrupt(s: Sensors) -> Sensors:
        return dataclasses.replace(s, joint_pos=moving_sensors(0.2).joint_pos) if 0.2 <= s.t < 0.4 else s

    check, _, joints = _check_run(moving_sensors, 0.5, corrupt=corrupt)
    (event,) = check.events
    assert (event.signal, event.reason) == ("joint_positions", "joint positions frozen")
    assert event.t_start == pytest.approx(0.204) and event.t_end == pytest.approx(0.4)
    for t, q, _ in joints:
        if t >= 0.204 + FREEZE_REPEATS * TRUNK_DT:  # seen: the integrated velocities from then on
            np.testing.assert_allclose(q, moving_sensors(t).joint_pos, atol=2e-3)


def test_the_encoders_give_the_base_velocity_from_the_stance_feet() -> None:
    feet = np.array([[0.4, 0.3, 0.0], [0.4, -0.3, 0.0], [-0.4, 0.3, 0.0], [-0.4, -0.3, 0.0]])
    v_true = np.array([0.1, -0.05, 0.02])
    # a state whose base velocity is wrong by (v_true - 0): the feet then seem to move at -v_true, except the
    # swinging one (RH), which really moves
    feet_vel = np.tile(-v_true, (4, 1))
    feet_vel[3] += [0.5, 0.0, 0.3]
    st = synthetic_state(0.0, feet, feet_vel, np.zeros((4, 3)), [0.0, 0.0, 0.6])
    fixed = stance_leg_velocity(st, np.array([True, True, True, False]))
    np.testing.assert_allclose(fixed.com_vel, v_true)
    np.testing.assert_allclose(fixed.feet_vel[:3], 0.0, atol=1e-12)
    np.testing.assert_allclose(fixed.feet_vel[3], [0.5, 0.0, 0.3], atol=1e-12)


# -- the safe stop planner -------------------------------------------------------------------------------
def _stop_with_rh_in_swing(params: ControllerParams) -> tuple[np.ndarray, PlannerOutput, SafeStopPlanner]:
    """A safe stop begun at t = 1 s with the RH foot in swing 10 cm up and moving forwards: the stance feet
    (4, 3), the crawl's last output and the stop."""
    ctrl = build_controller(params)
    feet = np.array([[0.4, 0.3, 0.0], [0.4, -0.3, 0.0], [-0.4, 0.3, 0.0], [-0.3, -0.3, 0.1]])
    ctrl.planner.reset(np.array([0.0, 0.0, 0.6]), 0.0, feet)
    plan = ctrl.planner.update(
        0.0, synthetic_state(0.0, feet, np.zeros((4, 3)), np.zeros((4, 3)), [0, 0, 0.6]), Command()
    )
    # the RH foot in swing 10 cm up and moving forwards
    plan = dataclasses.replace(
        plan,
        stance=np.array([True, True, True, False]),
        load_scale=np.array([1.0, 0.5, 1.0, 0.0]),
        feet_pos=np.vstack([feet[:3], [-0.3, -0.3, 0.1]]),
        feet_vel=np.array([[0.0, 0.0, 0.0]] * 3 + [[0.4, 0.0, -0.2]]),
    )
    return feet, plan, SafeStopPlanner(ctrl.planner, 1.0, plan, params, contacts_trusted=lambda: True)


def test_safe_stop_lands_the_swing_foot_and_rests_the_trunk_over_the_stance_feet() -> None:
    feet, plan, stop = _stop_with_rh_in_swing(ControllerParams())
    st = synthetic_state(1.0, feet, np.zeros((4, 3)), np.zeros((4, 3)), [0, 0, 0.6])
    st = dataclasses.replace(st, contacts=np.array([True, True, True, False]))
    out0 = stop.update(1.0, st, Command(vx=0.1))
    np.testing.assert_allclose(out0.feet_pos[3], [-0.3, -0.3, 0.1])  # starts where the swing was
    np.testing.assert_allclose(out0.trunk.com_pos, plan.trunk.com_pos)  # and where the trunk reference was
    assert out0.load_scale[1] == pytest.approx(0.5) and not out0.stance[3]
    end = stop.update(1.0 + SETTLE_TIME_S, st, Command(vx=0.1))
    centroid = feet[:3, :2].mean(axis=0)
    np.testing.assert_allclose(end.trunk.com_pos[:2], centroid, atol=1e-12)
    np.testing.assert_allclose(end.trunk.com_vel, 0.0, atol=1e-12)
    a, b, c = stance_plane(feet[:3])
    x, y = -0.3 + 0.5 * 0.4 * LANDING_TIME_S, -0.3  # braked over the descent
    landed = stop.update(1.0 + LANDING_TIME_S, st, Command())
    np.testing.assert_allclose(landed.feet_pos[3], [x, y, a + b * x + c * y - LANDING_DEPTH_M], atol=1e-12)
    np.testing.assert_allclose(landed.feet_vel[3], 0.0, atol=1e-12)
    # no ground found by then: it searches on downwards at the searching speed, at most SEARCH_DEPTH_M
    depth = min((SETTLE_TIME_S - LANDING_TIME_S) * 0.15, SEARCH_DEPTH_M)
    np.testing.assert_allclose(end.feet_pos[3], landed.feet_pos[3] - [0.0, 0.0, depth], atol=1e-12)
    np.testing.assert_allclose(end.feet_pos[:3], feet[:3])  # the stance feet stay
    np.testing.assert_array_equal(end.load_scale[:3], 1.0)
    assert not end.stance[3]  # not yet in contact
    touched = dataclasses.replace(st, grf=np.tile([0.0, 0.0, 30.0], (4, 1)))
    for k in range(4):
        out = stop.update(1.0 + SETTLE_TIME_S + 0.004 * (k + 1), touched, Command())
    assert out.stance[3] and 0.0 < out.load_scale[3] < 1.0  # joined, its load ramping up
    held = stop.update(1.0 + SETTLE_TIME_S + 0.5, touched, Command())
    np.testing.assert_allclose(held.feet_pos[3], out.feet_pos[3])  # and held where it found the ground
    assert held.load_scale[3] == 1.0 and (held.feet_vel == 0.0).all()
    assert out.feet_pos[3, 2] < end.feet_pos[3, 2]  # found after searching deeper than at SETTLE_TIME_S
    assert stop.status.phase == "safe_stop"


@pytest.mark.parametrize(("join_force_n", "joins"), [(15.0, True), (40.0, False)])
def test_safe_stop_joins_a_landed_foot_at_its_join_force(join_force_n: float, joins: bool) -> None:
    """A foot brought down joins the stance once its estimated normal force exceeds
    ``controller.safe_stop_join_force_n`` for a few trunk ticks: 30 N does at 15 N (HyQ's default), not at 40 N
    (the parameter scales with a robot's mass: a1's is 2.4 N)."""
    params = dataclasses.replace(ControllerParams(), safe_stop_join_force_n=join_force_n)
    feet, _, stop = _stop_with_rh_in_swing(params)
    st = synthetic_state(1.0, feet, np.zeros((4, 3)), np.zeros((4, 3)), [0, 0, 0.6])
    touched = dataclasses.replace(st, contacts=np.ones(4, dtype=bool), grf=np.tile([0.0, 0.0, 30.0], (4, 1)))
    for k in range(8):
        out = stop.update(1.0 + SETTLE_TIME_S + 0.004 * k, touched, Command())
    assert bool(out.stance[3]) is joins


# -- the controller under fuzzed readings ----------------------------------------------------------------
def test_fuzzed_readings_give_finite_torques_within_limits() -> None:
    """Episodes of bad readings (1-60 ms each, any field, NaN, inf, huge, plausible garbage or frozen) at three
    rates: every tick's torques are finite and within the actuator limits."""
    rng = np.random.default_rng(7)
    ctrl = build_controller()
    limits = ctrl.limits
    fields = [f for names in SIGNAL_FIELDS.values() for f in names]
    stops = 0
    for rate in (0.5, 5.0, 40.0):  # episodes per second and field: rare (the crawl goes on) to constant
        ctrl.reset()
        episodes: dict[str, tuple[float, int, np.ndarray | None]] = {}  # field -> (end [s], kind, frozen value)
        last: dict[str, np.ndarray] = {}
        for k in range(2500):
            t = k * SIM_DT
            s = moving_sensors(t)
            changes = {}
            for f in fields:
                if f not in episodes and rng.random() < rate * SIM_DT:
                    episodes[f] = (t + rng.uniform(0.001, 0.06), int(rng.integers(5)), last.get(f))
                if f in episodes:
                    end, kind, frozen = episodes[f]
                    if t >= end:
                        del episodes[f]
                        continue
                    shape = np.shape(getattr(s, f))
                    if kind == 0:
                        changes[f] = np.full(shape, np.nan)
                    elif kind == 1:
                        changes[f] = np.full(shape, rng.choice([np.inf, -np.inf]))
                    elif kind == 2:
                        changes[f] = rng.normal(0.0, 1e12, shape)
                    elif kind == 3:
                        changes[f] = rng.normal(0.0, 30.0, shape)  # plausible-looking garbage
                    elif frozen is not None:
                        changes[f] = frozen
            s = dataclasses.replace(s, **changes)
            last = {f: getattr(s, f) for f in fields}
            if not ctrl.needs_full_sensors:
                s = JointReadings(s.t, s.joint_pos, s.joint_vel)
            tau = ctrl.step(s, Command(vx=0.1))
            assert np.isfinite(tau).all(), (rate, k)
            assert (np.abs(tau) <= limits + 1e-9).all(), (rate, k)
        stops += ctrl.safe_stop is not None
        assert ctrl.bad_torque_ticks == 0  # the checks, not the last line, kept the torques finite
        assert len(ctrl.sensor_check.events) > 3
    assert stops >= 2  # the frequent faults stopped the crawl


# -- closed loop -----------------------------------------------------------------------------------------
def _flat(faults: list[dict], duration_s: float, goal_x: float | None, foot_forces: bool = False):
    data = scenario_to_dict(load_scenario("flat"))
    data.update(duration_s=duration_s, faults=faults)
    data["goal"] = {"x_m": goal_x} if goal_x is not None else {}
    data["sensors"] = {**data.get("sensors", {}), "foot_force_sensors": foot_forces}
    return run_scenario(parse_scenario(data, "faults-test"), RunOptions(write_log=False))


def _assert_safe_stop_holds(res, signal: str, hold_s: float = 2.5) -> None:
    m = res.metrics
    stop = m["safe_stop"]
    assert stop is not None and stop["signal"] == signal, m["safe_stop"]
    assert m["success"] is False and m["fell"] is False
    t, base, rpy, com = (res.series[k] for k in ("t", "base_pos", "rpy", "com"))
    after = t >= stop["t"]
    assert t[-1] >= stop["t"] + SETTLE_TIME_S + hold_s - 0.01  # it ran on for seconds after the stop
    assert base[after, 2].min() > FALL_HEIGHT_M + 0.2  # the trunk stays up (~0.58 m)
    assert np.degrees(np.abs(rpy[after, :2])).max() < 5.0  # and level
    rest = t >= stop["t"] + SETTLE_TIME_S + 0.5
    drift = np.linalg.norm(com[rest] - com[rest][0], axis=1).max()
    assert drift < 0.005, drift  # at rest: the CoM moves less than 5 mm over the last seconds
    assert res.metrics["touchdowns"] <= 5  # no new swing


def test_ten_ms_nans_of_every_signal_are_ridden_through_to_the_goal() -> None:
    signals = [s for s in SIGNALS]
    faults = [{"type": "nan", "signal": s, "t": 1.0 + 0.37 * i, "duration_s": 0.01} for i, s in enumerate(signals)]
    res = _flat(faults, 6.0, 0.3, foot_forces=True)
    m = res.metrics
    assert m["success"] is True and m["safe_stop"] is None, m["warnings"]
    assert sorted(e["signal"] for e in m["sensor_faults"]) == sorted(signals)  # each one seen, ridden through
    assert all(e["t_end"] - e["t_start"] < 0.02 for e in m["sensor_faults"])


@pytest.mark.parametrize(("kind", "signal", "t"), [("nan", "base_twist", 2.5), ("freeze", "joint_positions", 3.15)])
def test_long_faults_end_in_a_safe_stop_that_holds(kind: str, signal: str, t: float) -> None:
    res = _flat([{"type": kind, "signal": signal, "t": t, "duration_s": 0.5}], t + SETTLE_TIME_S + 3.0, None)
    _assert_safe_stop_holds(res, signal)


@pytest.mark.slow
@pytest.mark.parametrize("signal", SIGNALS)
def test_a_ten_ms_nan_is_ridden_through(signal: str) -> None:
    res = _flat([{"type": "nan", "signal": signal, "t": 3.15, "duration_s": 0.01}], 6.0, 0.3, foot_forces=True)
    assert res.metrics["success"] is True and res.metrics["safe_stop"] is None
    assert [e["signal"] for e in res.metrics["sensor_faults"]] == [signal]


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["nan", "freeze"])
@pytest.mark.parametrize("signal", SIGNALS)
@pytest.mark.parametrize("t", [2.8, 3.15])  # moving the body, early in a swing
def test_a_long_fault_ends_in_a_safe_stop_that_holds(kind: str, signal: str, t: float) -> None:
    faults = [{"type": kind, "signal": signal, "t": t, "duration_s": 0.5}]
    _assert_safe_stop_holds(_flat(faults, t + SETTLE_TIME_S + 3.0, None, foot_forces=True), signal)


def test_nominal_runs_see_no_fault() -> None:
    for name, duration in (("stand", 3.0), ("flat", 4.0)):
        data = scenario_to_dict(load_scenario(name))
        data["duration_s"] = duration
        m = run_scenario(parse_scenario(data, name), RunOptions(write_log=False)).metrics
        assert m["safe_stop"] is None and m["sensor_faults"] == [], (name, m["sensor_faults"])


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(builtin_scenarios()))
def test_no_false_positive_in_the_built_in_scenarios(name: str) -> None:
    data = scenario_to_dict(load_scenario(name))
    data["duration_s"] = min(data["duration_s"], 40.0)
    for dist in data.get("disturbance", []):  # a cart's loads must fall inside the (shortened) run
        if "loads" in dist:
            dist["loads"] = [load for load in dist["loads"] if load[0] < data["duration_s"]]
    m = run_scenario(parse_scenario(data, name), RunOptions(write_log=False)).metrics
    assert m["safe_stop"] is None and m["sensor_faults"] == [], m["sensor_faults"]


# -- the command line ------------------------------------------------------------------------------------
def test_cli_exit_statuses_of_faults(tmp_path, capsys, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    bad = tmp_path / "bad.toml"
    bad.write_text(
        'name = "b"\nduration_s = 1\nfaults = [{ type = "nan", signal = "height_map", t = 0.1, duration_s = 0.1 }]\n'
    )
    assert main(["run", str(bad), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "faults[0].signal" in err and "perception.mode is 'blind'" in err
    stop = tmp_path / "stop.toml"
    stop.write_text(
        'name = "s"\nduration_s = 0.3\nfaults = [{ type = "nan", signal = "imu", t = 0.1, duration_s = 0.5 }]\n'
    )
    assert main(["run", str(stop), "--quiet", "--json"]) == 1
    out = capsys.readouterr().out
    m = json.loads(out.strip().splitlines()[-1])
    assert m["safe_stop"]["signal"] == "imu" and m["safe_stop"]["t"] == pytest.approx(0.12)
