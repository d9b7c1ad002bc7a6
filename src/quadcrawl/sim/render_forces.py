"""Forces drawn into the video (as the paper's video draws them, Section VIII-C): the ground reaction forces as
green arrows at the feet, the disturbance observer's estimated external force as a red arrow at the CoM, and
the ZMP (the centre of pressure of the GRFs, where their resultant meets the ground) as a purple sphere.
The arrows' scales are HyQ's; another robot's are scaled to its size and weight (:func:`force_scale`), so its
arrows are as long for its legs as HyQ's are for HyQ's.

:func:`draw_forces` adds these to a MuJoCo scene after ``update_scene`` and before ``render``; the video
recorder (:mod:`quadcrawl.sim.render`) calls it for every frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from quadcrawl.robot.gait import robot_scale
from quadcrawl.robot.model import RobotModel

__all__ = ["EXTERNAL_M_PER_N", "GRF_M_PER_N", "ForceScale", "centre_of_pressure", "draw_forces", "force_scale"]

GRF_M_PER_N = 1.0 / 600.0  # [m/N] arrow length per newton of a GRF (a standing HyQ's foot: ~0.35 m)
EXTERNAL_M_PER_N = 1.0 / 150.0  # [m/N] the same for the estimated external force (75 N: 0.5 m)
MIN_FORCE_N = 5.0  # [N] smaller forces are not drawn (HyQ's)
ARROW_WIDTH_M = 0.015
ZMP_RADIUS_M = 0.03
GRF_RGBA = np.array([0.1, 0.8, 0.2, 0.9], dtype=np.float32)
EXTERNAL_RGBA = np.array([0.9, 0.1, 0.1, 0.9], dtype=np.float32)
ZMP_RGBA = np.array([0.6, 0.1, 0.8, 0.9], dtype=np.float32)


@dataclass(frozen=True)
class ForceScale:
    """How one robot's forces are drawn: arrow lengths per newton [m/N] of a GRF and of the estimated external
    force, and the smallest force drawn [N]."""

    grf_m_per_n: float
    external_m_per_n: float
    min_force_n: float


def force_scale(robot: RobotModel) -> ForceScale:
    """HyQ's scales (:data:`GRF_M_PER_N`, :data:`EXTERNAL_M_PER_N`, :data:`MIN_FORCE_N`) for ``robot``: the
    lengths per newton times lambda / mu, the threshold times mu (lambda, mu: its leg length and mass over
    HyQ's, :func:`~quadcrawl.robot.gait.robot_scale`). A quarter of its weight on a foot then draws as long
    against its legs as HyQ's does; HyQ's own scales are these constants."""
    s = robot_scale(robot)
    k = s.length / s.mass
    return ForceScale(GRF_M_PER_N * k, EXTERNAL_M_PER_N * k, MIN_FORCE_N * s.mass)


def centre_of_pressure(feet: np.ndarray, grf: np.ndarray) -> np.ndarray | None:
    """The ZMP (3,) [m] of the contact forces ``grf`` (4, 3) [N] at the feet (4, 3) [m]: the vertical-force
    weighted mean of the feet (exact where the feet are at one height), None without vertical load."""
    fz = np.clip(np.asarray(grf, dtype=float)[:, 2], 0.0, None)
    total = float(fz.sum())
    if total < MIN_FORCE_N:
        return None
    return (fz[:, None] * np.asarray(feet, dtype=float)).sum(axis=0) / total


def _add(scene: mujoco.MjvScene) -> mujoco.MjvGeom | None:
    """The scene's next free geom (None when the scene is full)."""
    if scene.ngeom >= scene.maxgeom:
        return None
    geom = scene.geoms[scene.ngeom]
    scene.ngeom += 1
    return geom


def _arrow(scene: mujoco.MjvScene, start: np.ndarray, vector: np.ndarray, rgba: np.ndarray) -> None:
    geom = _add(scene)
    if geom is None:
        return
    mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_ARROW, np.zeros(3), np.zeros(3), np.eye(3).ravel(), rgba)
    mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_ARROW, ARROW_WIDTH_M, start, start + vector)


def draw_forces(scene: mujoco.MjvScene, loop, scale: ForceScale | None = None) -> None:
    """Add the GRF arrows (true contact forces), the estimated external force at the CoM (when the controller
    has an observer) and the ZMP sphere to ``scene`` for the closed loop ``loop``'s current state, at ``scale``
    (default: :func:`force_scale` of the controller's robot)."""
    world, ctrl = loop.world, loop.controller
    scale = scale or force_scale(ctrl.robot)
    feet = world.feet_pos_in_world()
    grf = world.foot_forces_in_world()
    for p, f in zip(feet, grf, strict=True):
        if float(np.linalg.norm(f)) >= scale.min_force_n:
            _arrow(scene, p, f * scale.grf_m_per_n, GRF_RGBA)
    state = getattr(ctrl, "state", None)
    w_ext = None if state is None else state.external_wrench
    if w_ext is not None and float(np.linalg.norm(w_ext[:3])) >= scale.min_force_n:
        _arrow(scene, world.com_in_world(), np.asarray(w_ext[:3]) * scale.external_m_per_n, EXTERNAL_RGBA)
    zmp = centre_of_pressure(feet, grf)
    if zmp is not None:
        geom = _add(scene)
        if geom is not None:
            size = np.array([ZMP_RADIUS_M, 0.0, 0.0])
            mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_SPHERE, size, zmp, np.eye(3).ravel(), ZMP_RGBA)
