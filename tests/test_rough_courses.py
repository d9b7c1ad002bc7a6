"""Blind courses of the kinds issues 9 and 10 ask for, at the default parameters and set-points of
0.05-0.12 m/s: courses drawn from a seeded generator (benchmarks/rough_courses.py: steps of 8-12 cm up then
down, stairs of 10-12 cm up and down, ramps of 15-22 deg up and down, from offset starts) must reach their
goals without falling. Also the support-triangle target's margin from every edge (the fix of a fall on the
first stair)."""

from __future__ import annotations

import numpy as np
import pytest
from rough_courses import rough_course, run_course, stairs  # benchmarks/ (pytest pythonpath)
from seeded_runs import travelled

from quadcrawl.planning.body_motion import inside_triangle, support_triangle_target


@pytest.mark.slow  # 45 s simulated: the default suite's costliest test (make test stays under 2 minutes)
def test_blind_stairs_at_a_slow_set_point_reach_the_top() -> None:
    """11 cm x 47 cm stairs at 0.08 m/s: fell on the first steps before (a front foot caught on the riser, set
    on its edge, slid off; the trunk then fell over the skewed support triangle)."""
    m = run_course(stairs(0.08, 0.11, 0.47, 4, 1.0))
    assert m["success"] is True and m["fell"] is False, m["warnings"]
    assert m["min_stability_margin_m"] > 0.0
    # Blind, the risers are felt: by the step reflex or by feet that scrape up a riser's face onto the tread
    # and are set down there (with MuJoCo's elliptic cone and the GRF QP's torque rows the reflex count went
    # from at least 1 to 0 on this course; tests/test_crawl_planner.py makes the reflex happen at every impact).
    assert m["touchdowns"] >= 16


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(8))
def test_generated_rough_courses_reach_their_goals(seed: int) -> None:
    m = run_course(rough_course(seed))
    assert m["success"] is True and m["fell"] is False, (rough_course(seed), m["warnings"])


def test_a_course_travelled_backwards_or_sideways() -> None:
    """The same course, the start heading turned and the set-point along the robot's own axis for that way."""
    table = rough_course(5)
    vx, yaw = table["command"]["vx"], table["start"]["yaw_deg"]
    assert travelled(table, "forward") is table
    for travel, turn, command in (
        ("backward", 180.0, {"vx": -vx, "vy": 0.0}),
        ("left", -90.0, {"vx": 0.0, "vy": vx}),
        ("right", 90.0, {"vx": 0.0, "vy": -vx}),
    ):
        t = travelled(table, travel)
        assert t["terrain"] == table["terrain"] and t["goal"] == table["goal"]
        assert (
            t["start"]["yaw_deg"] == pytest.approx(yaw + turn) and t["start"]["position"] == table["start"]["position"]
        )
        assert t["command"] == pytest.approx(command)
    with pytest.raises(ValueError, match="waypoints"):  # the heading follower points the robot's front at them
        travelled({**table, "command": {"vx": 0.1, "waypoints": [[1.0, 0.0]]}}, "backward")


@pytest.mark.slow
@pytest.mark.parametrize("travel", ["backward", "left", "right"])
@pytest.mark.parametrize("seed", range(5000, 5004))
def test_generated_rough_courses_travelled_backwards_or_sideways(seed: int, travel: str) -> None:
    """One course of each kind, crossed facing away from the goal or sideways: with the gait sequence, the step
    reflex's axis, the stair detector and Fig. 4's yaw turned with the travel (session 8), seeds 5000-5011 reached
    their goals all three ways."""
    table = travelled(rough_course(seed), travel)
    m = run_course(table)
    assert m["success"] is True and m["fell"] is False, (table, m["warnings"])


@pytest.mark.slow  # 30 s and 59 s simulated
@pytest.mark.parametrize("seed", [101, 109])
def test_blind_stairs_up_where_a_front_foot_wedged_at_a_riser_reach_the_top(seed: int) -> None:
    """Stairs up (11.3 cm x 42 cm at 0.09 m/s; 11.9 cm x 46 cm at 0.07 m/s): a front foot lifted off 2-5 cm short
    of a riser, met its HFE limit 5-6 cm up and stayed wedged at the riser through two reflexes; the robot fell.
    With the trunk lift after a reflex at a joint limit both reach the top."""
    m = run_course(rough_course(seed))
    assert m["success"] is True and m["fell"] is False, m["warnings"]
    assert m["reflexes"].get("lift", 0) >= 1  # the wedge happened and was answered by the lift


def test_support_triangle_target_keeps_its_margin_from_every_edge() -> None:
    # a front foot far ahead on a stair, the other caught behind the riser: the target d from the diagonal
    # LF-RH would lie near the edge LF-RF
    feet = np.array([[1.24, 0.38], [0.80, -0.13], [0.43, 0.43], [0.51, -0.18]])
    d = 0.06
    target = support_triangle_target(feet, 2, d)  # LH swings: triangle LF, RF, RH
    tri = feet[[0, 1, 3]]
    for i in range(3):
        a, b, c = tri[i], tri[(i + 1) % 3], tri[(i + 2) % 3]
        e = b - a
        n = np.array([-e[1], e[0]]) / np.linalg.norm(e)
        n = n if n @ (c - a) > 0 else -n
        assert n @ (target - a) >= d - 1e-9
    # a regular stance: the target of Fig. 6, d from the middle of the diagonal, is unchanged
    square = np.array([[0.37, 0.33], [0.37, -0.33], [-0.37, 0.33], [-0.37, -0.33]])
    t = support_triangle_target(square, 0, d)  # LF swings: diagonal RF-LH, third foot RH
    np.testing.assert_allclose(t, d * np.array([-0.33, -0.37]) / np.hypot(0.33, 0.37), atol=1e-12)


def test_inside_triangle_closed_forms() -> None:
    tri = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    np.testing.assert_allclose(inside_triangle(np.array([0.3, 0.3]), tri, 0.1), [0.3, 0.3])  # already inside
    np.testing.assert_allclose(inside_triangle(np.array([0.5, -0.5]), tri, 0.1), [0.5, 0.1], atol=1e-12)
    r = 1.0 / (2.0 + np.sqrt(2.0))  # the inradius: a larger margin gives the incentre
    np.testing.assert_allclose(inside_triangle(np.array([5.0, 5.0]), tri, 0.5), [r, r], atol=1e-12)
