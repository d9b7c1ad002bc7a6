"""Slip detection and recovery (Section V-A): a loaded stance foot that moves is slipping.

Detection from the foot's velocity (estimated from the joint encoders and the base twist); on a slip the
friction coefficient under that foot is estimated from the ratio of tangential to normal ground force at
the onset (the force the contact could not hold) and passed to the trunk controller, which then keeps
the foot's force inside the smaller cone; the joint impedance bounds the position error (the foot's
reference follows the foot once it has slid more than a few centimetres).
"""

from __future__ import annotations

import numpy as np

__all__ = ["estimate_friction", "slipping"]


def slipping(foot_vel: np.ndarray, speed_mps: float) -> bool:
    """Whether a stance foot moving at ``foot_vel`` (3,) [m/s] is slipping (faster than ``speed_mps``)."""
    return float(np.linalg.norm(foot_vel)) > speed_mps


def estimate_friction(grf: np.ndarray, normal: np.ndarray, mu_min: float, mu_max: float) -> float:
    """Friction coefficient the slipping contact could hold: |f_t| / f_n of the GRF (3,) [N] about the unit
    ``normal`` (3,), clipped to [mu_min, mu_max]; mu_min when the normal force is not positive."""
    fn = float(grf @ normal)
    if fn <= 1e-6:
        return mu_min
    ft = float(np.linalg.norm(grf - fn * normal))
    return float(np.clip(ft / fn, mu_min, mu_max))
