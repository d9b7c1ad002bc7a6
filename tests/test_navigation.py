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


def test_the_heading_points_at_the_path_lookahead_ahead_and_pulls_back_to_it() -> None:
    # the path: (0, 0) (the first update's position), (2, 0), (2, 2); the set-point aims 0.5 m along it ahead of
    # the trunk's projection on it
    f = WaypointFollower([[2.0, 0.0], [2.0, 2.0]], vx=0.1, lookahead_m=0.5, sway_band_m=0.0, max_pull_deg=90.0)
    f.update((0.0, 0.0), 0.0)
    assert f.path.tolist() == [[0.0, 0.0], [2.0, 0.0], [2.0, 2.0]]
    assert f.index == 0 and f.heading_sp == pytest.approx(0.0)
    f.update((1.0, 0.2), 0.0)  # 0.2 m left of the first leg: aims at (1.5, 0), back to it
    assert f.heading_sp == pytest.approx(math.atan2(-0.2, 0.5))  # -21.8 deg (at the waypoint: -11.3 deg)
    f.update((1.6, 0.0), 0.0)  # 0.4 m before the corner: aims at (2, 0.1) on the next leg, the turn starts
    assert f.index == 0 and f.heading_sp == pytest.approx(math.atan2(0.1, 0.4))  # 14 deg (at the waypoint: 0)
    f.update((2.3, 0.6), 1.0)  # projected at (2, 0.6), on the second leg: the first waypoint is passed
    assert f.index == 1 and f.heading_sp == pytest.approx(math.atan2(0.5, -0.3))  # aims at (2, 1.1)
    f.update((2.2, 1.4), 1.5)  # projected at (2, 1.4): aims at (2, 1.9)
    assert f.heading_sp == pytest.approx(math.atan2(0.5, -0.2))
    f.update((2.2, 1.6), 1.5)  # within 0.5 m of the end, the aim is the last waypoint itself
    assert f.heading_sp == pytest.approx(math.atan2(0.4, -0.2))
    f.update((2.5, 2.1), 1.5)  # past the end's perpendicular, 0.51 m away: the last waypoint needs the radius
    assert f.index == 1 and f.heading_sp == pytest.approx(math.atan2(-0.1, -0.5))


def test_an_offset_within_the_sway_band_is_not_steered_back_and_the_pull_is_limited() -> None:
    # defaults: lookahead 0.5 m, band 0.08 m, pull at most 15 deg; the path (0, 0) -> (3, 0)
    f = WaypointFollower([[3.0, 0.0]], vx=0.1)
    f.update((0.0, 0.0), 0.0)
    for y in (0.07, -0.07, 0.0):  # the crawl's sway, +-7 cm: the set-point stays along the path
        f.update((1.0, y), 0.0)
        assert f.heading_sp == pytest.approx(0.0)
    f.update((1.0, 0.2), 0.0)  # 0.2 m off: steered back by what exceeds the band, aimed from (1, 0.12) at (1.5, 0)
    assert f.heading_sp == pytest.approx(math.atan2(-0.12, 0.5))
    f.update((1.0, -0.3), 0.0)  # atan(0.22 / 0.5) = 23.7 deg back to the path, limited to 15 deg
    assert f.heading_sp == pytest.approx(math.radians(15.0))
    f.update((2.0, 0.5), 0.0)
    assert f.heading_sp == pytest.approx(math.radians(-15.0))


def test_the_path_segment_never_goes_back() -> None:
    f = WaypointFollower([[1.0, 0.0], [1.0, 1.0], [0.0, 1.0]], vx=0.1, lookahead_m=0.5, sway_band_m=0.0)
    f.update((0.0, 0.0), 0.0)
    f.update((1.2, 0.5), math.pi / 2)  # on the second leg
    assert f.index == 1
    # slid back, 5 cm from the first leg: still projected on the second leg, at (1, 0.05), aiming at (1, 0.55)
    # (on the first leg it would aim at (1, 0.4))
    f.update((0.9, 0.05), math.pi / 2)
    assert f.index == 1 and f.heading_sp == pytest.approx(math.atan2(0.5, 0.1))


def test_waypoints_are_passed_within_0_3_m_and_the_heading_then_holds() -> None:
    f = WaypointFollower([[0.2, 0.0], [2.0, 0.0], [2.0, 2.0]], vx=0.1, lookahead_m=0.5, sway_band_m=0.0)
    f.update((0.0, 0.0), 0.0)
    assert f.index == 1 and f.heading_sp == pytest.approx(0.0)  # the first one is within 0.2 m: passed at once
    f.update((1.3, 0.1), 0.0)
    assert f.index == 1  # 0.71 m from (2, 0): not yet
    assert f.heading_sp == pytest.approx(math.atan2(-0.1, 0.5))  # aims at (1.8, 0)
    f.update((1.8, 0.1), 0.0)
    assert f.index == 2  # 0.22 m from (2, 0): passed, the aim from that waypoint on, at (2, 0.5)
    assert f.heading_sp == pytest.approx(math.atan2(0.4, 0.2))
    f.update((2.1, 1.0), 1.5)
    assert f.heading_sp == pytest.approx(math.atan2(0.5, -0.1))  # aims at (2, 1.5)
    f.update((2.1, 1.75), 1.5)  # within 0.3 m of the last: passed, the heading holds the last aim
    assert f.done and f.heading_sp == pytest.approx(math.atan2(0.5, -0.1))
    c = f.update((5.0, 5.0), 1.5)
    assert f.heading_sp == pytest.approx(math.atan2(0.5, -0.1))  # still held, wherever it goes
    assert c.yaw_rate == pytest.approx(0.1)  # 0.5 * (1.77 - 1.5) = 0.13 rad/s, limited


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


# Turning flights with a map (issue 11's kinds; the geometry of benchmarks/stairs_courses.py's turning courses):
# the waypoints are the middle of every second tread, the last tread's and 1 m on along the final heading. With
# the first follower (aiming at the next waypoint) both fell to the flight's outer side: the trunk met the turned
# treads late and at an angle.
TURNING_FLIGHTS = {
    "right-71deg-3-treads": (
        {"position": [-0.018, -0.02], "yaw_deg": -1.0},
        {"x": 1.08, "rise": 0.14, "tread": 0.46, "count": 3, "turn_deg": -70.9},
        {"vx": 0.063, "waypoints": [[1.751, -0.092], [2.117, -0.353], [2.601, -1.467]]},
    ),
    "left-76deg-4-treads": (
        {"position": [-0.009, -0.008], "yaw_deg": 1.0},
        {"x": 1.01, "rise": 0.149, "tread": 0.436, "count": 4, "turn_deg": 75.9},
        {"vx": 0.051, "waypoints": [[1.652, 0.071], [2.321, 0.593], [2.684, 1.745]]},
    ),
}


@pytest.mark.slow  # 50-80 s simulated each
@pytest.mark.parametrize("name", sorted(TURNING_FLIGHTS))
def test_turning_flights_with_a_map_reach_the_landing(name: str) -> None:
    from quadcrawl.sim.runner import RunOptions, run_scenario

    start, flight, command = TURNING_FLIGHTS[name]
    table = scenario(
        duration_s=150.0,
        start=start,
        terrain=[{"type": "stairs", "width": 1.6, "direction": "up", **flight}],
        command=command,
        goal={"position": command["waypoints"][-1], "radius_m": 0.4},
        perception={"mode": "vision"},
        controller={"stair_mode": "auto"},
    )
    m = run_scenario(parse_scenario(table, name), RunOptions(write_log=False)).metrics
    assert m["success"] and not m["fell"], m["warnings"][-2:]
