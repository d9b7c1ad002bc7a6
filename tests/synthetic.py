"""Synthetic state estimates for planner tests (imported by the test modules, not a test itself)."""

from __future__ import annotations

import numpy as np

from quadcrawl.interface import RobotState


def synthetic_state(t: float, feet: np.ndarray, feet_vel: np.ndarray, grf: np.ndarray, com: np.ndarray) -> RobotState:
    """A RobotState with the trunk level and still at ``com`` (3,) [m] (base there too), the feet (4, 3) [m] and
    their velocities (4, 3) [m/s], the GRFs (4, 3) [N], and every foot reported in contact."""
    return RobotState(
        t=t,
        base_pos=np.array(com, dtype=float),
        R_WB=np.eye(3),
        omega=np.zeros(3),
        com=np.array(com, dtype=float),
        com_vel=np.zeros(3),
        feet_pos=np.array(feet, dtype=float),
        J=np.tile(np.eye(3), (4, 1, 1)),
        gravity_joints=np.zeros(12),
        grf=np.array(grf, dtype=float),
        contacts=np.ones(4, dtype=bool),
        q=np.zeros(12),
        qd=np.zeros(12),
        feet_vel=np.array(feet_vel, dtype=float),
    )
