"""The simulated height map: MuJoCo ray casts against the real world's terrain, to the cell, against analytic
heights of ramps, steps, stairs and boxes; movable stones mapped where they lie; the robot never mapped."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from quadcrawl.config import ControllerParams
from quadcrawl.robot.model import RobotModel
from quadcrawl.sim.perception_sim import TouchdownCounter
from quadcrawl.sim.scenario import parse_scenario
from quadcrawl.sim.world import World


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return RobotModel()


def _posture() -> np.ndarray:
    p = ControllerParams()
    return np.array([*p.posture_front, *p.posture_front, *p.posture_hind, *p.posture_hind])


def _world(robot, terrain, start=(0.0, 0.0), **perception) -> World:
    data = {
        "name": "map-test",
        "duration_s": 1.0,
        "start": {"position": list(start)},
        "perception": {"mode": "vision", **perception},
        "terrain": terrain,
    }
    return World(parse_scenario(data, "test"), _posture(), robot=robot)


def _centres(m):
    xs, ys = m.cell_centres()
    return np.meshgrid(xs, ys)


# A course with edges off the cell lattice (cell centres are multiples of 4 cm): every cell centre is at
# least 1 cm from an edge, so "the cell's height" is unambiguous.
COURSE = [
    {"type": "ramp", "x": 0.51, "length": 0.8, "angle_deg": 12.0, "width": 6.0},
    {"type": "step", "x": 1.47, "height": 0.10},
    {"type": "stairs", "x": 1.91, "rise": 0.14, "tread": 0.30, "count": 3, "width": 4.0},
]


def test_map_matches_the_analytic_course_to_the_cell(robot):
    world = _world(robot, COURSE, start=(1.6, 0.0))
    prof = world.terrain.profile
    m = world.perception.scanner.scan(world.data, np.array([1.6, 0.0]), 0.0)
    assert m.shape == (75, 75) and m.resolution == 0.04
    X, Y = _centres(m)
    expected = prof.height_at(X)
    # stairs and ramp have their widths: compare inside them (the robot's trunk and legs stand at x = 1.6)
    inside = np.abs(Y) < 1.9
    np.testing.assert_allclose(m.heights[inside], expected[inside], atol=2e-4)
    # the tallest point of the map is the top tread, 0.8 tan 12 + 0.10 + 3 * 0.14 above the start
    assert np.nanmax(m.heights) == pytest.approx(0.8 * math.tan(math.radians(12.0)) + 0.10 + 0.42, abs=1e-4)
    assert np.all(np.isfinite(m.heights))


def test_map_sees_boxes_and_not_the_robot(robot):
    box = {"type": "box", "position": [0.62, -0.44], "size": [0.5, 0.3, 0.12], "yaw_deg": 0.0}
    world = _world(robot, [box])
    m = world.perception.scanner.scan(world.data, world.base_pos_in_world()[:2], 0.0)
    X, Y = _centres(m)
    in_box = (np.abs(X - 0.62) < 0.25) & (np.abs(Y + 0.44) < 0.15)
    np.testing.assert_allclose(m.heights[in_box], 0.12, atol=2e-4)
    np.testing.assert_allclose(m.heights[~in_box], 0.0, atol=2e-4)  # the robot stands in the map: not seen
    assert in_box.sum() == 12 * 7  # centres x = 0.40 ... 0.84, y = -0.56 ... -0.32


def test_movable_stones_are_mapped_where_they_lie(robot):
    stones = {
        "type": "stones",
        "x": 0.8,
        "length": 0.6,
        "width": 0.6,
        "count": 4,
        "diameter": [0.08, 0.1],
        "movable": True,
    }
    world = _world(robot, [stones])
    m, d = world.model, world.data
    scanner = world.perception.scanner
    name = world.terrain.movable_body_names[0]
    body = m.body(name)
    r = float(m.geom_size[body.geomadr[0], 0])
    before = scanner.scan(d, np.zeros(2), 0.0)
    # roll the stone to a new place (x, y on a cell centre), as a kick would
    adr = m.jnt_qposadr[body.jntadr[0]]
    d.qpos[adr : adr + 3] = [0.4, 0.8, r]
    mujoco.mj_forward(m, d)
    after = scanner.scan(d, np.zeros(2), 0.1)
    assert after.height(0.4, 0.8) == pytest.approx(2 * r, abs=2e-4)  # the top of the sphere
    assert before.height(0.4, 0.8) == pytest.approx(0.0, abs=1e-9)
    # the next cell, 4 cm off the sphere's centre, sees its cap
    assert after.height(0.44, 0.8) == pytest.approx(r + math.sqrt(r * r - 0.04**2), abs=2e-4)
    # where it was, the ground again
    X, Y = _centres(before)
    far = np.hypot(X - 0.4, Y - 0.8) > 0.1
    changed = (np.abs(after.heights - before.heights) > 1e-3) & far
    assert changed.sum() >= 1  # the cells of the stone's old place
    np.testing.assert_allclose(after.heights[changed], 0.0, atol=1e-9)  # went back to the ground


def test_cached_fixed_terrain_equals_a_fresh_scan(robot):
    world = _world(robot, COURSE, start=(1.0, 0.0))
    scanner = world.perception.scanner
    scanner.scan(world.data, np.array([1.0, 0.0]), 0.0)
    cast = scanner.rays_cast
    assert cast == 75 * 75
    moved = scanner.scan(world.data, np.array([1.13, -0.05]), 0.1)  # 3 cells in x, 1 in y: only new cells cast
    assert scanner.rays_cast - cast == 75 * 75 - (75 - 3) * (75 - 1)
    scanner.reset()
    fresh = scanner.scan(world.data, np.array([1.13, -0.05]), 0.1)
    np.testing.assert_array_equal(moved.origin, fresh.origin)
    # the same to the rays' slant (their common origin moves with the batch: r h / 10 km on the ramp)
    np.testing.assert_allclose(moved.heights, fresh.heights, atol=2e-5)


def test_touchdowns_counted_with_hysteresis():
    c = TouchdownCounter()
    loaded = np.tile([0.0, 0.0, 200.0], (4, 1))
    assert c.update(loaded) == 0  # standing at the start: no touchdown
    lifted = loaded.copy()
    lifted[2] = [0.0, 0.0, 5.0]
    assert c.update(lifted) == 0
    half = lifted.copy()
    half[2] = [0.0, 0.0, 30.0]  # between the thresholds: nothing yet
    assert c.update(half) == 0
    assert c.update(loaded) == 1
    assert c.update(loaded) == 0 and c.count == 1


def test_perception_sim_scans_at_its_rate_degrades_and_delays(robot):
    world = _world(robot, [], rate_hz=10.0, latency_s=0.2, offset_m=0.05, dropout=0.2)
    ps = world.perception
    assert world.sensors().height_map is None  # t = 0: scanned, not yet delivered (0.2 s latency)
    loaded = world.foot_forces_in_world()
    for k in range(1, 151):  # 0.6 s of trunk ticks at 250 Hz, the physics frozen
        world.data.time = k * 0.004
        hm = ps.update(world.data, world.data.time, np.zeros(2), np.tile([0.0, 0.0, 300.0], (4, 1)))
    assert ps.scanner.scans == 7  # t = 0, 0.1, ..., 0.6
    assert hm.t == pytest.approx(0.4)  # 0.6 s - 0.2 s of latency
    valid = hm.heights[np.isfinite(hm.heights)]
    np.testing.assert_allclose(valid, 0.05, atol=1e-9)  # flat ground, offset by 5 cm
    assert np.isnan(hm.heights).mean() == pytest.approx(0.2, abs=0.03)
    assert np.all(np.isfinite(ps.true_map.heights))
    del loaded


def test_sensors_carry_the_map_in_vision_and_none_in_blind(robot):
    world = _world(robot, [])
    s = world.sensors()
    assert s.height_map is not None and s.height_map.t == 0.0
    data = {"name": "b", "duration_s": 1.0}
    blind = World(parse_scenario(data, "test"), _posture(), robot=robot)
    assert blind.perception is None and blind.sensors().height_map is None
