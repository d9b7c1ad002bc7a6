"""System tests of the blind crawl (Sections III and IV) in the real simulator: it walks where it is told
(forward, sideways, backward, turning), at the commanded speed, on ramps and steps, without falling,
within torque limits and with the CoM inside the support triangle; it idles on a zero command. A rerun giving
the same result is tests/test_determinism.py's, pushes while crawling tests/test_pushes.py's. The long runs are
marked ``slow``."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from rough_courses import ramp_start, run_course  # benchmarks/ (pytest pythonpath)

from quadcrawl import ClosedLoop, World, build_controller, parse_scenario, scenario_commands
from quadcrawl.sim.loop import FallCheck
from quadcrawl.sim.runner import RunOptions, RunResult, run_scenario
from quadcrawl.sim.scenario import apply_overrides, load_scenario

V_SET = 0.1  # [m/s] the flat scenario's set-point
SPEED_TOL = 0.15  # relative


def run(name: str, duration_s: float | None = None, sets: tuple[str, ...] = ()) -> RunResult:
    scn = apply_overrides(load_scenario(name), duration_s=duration_s, sets=list(sets))
    return run_scenario(scn, RunOptions(write_log=False))


def steady_speed_x(res: RunResult) -> float:
    """Least-squares slope [m/s] of the base x over the second half of the run."""
    t, x = res.series["t"], res.series["base_pos"][:, 0]
    half = t >= 0.5 * t[-1]
    return float(np.polyfit(t[half], x[half], 1)[0])


def turned_deg(res: RunResult) -> float:
    """Yaw turned [deg] over the run, from the unwrapped yaw series (final_pose wraps to (-180, 180])."""
    yaw = np.unwrap(res.series["rpy"][:, 2])
    return float(np.degrees(yaw[-1] - yaw[0]))


def assert_healthy(m: dict) -> None:
    assert m["fell"] is False, m["warnings"]
    assert m["max_torque_ratio"] <= 1.0
    assert m["min_stability_margin_m"] is not None and m["min_stability_margin_m"] > 0.0
    assert not any("mujoco" in w.lower() for w in m["warnings"]), m["warnings"]


# -- default subset (short) ------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def flat20() -> RunResult:
    return run("flat", 20.0)


def test_flat_crawls_forward_without_falling(flat20: RunResult) -> None:
    m = flat20.metrics
    assert_healthy(m)
    assert m["sim_time_s"] == pytest.approx(20.0, abs=1e-6)  # neither fell nor stopped early
    assert m["final_pose"]["x"] > 1.2
    assert abs(m["final_pose"]["y"]) < 0.2
    assert abs(m["final_pose"]["yaw_deg"]) < 5.0
    assert m["touchdowns"] >= 15
    assert m["com_tracking_rms_m"] < 0.02
    assert m["warnings"] == [], m["warnings"]


def test_flat_steady_state_speed_tracks_the_set_point(flat20: RunResult) -> None:
    v = steady_speed_x(flat20)
    assert v == pytest.approx(V_SET, rel=SPEED_TOL)


def test_flat_outputs_are_finite(flat20: RunResult) -> None:
    for key in ("base_pos", "rpy", "tau", "com", "com_des"):
        assert np.all(np.isfinite(flat20.series[key])), key
    for key in ("distance_m", "mean_speed_mps", "max_torque_ratio", "com_tracking_rms_m"):
        assert math.isfinite(flat20.metrics[key]), key


def test_stand_idles_on_a_zero_command() -> None:
    m = run("stand").metrics
    assert m["fell"] is False
    assert m["touchdowns"] == 0  # the crawl planner stayed in IDLE
    assert math.hypot(m["final_pose"]["x"], m["final_pose"]["y"]) < 0.01
    assert abs(m["distance_m"]) < 0.01


def test_zero_command_after_motion_ends_standing_still(tmp_path: Path) -> None:
    path = tmp_path / "stop.toml"
    path.write_text(
        'name = "stop"\nduration_s = 12.0\ncommand = { schedule = [[0.0, 0.1, 0.0, 0.0], [6.0, 0.0, 0.0, 0.0]] }\n',
        encoding="utf-8",
    )
    res = run_scenario(load_scenario(str(path)), RunOptions(write_log=False))
    m = res.metrics
    assert_healthy(m)
    assert m["sim_time_s"] == pytest.approx(12.0, abs=1e-6)
    assert m["touchdowns"] >= 4  # it did walk first
    t, pos = res.series["t"], res.series["base_pos"]
    assert pos[-1, 0] > 0.3
    last = t >= t[-1] - 3.0
    x_last = pos[last, 0]
    assert x_last.max() - x_last.min() < 0.02  # no more steps (a step moves the base by ~5 cm)
    y_last = pos[last, 1]
    assert y_last.max() - y_last.min() < 0.02


# -- slow: full scenarios ----------------------------------------------------------------------------------------
@pytest.mark.slow
def test_flat_full() -> None:
    m = run("flat").metrics
    assert_healthy(m)
    assert m["success"] is True
    assert m["mean_speed_mps"] == pytest.approx(V_SET, rel=SPEED_TOL)
    assert abs(m["final_pose"]["yaw_deg"]) < 5.0


@pytest.mark.slow
def test_sideways() -> None:
    res = run("sideways")
    m = res.metrics
    assert_healthy(m)
    assert m["final_pose"]["y"] >= 1.4
    assert abs(m["final_pose"]["x"]) < 0.3
    yaw = np.degrees(np.unwrap(res.series["rpy"][:, 2]))
    assert np.ptp(yaw) < 5.0  # 2.4 deg measured; 17.3 deg on main at 6e70be0


def test_sideways_keeps_its_heading() -> None:
    """Sideways at 0.1 m/s: Fig. 4's yaw rule seen facing the way of travel keeps the trunk within a few degrees of
    its heading (2.5 deg peak to peak measured). The robot's own hind-to-front lines tilt while one pair has stepped
    and the other not: on main at 6e70be0 the trunk swung 25.5 deg peak to peak in these 16 s."""
    res = run("sideways", 16.0, ("command.vy=0.1",))
    assert_healthy(res.metrics)
    yaw = np.degrees(np.unwrap(res.series["rpy"][:, 2]))
    assert np.ptp(yaw) < 4.0
    assert res.metrics["final_pose"]["y"] >= 1.3


def test_diagonal_keeps_its_heading() -> None:
    """0.1 m/s at 45 deg off the heading (vx = vy): Fig. 4's rule takes the CoM's path across the travel out of
    the feet, so it does not tilt the lines (1.4 deg peak to peak and 0.2 deg off the heading after the first 4
    s, no height reflex). On ceb34fb the lines through the feet themselves tilted one way after
    one pair had stepped and the other way after the other: 10.3 deg peak to peak, 5.9 deg off on average, and
    the feet, planned at the heading, met their workspace's edge (4 height reflexes on flat ground)."""
    res = run("stand", 16.0, ("command.vx=0.0707", "command.vy=0.0707"))
    m = res.metrics
    assert_healthy(m)
    assert m["reflexes"]["height"] == 0 and m["reflexes"]["slip"] == 0
    yaw = np.degrees(np.unwrap(res.series["rpy"][:, 2]))
    settled = yaw[len(yaw) // 4 :]
    assert np.ptp(settled) < 4.0 and abs(float(np.mean(settled))) < 2.0
    assert m["final_pose"]["x"] >= 0.9 and m["final_pose"]["y"] >= 0.9  # 1.04 m and 1.14 m


@pytest.mark.slow
@pytest.mark.parametrize("yaw_deg", [40.0, 30.0])
def test_vision_stairs_climbed_diagonally(yaw_deg: float) -> None:
    """``stairs`` (vision, stair mode) crossed with the trunk turned 40 and 30 deg from the flight, the set-point
    turned back so the robot goes along it: 86.9 and 84.8 s to the goal (session 11). On ceb34fb the trunk swung
    34-60 deg on the flight, rolled 10-18 deg, and it fell turned by 45 and 30 deg (at 2.8 m and 7.2 m). Near 45
    deg it is on a knife's edge (the README: 4 of 7 headings from 30 to 50 deg reach the goal, before and after
    the reach check of the body motions, not the same 4), so the test runs two headings that both versions climb."""
    a = math.radians(yaw_deg)
    sets = (f"start.yaw_deg={yaw_deg}", f"command.vx={0.1 * math.cos(a):.4f}", f"command.vy={-0.1 * math.sin(a):.4f}")
    m = run("stairs", None, sets).metrics
    assert m["success"] is True and m["fell"] is False, m["warnings"]


@pytest.mark.slow
def test_turn_in_place() -> None:
    res = run("turn")
    m = res.metrics
    assert_healthy(m)
    assert turned_deg(res) >= 128.0  # 0.08 rad/s for 40 s is 183 deg
    assert math.hypot(m["final_pose"]["x"], m["final_pose"]["y"]) < 0.5


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(3))
def test_ramp_from_perturbed_starts(seed: int) -> None:
    """Blind up and down 22 deg from a perturbed start (x, y +-2 cm, heading +-2 deg, CoM margin 5-7 cm, step
    height 9-12 cm: benchmarks/rough_courses.py, ``ramp_start``). On 6b3c848 the nominal run fell on the
    descent and so did some of these; body motions timed inside the friction cone, MuJoCo's elliptic cone with
    hard friction, the torque rows and the step reflex's joint-limit check took them all to the foot."""
    m = run_course(ramp_start(seed))
    assert m["success"] is True and m["fell"] is False, m["warnings"]
    assert m["min_stability_margin_m"] > 0.0
    # the feed-forward stays within the QP's torque rows; the impedance's feedback on top clips a few ticks
    # (measured 1.30, 1.30, 1.58 on seeds 0-2 at step heights of 11-15 cm): a guard, not the limit
    assert m["max_torque_ratio"] <= 2.0
    assert m["reflexes"]["step"] <= 4  # no reflex storm (each reflex starting the next: 220 before the fix)


@pytest.mark.slow
def test_step() -> None:
    m = run("step").metrics
    assert m["success"] is True, m["warnings"]
    assert m["fell"] is False


@pytest.mark.slow
def test_speed_change_reschedules() -> None:
    m = run("speed-change").metrics
    assert m["fell"] is False, m["warnings"]
    assert m["reschedules"] >= 1
    # 1.0 on 6b3c848, whose refused reschedulings left every later body motion 0.70 s long (the old set-point's);
    # with the new set-point's 0.46 s the body motion after the reversal at 44.9 s asks RH's HFE for 1.25x its
    # limit for ~30 ms. Torque limits in the GRF QP are the next issue's.
    assert m["max_torque_ratio"] <= 1.3


def test_backward_at_the_forward_speed() -> None:
    """Backwards at flat's 0.1 m/s, the sequence turned with the travel (RF, RH, LF, LH's cycle). With the forward
    sequence (main at 6e70be0) the CoM targets sat near the hind feet's edge while a front leg swung, the front
    feet carried 6-50 N, slipped, and HyQ fell at 12.1 s."""
    m = run("stand", 16.0, ("command.vx=-0.1",)).metrics
    assert_healthy(m)
    assert m["final_pose"]["x"] <= -1.2
    assert m["reflexes"]["slip"] == 0


def test_a_set_point_faster_than_the_crawl_is_clipped_to_its_largest_speed() -> None:
    """0.3 m/s, twice flat's, is clipped to the crawl's 0.15 m/s (``set_point_speed_max_mps``) and the metrics say
    so. Unclipped with the old 0.8 s cycle floor, the phases were shorter than HyQ can step: in 16 s 0.76 m, 17 slips,
    4 step reflexes, torques clipped on 719 ticks (ratio 2.32). Sideways, 0.15 m/s asks for a cycle under the 2 s
    floor: walked at the floor, with the rate planned in the warnings."""
    m = run("stand", 16.0, ("command.vx=0.3",)).metrics
    assert m["fell"] is False and m["reflexes"]["slip"] == 0 and m["reflexes"]["step"] == 0
    assert m["max_torque_ratio"] <= 1.0  # 0.92 measured
    assert m["final_pose"]["x"] >= 1.9  # 2.10 m measured
    assert any("0.300 m/s clipped to this robot's largest crawl speed 0.150 m/s" in w for w in m["warnings"])
    m = run("stand", 6.0, ("command.vx=0.0", "command.vy=0.3")).metrics
    assert m["fell"] is False
    assert any("faster than the crawl steps: planned at (0 m/s, 0.131 m/s, 0 rad/s)" in w for w in m["warnings"])


@pytest.mark.slow
def test_a_fast_turn_in_place_is_turned_at_the_fastest_cycle() -> None:
    """0.5 rad/s in place: with the old 0.8 s floor HyQ slipped 40 times and fell in 30 s."""
    res = run("turn", 30.0, ("command.yaw_rate=0.5",))
    assert_healthy(res.metrics)
    assert res.metrics["reflexes"]["slip"] == 0
    assert turned_deg(res) >= 180.0


def test_blind_stairs_climbed_backwards() -> None:
    """stairs-blind facing away from the flight, at -0.1 m/s: the step reflex feels for the risers along the travel
    (the swing frame's X turned with it). With the base's X (main at 6e70be0) no impact of a leading hind foot was
    answered as frontal, and HyQ fell at 21.9 s on the second step."""
    m = run("stairs-blind", 80.0, ("start.yaw_deg=180", "command.vx=-0.1")).metrics
    assert m["success"] is True and m["fell"] is False, m["warnings"]
    assert m["reflexes"]["step"] >= 1  # 2 measured, each impact of a hind foot on a riser
    assert m["max_torque_ratio"] <= 1.5  # 1.27 measured


def test_blind_stairs_answer_every_riser_with_the_paper_apex() -> None:
    """``stairs-blind`` with the paper's fixed apex at 10 cm (no raise after a climbed rise): the feet meet the
    risers again and again, and each impact is answered (4 step reflexes measured, 38.9 s to the goal). At the
    defaults the raised apex clears most risers and one reflex is left. On 6b3c848 the planner's ``in_reflex``
    was set and never cleared: the first reflex was the run's only one."""
    sets = ("controller.rise_memory_swings=0", "controller.stepping.step_height_m=0.10")
    m = run("stairs-blind", None, sets).metrics
    assert m["success"] is True and m["fell"] is False, m["warnings"]
    assert m["reflexes"]["step"] >= 3


@pytest.mark.slow
@pytest.mark.parametrize("name", ["stairs", "template"])
def test_courses_crawled_backwards(name: str) -> None:
    """The vision stairs (up and down, stair mode) and the template course facing away from the goal, at -0.1 m/s:
    87.8 and 106.9 s to the goal (forwards 89.5 and 110.7 s). On main at 6e70be0 both fell (41.3 s: the stair mode
    looked for the flight along the heading, 0.6 m behind the trunk; 39.1 s)."""
    m = run(name, None, ("start.yaw_deg=180", "command.vx=-0.1")).metrics
    assert m["success"] is True and m["fell"] is False, m["warnings"]


@pytest.mark.slow
def test_walks_in_every_direction_in_turn() -> None:
    """Forward, left, backward, right and forward again at 0.1 m/s, 12 s each: the sequence turns at the first
    touchdown after each change (four times), and every leg of the run is healthy. The forward sequence walked
    sideways at 0.1 m/s slipped 15-17 times and clipped torques on 100-293 ticks in 40 s."""
    table = {
        "name": "four-ways",
        "duration_s": 60.0,
        "command": {
            "schedule": [
                [0.0, 0.1, 0.0, 0.0],
                [12.0, 0.0, 0.1, 0.0],
                [24.0, -0.1, 0.0, 0.0],
                [36.0, 0.0, -0.1, 0.0],
                [48.0, 0.1, 0.0, 0.0],
            ]
        },
    }
    scn = parse_scenario(table, source="test")
    ctrl = build_controller(scn.controller_params)
    world = World(scn, ctrl.posture, robot=ctrl.robot)
    fall = FallCheck()
    ClosedLoop(world, ctrl, scenario_commands(scn, ctrl)).run(scn.duration_s, [fall])
    assert not fall.fell, fall.reason
    planner = ctrl.planner
    assert planner.sequence_changes == 4  # left, backward, right, forward (none at the start)
    paper = ctrl.params.sequence
    assert planner.travel_quadrant == 0 and planner.sm.sequence in {paper[i:] + paper[:i] for i in range(4)}
    assert planner.slip.count <= 2


@pytest.mark.slow
def test_backward() -> None:
    m = run("stand", 30.0, ("command.vx=-0.05",)).metrics  # stand: the flat ground without a goal
    assert_healthy(m)
    assert m["final_pose"]["x"] <= -1.0


def test_flat_ground_triggers_no_reflex(flat20: RunResult) -> None:
    """On flat ground nothing hits the swing foot and no search nears the workspace limit: a reflex count
    above zero would be a false positive of the detectors."""
    assert flat20.metrics["reflexes"]["step"] == 0
    assert flat20.metrics["reflexes"]["height"] == 0
    assert flat20.metrics["reflexes"]["slip"] == 0  # the contact's stick-slip chatter is not a slip
    # the shin sensors are on and nothing but the ground touches a shin: with the 13 cm swing apex, the end of
    # LF's shin cylinder beside the foot grazed the ground (0.2 mm) at one touchdown in 20 s
    assert flat20.metrics["reflexes"]["shin"] <= 2


@pytest.mark.slow
def test_step_down_uses_the_height_reflex() -> None:
    m = run("step").metrics
    assert m["success"] is True
    assert m["reflexes"]["height"] >= 1


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_template_course_blind(seed: int) -> None:
    m = run_seed("template", seed)
    assert m["success"] is True, m["warnings"]


@pytest.mark.slow
def test_stones_field_blind() -> None:
    m = run("stones").metrics
    assert m["success"] is True, m["warnings"]


def run_seed(name: str, seed: int) -> dict:
    from quadcrawl.sim.runner import RunOptions, run_scenario
    from quadcrawl.sim.scenario import apply_overrides, load_scenario

    return run_scenario(apply_overrides(load_scenario(name), seed=seed), RunOptions(write_log=False)).metrics


@pytest.mark.slow
def test_blind_stairs_need_the_step_reflex() -> None:
    """Section V-C: with the step reflex HyQ climbs 4 steps of 11 cm blind; without it, and with the paper's
    fixed swing apex (ours raises it once a foot has climbed a rise: then HyQ gets up without the reflex too),
    it does not get up."""
    on = run("stairs-blind").metrics
    assert on["success"] is True, on["warnings"]
    assert on["reflexes"]["step"] >= 1
    off = run("stairs-blind", sets=("controller.step_reflex=false", "controller.rise_memory_swings=0")).metrics
    assert off["success"] is False
    assert off["reflexes"]["step"] == 0
