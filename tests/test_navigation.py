"""The waypoint heading follower (planning/navigation.py) on hand-worked cases, its schema, position goals, and
a closed-loop run that turns toward a waypoint and reaches a position goal."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadcrawl.errors import ScenarioError
from quadcrawl.planning.navigation import WaypointFollower, wrap_angle
from quadcrawl.sim.scenario import parse_scenario


def test_heading_points_at_the_waypoint_and_the_yaw_rate_is_a_limited_p_gain() -> None:
    f = WaypointFollower([[1.0, 1.0]], vx=0.1, vy=0.02)
    c = f.update((0.0, 0.0), 0.0)
    assert f.heading_sp == pytest.approx(math.pi / 4)
    assert (c.vx, c.vy) == (0.1, 0.02)
    assert c.yaw_rate == pytest.approx(0.1)  # 0.5 * 0.785 = 0.39 rad/s, limited to 0.1
    c = f.update((0.0, 0.0), 0.7)
    assert c.yaw_rate == pytest.approx(0.5 * (math.pi / 4 - 0.7))  # 0.0427 rad/s, under the limit
    c = f.update((0.0, 0.0), 1.5)
    assert c.yaw_rate == pytest.approx(-0.1)  # overshot: turn back, limited


def test_waypoints_are_passed_within_0_3_m_and_the_heading_then_holds() -> None:
    f = WaypointFollower([[0.2, 0.0], [2.0, 0.0], [2.0, 2.0]], vx=0.1)
    f.update((0.0, 0.0), 0.0)
    assert f.index == 1 and f.heading_sp == pytest.approx(0.0)  # the first one is within 0.2 m: passed at once
    f.update((1.6, 0.1), 0.0)
    assert f.index == 1  # 0.41 m from (2, 0): not yet
    assert f.heading_sp == pytest.approx(math.atan2(-0.1, 0.4))
    f.update((1.8, 0.1), 0.0)
    assert f.index == 2  # 0.22 m from (2, 0): passed, now toward (2, 2)
    assert f.heading_sp == pytest.approx(math.atan2(1.9, 0.2))
    f.update((2.1, 1.0), 1.5)
    assert f.heading_sp == pytest.approx(math.atan2(1.0, -0.1))
    f.update((2.1, 1.75), 1.5)
    assert f.done and f.heading_sp == pytest.approx(math.atan2(1.0, -0.1))  # passed the last: held
    c = f.update((5.0, 5.0), 1.5)
    assert f.heading_sp == pytest.approx(math.atan2(1.0, -0.1))  # still held, wherever it goes
    assert c.yaw_rate == pytest.approx(0.5 * (math.atan2(1.0, -0.1) - 1.5))


def test_the_heading_error_wraps_the_short_way_round() -> None:
    assert wrap_angle(-6.0) == pytest.approx(-6.0 + 2 * math.pi)
    f = WaypointFollower([[-10.0, -0.5]], vx=0.1)
    c = f.update((0.0, 0.0), 3.0)  # set-point -3.09 rad, heading 3.0: 0.19 rad to the left, not 6.1 to the right
    assert c.yaw_rate == pytest.approx(0.5 * wrap_angle(math.atan2(-0.5, -10.0) - 3.0))
    assert c.yaw_rate > 0.0


def test_yaw_from_the_estimated_rotation() -> None:
    f = WaypointFollower([[0.0, 5.0]], vx=0.1)
    yaw = 1.4  # 0.17 rad short of the set-point: 0.085 rad/s, under the limit
    R = np.array([[math.cos(yaw), -math.sin(yaw), 0.0], [math.sin(yaw), math.cos(yaw), 0.0], [0.0, 0.0, 1.0]])
    c = f.update_from_rotation(np.array([0.0, 0.0, 0.6]), R)
    assert c.yaw_rate == pytest.approx(0.5 * (math.pi / 2 - yaw))


def scenario(**tables) -> dict:
    return {"name": "n", "duration_s": 10.0, **tables}


@pytest.mark.parametrize(
    ("tables", "message"),
    [
        (
            {"command": {"vx": 0.1, "yaw_rate": 0.1, "waypoints": [[1, 0]]}},
            r"command.waypoints: cannot be combined with yaw_rate",
        ),
        (
            {"command": {"vx": 0.1, "schedule": [[0, 0.1, 0, 0]], "waypoints": [[1, 0]]}},
            r"command.waypoints: cannot be combined with schedule",
        ),
        ({"command": {"waypoints": [[1, 0, 2]]}}, r"command.waypoints"),
        ({"goal": {"position": [1.0, 2.0]}}, r"goal.radius_m: is needed with position"),
        (
            {"goal": {"position": [1.0, 2.0], "radius_m": 0.4, "x_m": 3.0}},
            r"goal.position: give either x_m or position",
        ),
        ({"goal": {"radius_m": 0.4}}, r"goal.radius_m: has no meaning without position"),
        ({"goal": {"position": [1.0, 2.0], "radius_m": 0.0}}, r"goal.radius_m: must be > 0"),
    ],
)
def test_bad_waypoints_and_goals_name_the_field(tables: dict, message: str) -> None:
    with pytest.raises(ScenarioError, match=message):
        parse_scenario(scenario(**tables), "t")


def test_closed_loop_turns_toward_the_waypoint_and_reaches_the_position_goal() -> None:
    from quadcrawl.sim.runner import run_scenario

    scn = parse_scenario(
        scenario(
            duration_s=30.0,
            command={"vx": 0.1, "waypoints": [[1.2, 0.8]]},
            goal={"position": [1.2, 0.8], "radius_m": 0.35},
        ),
        "t",
    )
    m = run_scenario(scn).metrics
    assert m["success"] and m["goal_reached"] and m["time_to_goal_s"] is not None
    pose = m["final_pose"]
    assert math.hypot(pose["x"] - 1.2, pose["y"] - 0.8) <= 0.35 + 1e-3  # (rounded to 0.1 mm)
    assert 15.0 < pose["yaw_deg"] < 90.0  # it turned left toward the waypoint (33.7 deg from the start, 65 at the end)
