"""The map drawn in the video (sim/render_perception.py): tiles at the delivered heights, coloured by error."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from quadcrawl.config import ControllerParams
from quadcrawl.robot.model import RobotModel
from quadcrawl.sim.render_perception import DRAW_RADIUS_M, TILE_LIFT_M, draw_height_map, error_colours
from quadcrawl.sim.scenario import parse_scenario
from quadcrawl.sim.world import World


def test_error_colours_go_from_green_to_red():
    c = error_colours(np.array([0.0, 0.005, 0.03, -0.05, 0.2, np.nan]))
    assert c[0, 1] > 0.8 and c[0, 0] == 0.0  # green
    np.testing.assert_array_equal(c[0], c[1])  # within 1 cm: the same green
    assert c[2, 0] == pytest.approx(1.0) and c[2, 1] == pytest.approx(0.9)  # half-way: yellow
    assert c[3, 0] == 1.0 and c[3, 1] == 0.0  # 5 cm (either sign): red
    np.testing.assert_array_equal(c[3], c[4])
    assert c[5, 0] == c[5, 1] == c[5, 2]  # no truth: grey


def _posture():
    p = ControllerParams()
    return np.array([*p.posture_front, *p.posture_front, *p.posture_hind, *p.posture_hind])


def test_tiles_sit_at_the_delivered_heights_around_the_feet():
    data = {"name": "v", "duration_s": 1.0, "perception": {"mode": "vision", "offset_m": 0.05}}
    world = World(parse_scenario(data, "t"), _posture(), robot=RobotModel())
    scene = mujoco.MjvScene(world.model, maxgeom=5000)
    assert draw_height_map(scene, world) == 0  # nothing delivered yet
    world.sensors()
    n = draw_height_map(scene, world)
    cells_per_foot = np.pi * DRAW_RADIUS_M**2 / 0.04**2
    assert 3 * cells_per_foot < n < 4.2 * cells_per_foot  # four discs, the front and hind ones may overlap
    pos = np.array([scene.geoms[i].pos for i in range(n)])
    np.testing.assert_allclose(pos[:, 2], 0.05 + TILE_LIFT_M, atol=1e-6)  # the map's (offset) heights
    rgba = np.array([scene.geoms[i].rgba for i in range(n)])
    np.testing.assert_allclose(rgba[:, :3], np.tile([1.0, 0.0, 0.1], (n, 1)), atol=1e-6)  # 5 cm off the truth: red
    feet = world.feet_pos_in_world()
    d = np.min(np.linalg.norm(pos[:, None, :2] - feet[None, :, :2], axis=2), axis=1)
    assert d.max() <= DRAW_RADIUS_M + 1e-9
    small = mujoco.MjvScene(world.model, maxgeom=100)
    assert draw_height_map(small, world) == 100  # as many as the scene has room for
