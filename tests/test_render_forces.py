"""The forces drawn into the video (sim/render_forces.py): GRF arrows at the feet, the estimated external force
at the CoM, the ZMP sphere; into a MuJoCo scene (no GL context needed)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from quadcrawl.config import ControllerParams
from quadcrawl.controller import build_controller
from quadcrawl.robot.description import load_description
from quadcrawl.robot.gait import robot_scale
from quadcrawl.robot.model import RobotModel
from quadcrawl.sim.loop import ClosedLoop, scenario_commands
from quadcrawl.sim.render_forces import (
    EXTERNAL_M_PER_N,
    GRF_M_PER_N,
    MIN_FORCE_N,
    centre_of_pressure,
    draw_forces,
    force_scale,
)
from quadcrawl.sim.scenario import apply_overrides, load_scenario
from quadcrawl.sim.world import World


def test_the_centre_of_pressure_is_the_load_weighted_mean_of_the_feet() -> None:
    feet = np.array([[0.4, 0.3, 0.0], [0.4, -0.3, 0.0], [-0.4, 0.3, 0.0], [-0.4, -0.3, 0.0]])
    grf = np.array([[0, 0, 100.0], [0, 0, 100.0], [0, 0, 300.0], [10, 0, 300.0]])
    # x: (0.4 * 200 - 0.4 * 600) / 800 = -0.2; y: 0
    assert centre_of_pressure(feet, grf) == pytest.approx([-0.2, 0.0, 0.0])
    assert centre_of_pressure(feet, np.zeros((4, 3))) is None


def test_draw_forces_adds_the_grf_arrows_the_external_force_and_the_zmp() -> None:
    scn = apply_overrides(
        load_scenario("stand"),
        duration_s=0.5,
        sets=[
            'disturbance=[{type = "wrench", point_in_base = [-0.6, 0, 0.08], force = [-150, 0, 0], torque = [0, 0, 0]}]'
        ],
    )
    ctrl = build_controller(ControllerParams.from_table(scn.controller))
    world = World(scn, ctrl.posture, robot=ctrl.robot)
    loop = ClosedLoop(world, ctrl, scenario_commands(scn))
    loop.run(0.5, [])
    scene = mujoco.MjvScene(world.model, maxgeom=50)
    draw_forces(scene, loop)
    geoms = [scene.geoms[i] for i in range(scene.ngeom)]
    arrows = [g for g in geoms if g.type == mujoco.mjtGeom.mjGEOM_ARROW]
    spheres = [g for g in geoms if g.type == mujoco.mjtGeom.mjGEOM_SPHERE]
    assert len(arrows) == 5 and len(spheres) == 1  # four feet, the external force; the ZMP
    grf = world.foot_forces_in_world()
    for g, f in zip(arrows[:4], grf, strict=True):
        assert g.size[2] == pytest.approx(np.linalg.norm(f) * GRF_M_PER_N, rel=1e-4)
    assert arrows[4].size[2] == pytest.approx(
        np.linalg.norm(ctrl.state.external_wrench[:3]) * EXTERNAL_M_PER_N, rel=1e-4
    )
    assert np.linalg.norm(ctrl.state.external_wrench[:3]) > 100.0  # the observer has seen most of the 150 N
    assert spheres[0].pos == pytest.approx(centre_of_pressure(world.feet_pos_in_world(), grf))
    full = mujoco.MjvScene(world.model, maxgeom=2)  # a full scene takes what fits, no error
    draw_forces(full, loop)
    assert full.ngeom == 2


def test_another_robots_arrows_are_scaled_to_its_size_and_weight() -> None:
    """HyQ's scales are the constants; a1's lengths per newton are lambda / mu times them (a quarter of its
    weight draws as long against its 0.40 m legs as a quarter of HyQ's against its 0.70 m ones), its threshold
    mu times HyQ's."""
    hyq = force_scale(RobotModel())
    assert (hyq.grf_m_per_n, hyq.external_m_per_n, hyq.min_force_n) == (GRF_M_PER_N, EXTERNAL_M_PER_N, MIN_FORCE_N)
    a1 = RobotModel(load_description("a1"))
    s = robot_scale(a1)
    scale = force_scale(a1)
    assert scale.grf_m_per_n == pytest.approx(GRF_M_PER_N * s.length / s.mass)
    assert scale.external_m_per_n == pytest.approx(EXTERNAL_M_PER_N * s.length / s.mass)
    assert scale.min_force_n == pytest.approx(MIN_FORCE_N * s.mass)
    g = 9.81
    quarter_hyq = RobotModel().mass * g / 4 * GRF_M_PER_N / robot_scale(RobotModel()).leg_length_m
    quarter_a1 = a1.mass * g / 4 * scale.grf_m_per_n / s.leg_length_m
    assert quarter_a1 == pytest.approx(quarter_hyq, rel=1e-9)  # the same length against the legs
    assert 3.0 < scale.grf_m_per_n / GRF_M_PER_N < 4.5  # lambda / mu = 0.57 / 0.16 for a1
