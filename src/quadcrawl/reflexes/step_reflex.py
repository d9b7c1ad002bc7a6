"""Step reflex (Section V-C, Fig. 13, eqs. 22-23): a frontal impact during the swing-up phase retracts the
foot backwards and upwards in the swing frame, along alpha_rfx = atan2(r_z, r_x), and the swing then goes
on over the obstacle to the foothold (with the searching motion still possible).

Detection (ours, the paper gives the cone only): the swing foot's estimated GRF exceeds ``threshold_n``
inside a cone of half-angle ``cone_deg`` around the swing frame's backward axis (a force that opposes the
swing), and the foot lags its reference by more than ``lag_m`` along the swing X axis (so the leg's own
acceleration, which also shows in the torque-based GRF estimate, is not taken for an impact).
"""

from __future__ import annotations

import numpy as np

from quadcrawl.mathx.quintic import Quintic
from quadcrawl.planning.swing import SwingTrajectory

__all__ = ["StepReflexTrajectory", "frontal_impact", "retraction_angle"]


def frontal_impact(
    grf: np.ndarray,
    R_WS: np.ndarray,
    foot_pos: np.ndarray,
    foot_ref: np.ndarray,
    threshold_n: float,
    cone_deg: float,
    lag_m: float,
    foot_vel: np.ndarray | None = None,
    foot_ref_vel: np.ndarray | None = None,
) -> bool:
    """Whether the swing foot hit an obstacle in front (Fig. 13's cone). grf (3,) [N] force on the foot,
    R_WS (3, 3) swing frame, foot_pos / foot_ref (3,) [m] measured and desired foot (world); with the
    velocities (3,) [m/s] the foot must also be held back: moving forward at less than 30 % of its
    reference (a free foot follows its reference; a blocked one stops)."""
    if foot_vel is not None and foot_ref_vel is not None:
        v_ref = float(R_WS[:, 0] @ foot_ref_vel)
        if v_ref < 0.2 or float(R_WS[:, 0] @ foot_vel) > 0.3 * v_ref:
            return False
    mag = float(np.linalg.norm(grf))
    if mag < threshold_n:
        return False
    backward = -R_WS[:, 0]
    if float(backward @ grf) < mag * np.cos(np.deg2rad(cone_deg)):
        return False
    lag = float(R_WS[:, 0] @ (foot_ref - foot_pos))
    return lag > lag_m


def retraction_angle(r_x: float, r_z: float) -> float:
    """alpha_rfx = atan2(r_z, r_x) [rad] (Section V-C) for the distance r_x [m] already covered along the
    swing X axis (eq. 23) and the maximum vertical retraction r_z [m]."""
    return float(np.arctan2(r_z, r_x))


class StepReflexTrajectory:
    """The reflex's foot motion from the impact point ``foot_now`` (3,) [m]: back and up by (-r_x, +r_z) in
    the swing frame (the direction alpha_rfx) over 40 % of T_rfx, then a swing over the obstacle to the
    original ``foot_target`` in the remaining 60 %, staying high until most of it is done (and the searching
    motion after it). Same interface as
    :class:`~quadcrawl.planning.swing.SwingTrajectory` (``reference``, ``touchdown_allowed``)."""

    def __init__(
        self,
        foot_now: np.ndarray,
        foot_target: np.ndarray,
        R_WS: np.ndarray,
        r_x: float,
        r_z: float,
        t_reflex: float,
        search_speed: float,
    ) -> None:
        self.R = np.array(R_WS, dtype=float)
        self.alpha = retraction_angle(r_x, r_z)
        self.p_up = np.asarray(foot_now, dtype=float) + self.R @ np.array([-max(r_x, 0.0), 0.0, r_z])
        self.t_retract = 0.4 * t_reflex
        self.retract = Quintic.rest_to_rest(np.asarray(foot_now, dtype=float), self.p_up, self.t_retract)
        # Over the obstacle: the foot keeps its height while most of the step is done (apex late, at 75 %,
        # where the quintic has covered ~90 % of the way) and only then comes down to the foothold.
        self.forward = SwingTrajectory(
            self.p_up, foot_target, R_WS, t_reflex - self.t_retract, 0.03, 0.75, search_speed
        )
        self.p_tg = self.forward.p_tg
        self.duration = t_reflex

    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray, bool]:
        """(foot position (3,), velocity (3,), searching) at reflex time t [s]."""
        if t < self.t_retract:
            p, v, _ = self.retract.eval(t)
            return p, v, False
        return self.forward.reference(t - self.t_retract)

    def touchdown_allowed(self, t: float, fraction: float) -> bool:
        """Haptic touchdown only in the forward part, after ``fraction`` of it."""
        return t >= self.t_retract + fraction * self.forward.duration

    def swing_up(self, t: float) -> bool:
        """No second reflex while one is running."""
        return False

    def reschedule(self, t_now: float, duration_new: float) -> bool:
        """A running reflex is not rescheduled."""
        return False
