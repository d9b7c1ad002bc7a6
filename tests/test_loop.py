"""The one closed loop (sim/loop.py): two-rate sensing exactly on trunk ticks, the command read there, observers
that see every tick and can stop the run, the world's fall test, and run_scenario's metrics unchanged by the
loop's rewrite (the values recorded on main before it)."""

from __future__ import annotations

import numpy as np
import pytest

from quadcrawl.config import SIM_DT, ControllerParams
from quadcrawl.controller import build_controller
from quadcrawl.interface import Command, JointReadings, Sensors
from quadcrawl.sim.loop import ClosedLoop, FallCheck, GoalCheck, Observer
from quadcrawl.sim.runner import RunOptions, run_scenario
from quadcrawl.sim.scenario import apply_overrides, load_scenario
from quadcrawl.sim.world import FALL_HEIGHT_M, World

N_TICKS = 60  # 60 ms: 15 trunk ticks at the default decimation of 4


class _Spy:
    """Wraps the real controller; records what each step was given and whether the controller asked for the
    full sensors before it."""

    def __init__(self, ctrl) -> None:
        self.ctrl = ctrl
        self.calls: list[tuple[bool, type, Command]] = []

    @property
    def needs_full_sensors(self) -> bool:
        return self.ctrl.needs_full_sensors

    def step(self, readings, command):
        self.calls.append((self.ctrl.needs_full_sensors, type(readings), command))
        return self.ctrl.step(readings, command)


class _Counter(Observer):
    """Counts the calls and notes each tick's index, trunk flag and time."""

    def __init__(self, stop_at: int | None = None) -> None:
        self.starts = self.ends = 0
        self.ticks: list[tuple[int, bool, float]] = []
        self.stop_at = stop_at

    def on_start(self, loop) -> None:
        self.starts += 1

    def on_tick(self, loop) -> str | None:
        self.ticks.append((loop.tick, loop.trunk, loop.world.time))
        return "enough" if loop.tick == self.stop_at else None

    def on_end(self, loop) -> None:
        self.ends += 1


@pytest.fixture()
def stand():
    ctrl = build_controller(ControllerParams())
    return World(load_scenario("stand"), ctrl.posture, robot=ctrl.robot), ctrl


def test_full_sensors_and_the_command_exactly_on_trunk_ticks(stand) -> None:
    world, ctrl = stand
    spy = _Spy(ctrl)
    asked: list[float] = []

    def commands(t: float) -> Command:
        asked.append(t)
        return Command(0.05 * len(asked), 0.0, 0.0)  # a new set-point at every read

    loop = ClosedLoop(world, spy, commands)
    assert loop.run(N_TICKS * SIM_DT) is None
    dec = ctrl.params.decimation
    assert len(spy.calls) == N_TICKS
    for k, (needs_full, kind, command) in enumerate(spy.calls):
        trunk = k % dec == 0
        assert needs_full is trunk, k
        assert kind is (Sensors if trunk else JointReadings), k
        # the command source is read on trunk ticks (at the tick's start time), held in between
        assert command == Command(0.05 * (k // dec + 1), 0.0, 0.0), k
    assert asked == pytest.approx([k * SIM_DT for k in range(0, N_TICKS, dec)])
    assert len(loop.trunk_tick_s) == N_TICKS // dec
    assert len(loop.impedance_tick_s) == N_TICKS - N_TICKS // dec
    assert len(loop.physics_s) == N_TICKS and loop.wall_s > 0.0
    assert world.time == pytest.approx(N_TICKS * SIM_DT)


def test_observers_see_every_tick_in_order(stand) -> None:
    world, ctrl = stand
    a, b = _Counter(), _Counter()
    ClosedLoop(world, ctrl).run(N_TICKS * SIM_DT, [a, b])
    dec = ctrl.params.decimation
    for obs in (a, b):
        assert (obs.starts, obs.ends) == (1, 1)
        assert [k for k, _, _ in obs.ticks] == list(range(N_TICKS))
        assert [trunk for _, trunk, _ in obs.ticks] == [k % dec == 0 for k in range(N_TICKS)]
        # called after the tick's physics step
        assert [t for _, _, t in obs.ticks] == pytest.approx([(k + 1) * SIM_DT for k in range(N_TICKS)])


def test_a_stop_request_stops_the_run_after_every_observer_saw_the_tick(stand) -> None:
    world, ctrl = stand
    first, stopper, last = _Counter(), _Counter(stop_at=37), _Counter()
    loop = ClosedLoop(world, ctrl)
    assert loop.run(1.0, [first, stopper, last]) == "enough"
    assert loop.stop_reason == "enough"
    assert world.time == pytest.approx(38 * SIM_DT)
    for obs in (first, stopper, last):
        assert len(obs.ticks) == 38 and obs.ends == 1
    assert len(loop.physics_s) == 38


def test_on_end_runs_when_a_tick_raises(stand) -> None:
    world, ctrl = stand

    class _Boom(_Counter):
        def on_tick(self, loop) -> None:
            super().on_tick(loop)
            if loop.tick == 5:
                raise RuntimeError("boom")

    obs, after = _Boom(), _Counter()
    with pytest.raises(RuntimeError, match="boom"):
        ClosedLoop(world, ctrl).run(1.0, [obs, after])
    assert obs.ends == 1 and after.ends == 1 and len(after.ticks) == 5


def test_bad_duration_is_refused(stand) -> None:
    from quadcrawl.errors import QuadcrawlError

    world, ctrl = stand
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(QuadcrawlError, match="duration"):
            ClosedLoop(world, ctrl).run(bad)


class _Limp:
    """No torques: the robot collapses under its own weight."""

    needs_full_sensors = True

    def step(self, readings, command) -> np.ndarray:
        return np.zeros(12)


def test_the_fall_check_stops_a_collapsing_robot(stand) -> None:
    world, _ = stand
    assert world.fall_check() is None  # standing at the start
    fall, goal = FallCheck(), GoalCheck(x_m=-1.0, stop=False)  # behind the start: passed at the first tick
    loop = ClosedLoop(world, _Limp())
    reason = loop.run(3.0, [fall, goal])
    assert fall.fell and reason == f"fell: {fall.reason}"
    assert fall.reason.startswith("trunk ") and "above the ground" in fall.reason
    assert world.base_pos_in_world()[2] - world.ground_height_at(0.0) < FALL_HEIGHT_M
    assert world.time < 3.0 and fall.time_s == pytest.approx(world.time)
    # the goal (reached on the first tick, before the fall) counts; one reached on the fall's tick would not
    assert goal.reached and goal.reached_before(fall)
    late = GoalCheck(x_m=None)
    late.time_s = fall.time_s
    assert not late.reached_before(fall)


def test_world_answers_feet_com_and_ground(stand) -> None:
    world, ctrl = stand
    feet = world.feet_pos_in_world()
    assert feet.shape == (4, 3)
    assert np.all(np.abs(feet[:, 2] - ctrl.robot.foot_radius) < 1e-3)  # on the flat ground, z = 0
    feet[:] = 0.0  # a copy: the world is unchanged
    assert np.all(world.feet_pos_in_world()[:, 2] > 0.0)
    com = world.com_in_world()
    assert com[2] > FALL_HEIGHT_M and world.ground_height_at(float(com[0])) == 0.0


# Recorded with `quadcrawl run flat --duration 5 --json --quiet`: the loop's rewrite left c56349b's numbers
# bit-identical; the blind foothold's height by eq. (13) (a step along the plane from the lift-off foot, not
# the plane's height) then moved them by under a millimetre. MuJoCo's elliptic friction cone (was pyramidal)
# with impratio 10 (no creep of loaded feet) moved them again by 8 mm (the GRF QP's torque rows are never
# active here), the default step height of 0.13 m (was 0.10) by 2 mm. The disturbance observer (Section VIII, on
# by default: on flat ground its estimate is the models' error, ~5 N and ~2 N m RMS while crawling) with its
# compensation (eq. 37) and ZMP shift (eqs. 38-40) moved them by under 1 mm (with controller.observer.enabled =
# false they are the numbers before it, bit for bit). A change of these numbers is a change of behaviour.
FLAT_5S = {
    "final_pose": {"x": 0.4204, "y": 0.0676, "yaw_deg": -0.763},
    "touchdowns": 5,
    "com_tracking_rms_m": 0.00383,
    "grf_tracking_rms_n": 11.969,
    "max_torque_ratio": 0.7724,
    "min_stability_margin_m": 0.0549,
    "distance_m": 0.4204,
    "fell": False,
    "warnings": [],
}


def test_run_scenario_metrics_unchanged_on_flat() -> None:
    m = run_scenario(apply_overrides(load_scenario("flat"), duration_s=5.0), RunOptions(write_log=False)).metrics
    assert {k: m[k] for k in FLAT_5S} == FLAT_5S
    for key in ("controller_tick_us", "trunk_tick_us", "impedance_tick_us", "physics_step_us"):
        st = m[key]
        assert 0.0 < st["median"] <= st["p99"] <= st["max"], key
    # the trunk tick does the estimation, the planner, the QP and the IK: it costs more than the PD alone
    assert m["trunk_tick_us"]["median"] > m["impedance_tick_us"]["median"]
    assert m["controller_tick_us"]["max"] == max(m["trunk_tick_us"]["max"], m["impedance_tick_us"]["max"])


class _FakeViewer:
    """Stands in for MuJoCo's passive viewer window: open for ``open_syncs`` redraws, then closed."""

    def __init__(self, open_syncs: int) -> None:
        self.syncs, self.open_syncs, self.closed = 0, open_syncs, False

    def is_running(self) -> bool:
        return self.syncs < self.open_syncs

    def sync(self) -> None:
        self.syncs += 1

    def close(self) -> None:
        self.closed = True


def test_the_viewer_paces_at_real_time_and_closing_it_stops_the_run(stand, monkeypatch) -> None:
    import mujoco.viewer

    from quadcrawl.sim.render import VIEWER_FPS, PassiveViewer

    world, ctrl = stand
    fake = _FakeViewer(open_syncs=1000)
    monkeypatch.setattr(mujoco.viewer, "launch_passive", lambda model, data: fake)
    loop = ClosedLoop(world, ctrl)
    assert loop.run(0.3, [PassiveViewer()]) is None
    assert fake.closed
    assert loop.wall_s >= 0.3 - 0.002  # simulated time never runs ahead of the wall clock
    assert 0.3 * VIEWER_FPS * 0.5 <= fake.syncs <= 0.3 * VIEWER_FPS * 1.5 + 1  # redrawn at about VIEWER_FPS

    fake = _FakeViewer(open_syncs=3)
    monkeypatch.setattr(mujoco.viewer, "launch_passive", lambda model, data: fake)
    assert ClosedLoop(world, ctrl).run(10.0, [PassiveViewer()]) == "viewer closed"
    assert fake.closed and world.time < 1.0
