"""The world builder: robot plus every built-in scenario's terrain compile into one consistent model."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from quadcrawl.config import ControllerParams
from quadcrawl.robot.model import RobotModel
from quadcrawl.sim.scenario import builtin_scenarios, load_scenario
from quadcrawl.sim.world import World


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return RobotModel()


@pytest.mark.parametrize("name", sorted(builtin_scenarios()))
def test_every_builtin_world_compiles_with_the_robot_intact(name: str, robot: RobotModel) -> None:
    world = World(load_scenario(name), np.array(_posture()), robot=robot)
    m = world.model
    # The robot's mass is the URDF's, whatever terrain was added (terrain must not change robot inertias).
    assert m.body_subtreemass[world.trunk_body] == pytest.approx(robot.mass, abs=1e-9)
    # Every free terrain body (movable stones/bricks) has a real mass from its density.
    for body_name in world.terrain.movable_body_names:
        assert m.body(body_name).mass[0] > 1e-3
    # Spawned with the feet on the course ground, not inside it: no foot deeper than 1 mm.
    feet = world.feet_pos_in_world()
    ground = np.array([world.ground_height_at(x) for x in feet[:, 0]])
    assert np.all(feet[:, 2] - robot.foot_radius >= ground - 1e-3)
    assert world.fall_check() is None  # standing at the start of every course


def test_world_steps_without_warnings(robot: RobotModel) -> None:
    world = World(load_scenario("terrain-zoo"), np.array(_posture()), robot=robot)
    for _ in range(50):
        world.step(np.zeros(12))
    assert world.warnings() == []
    assert np.all(np.isfinite(world.data.qpos))
    assert mujoco.mj_name2id(world.model, mujoco.mjtObj.mjOBJ_CAMERA, "follow") >= 0


def _posture() -> list[float]:
    p = ControllerParams()
    return [*p.posture_front, *p.posture_front, *p.posture_hind, *p.posture_hind]
