"""The standing planner: holds the trunk at its initial CoM and heading with all four feet planted."""

from __future__ import annotations

import numpy as np

from quadcrawl.interface import Command, MapView, PlannerOutput, PlannerStatus, RobotState, TrunkReference
from quadcrawl.mathx.rotations import rpy_to_matrix_zyx

__all__ = ["StandPlanner"]


class StandPlanner:
    """Stand still: CoM and yaw from the state at start, roll and pitch level, feet where they touched down."""

    def __init__(self) -> None:
        self._out: PlannerOutput | None = None

    def reset(self, com_pos: np.ndarray, yaw: float, feet_pos: np.ndarray) -> None:
        """Freeze the references at the given CoM (3,) [m], yaw [rad] and feet (4, 3) [m] (world)."""
        trunk = TrunkReference(
            com_pos=np.array(com_pos, dtype=float),
            com_vel=np.zeros(3),
            com_acc=np.zeros(3),
            R_des=rpy_to_matrix_zyx(0.0, 0.0, yaw),
            omega=np.zeros(3),
            omega_dot=np.zeros(3),
        )
        self._out = PlannerOutput(
            trunk=trunk,
            feet_pos=np.array(feet_pos, dtype=float),
            feet_vel=np.zeros((4, 3)),
            stance=np.ones(4, dtype=bool),
            load_scale=np.ones(4),
            normals=np.tile([0.0, 0.0, 1.0], (4, 1)),
        )

    def update(self, t: float, state: RobotState, command: Command, map_view: MapView | None = None) -> PlannerOutput:
        """The (constant) references at time t [s]; the command is ignored (this planner stands)."""
        if self._out is None:
            raise RuntimeError("StandPlanner.update called before reset")
        return self._out

    @property
    def status(self) -> PlannerStatus:
        """Standing: no touchdowns, no reflexes."""
        return PlannerStatus(phase="stand")
