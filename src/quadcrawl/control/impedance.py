"""Joint impedance (Section II, Fig. 3): tau = tau_ff + Kp (q_d - q) + Kd (qd_d - qd), saturated at the actuators'
torque limits. It runs every 1 kHz tick from the joint encoders alone."""

from __future__ import annotations

import numpy as np

__all__ = ["JointImpedance"]


class JointImpedance:
    """PD about the joint references on top of the feed-forward torques; ``limits`` (12,) [Nm] per joint."""

    def __init__(self, kp: float, kd: float, limits: np.ndarray) -> None:
        self.kp = float(kp)  # [Nm/rad]
        self.kd = float(kd)  # [Nms/rad]
        self.limits = np.array(limits, dtype=float)
        self.limits.flags.writeable = False
        self._neg_limits = -self.limits

    def demand(
        self, tau_ff: np.ndarray, q_des: np.ndarray, qd_des: np.ndarray, q: np.ndarray, qd: np.ndarray
    ) -> np.ndarray:
        """The torque asked for (12,) [Nm], before saturation."""
        return tau_ff + (self.kp * (q_des - q) + self.kd * (qd_des - qd))  # PD first, as the paper writes it

    def saturate(self, tau: np.ndarray) -> np.ndarray:
        """``tau`` (12,) [Nm] clipped to +-limits (a new array)."""
        return np.minimum(np.maximum(tau, self._neg_limits), self.limits)  # np.clip, cheaper
