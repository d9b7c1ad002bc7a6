"""Vision stepping and the stair mode in closed loop (MuJoCo): HyQ on the paper's 14 cm x 48 cm stairs."""

from __future__ import annotations

import pytest

from quadcrawl.experiments.stairs import StairsCourse, run_stairs
from quadcrawl.sim.runner import RunOptions, run_scenario
from quadcrawl.sim.scenario import load_scenario


def test_two_steps_of_14_cm_with_vision_and_the_stair_mode() -> None:
    """Two steps up from x = 0.6 m to the top, at the defaults (stair mode auto): reached; every foothold came
    from the map, the stair mode was on, and every swing foot passed every edge."""
    course = StairsCourse(rise=0.14, tread=0.48, count=2, x_up=0.6, down=False, goal_after_m=0.3)
    m, edges, ctrl = run_stairs(course, "vision", "auto")
    assert m["success"] and not m["fell"], m["warnings"]
    counts = ctrl.planner.vision_counts
    assert counts["fallbacks"] == 0 and counts["full"] >= m["touchdowns"] - 1  # the swing in flight at the end
    assert counts["stair_body_motions"] > 0
    clearances = edges.clearances()["up"]
    assert len(clearances) >= 6 and min(clearances) > -0.01  # (a foot lower than the edge would be stuck on it)


@pytest.mark.slow
def test_the_stairs_scenario_reaches_its_goal() -> None:
    """`quadcrawl run stairs`: 4 up, a landing, 4 down, goal past the bottom (90 s measured, 6 step reflexes).
    Blind on the same stairs fell on the first steps with the ZMP shift clamped at 0.15 m (x = 1.1 m) and
    reached the goal with the 0.02 m clamp: what blind does here is measured (experiment stairs), not pinned."""
    scn = load_scenario("stairs")
    m = run_scenario(scn, RunOptions(write_log=False)).metrics
    assert m["success"] and m["perception"]["mode"] == "vision", m["warnings"]
    assert m["reflexes"]["step"] <= 12


@pytest.mark.slow
@pytest.mark.parametrize("dy", [0.0, 0.003])
def test_a_turning_flight_where_a_front_foot_meets_the_next_nose_from_below(dy: float) -> None:
    """benchmarks/stairs_courses.py's course 1209 (five rises of 12.2 cm turning 75.8 deg left, full map), from its
    start and from 3 mm to its left: both fell on afad88f (at 33.0 s and 37.0 s). A front foot swung diagonally up
    the turn met the next nose from below just after its apex; the impact, scheduled for the next swing, left the
    leg pushing under the nose for 0.5 s, and the trunk was dragged back until a hind foot slid off its tread.
    With ``step_reflex.pushed_down_reflex`` the reflex starts at once (46.1 s and 46.5 s measured)."""
    from seeded_runs import run_table
    from stairs_courses import stairs_course

    table = stairs_course(1209)
    table["start"]["position"][1] = round(table["start"]["position"][1] + dy, 4)
    m = run_table(table)
    assert m["success"] is True and m["fell"] is False, m["warnings"]


@pytest.mark.slow
def test_flights_stepped_down_with_the_trunk_lowered() -> None:
    """benchmarks/stairs_courses.py's course 1000 (four rises of 16 cm, treads of 40-50 cm, up and down, full map,
    0.056 m/s) fell on the descent at ccd6a3a (97.6 s): a front foot stepping down to the next tread was 0.89 m
    from its hip (HyQ's leg reaches 0.765 m). The full pitch stepping down saved it, but then 1120 (three rises of
    15.8 cm on 42 cm treads) fell with its hind HFE at the stop. With ``vision.stair_descent_lowering`` both reach
    their goals (154.0 s and 117.4 s measured)."""
    from seeded_runs import run_table
    from stairs_courses import stairs_course

    for seed in (1000, 1120):
        m = run_table(stairs_course(seed))
        assert m["success"] is True and m["fell"] is False, (seed, m["warnings"])


@pytest.mark.slow
def test_a_turning_flight_where_a_front_foot_lands_short_after_a_missed_reflex() -> None:
    """benchmarks/stairs_courses.py's course 1341 (five rises of 15.3 cm on 41.3 cm treads turning 69.5 deg left,
    full map, 0.088 m/s) fell at 47 s on 9ddd5ce: a front foot's missed reflex left it 21 cm short of its foothold,
    the trunk moved on through three swings, and at the leg's next lift-off its HFE stood at the stop. With
    ``step_reflex.missed_restep_fraction`` the leg swings again at once and the course reaches its goal (63.6 s
    measured). Since ``vision.stair_lift_room`` (session 14) that foot no longer lands short there (67.2 s to the
    goal, no restep): the restep is checked with it off, as the course ran when the rule was made."""
    from seeded_runs import run_table
    from stairs_courses import stairs_course

    m = run_table(stairs_course(1341), ["controller.vision.stair_lift_room=false"])
    assert m["success"] is True and m["fell"] is False, m["warnings"]
    assert m["reflexes"].get("missed_restep", 0) >= 1
    m = run_table(stairs_course(1341))
    assert m["success"] is True and m["fell"] is False, m["warnings"]


@pytest.mark.slow
@pytest.mark.parametrize("seed", [804, 840])
def test_vision_flights_climbed_backwards_where_a_hind_foot_meets_a_nose_from_below(seed: int) -> None:
    """benchmarks/stairs_courses.py's straight flights 804 (five rises of 15.7 cm up, then down) and 840 (three of
    15.9 cm) crossed backwards (``--travel backward``): on afad88f both fell on the climb, at 31.9 s and 22.9 s.
    The leading hind feet, in a step reflex after a riser hit, met the next nose from below past the reflex's
    clearance point; ``step_reflex.pushed_down_reflex`` answers that at once (four such reflexes in 804, two in
    840), and both reach the goal (118.2 s and 91.6 s measured): 22 of that benchmark's 24 backward flights
    (800-847) against 16."""
    from seeded_runs import run_table, travelled
    from stairs_courses import stairs_course

    m = run_table(travelled(stairs_course(seed), "backward"))
    assert m["success"] is True and m["fell"] is False, m["warnings"]
