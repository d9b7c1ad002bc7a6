"""Slip detection and recovery (Section V-A): a loaded stance foot that moves is slipping.

Detection from the foot's velocity (estimated from the joint encoders and the base twist). On a slip the
contact's friction cone is estimated online from the sliding itself (:func:`estimate_cone`): a sliding
foot moves in the surface's tangent plane, and Coulomb friction acts against the sliding velocity, so the
local terrain normal is the part of the ground force orthogonal to the velocity, and the friction
coefficient is the ratio of the force along the velocity to that normal part (the force the contact
could not hold). Both are passed to the trunk controller, which then keeps that foot's force inside the
estimated cone until the foot's next touchdown (the crawl planner does this, averaging force and velocity
over the sliding episode).

Measured in the MuJoCo world (pyramidal friction cones): the friction force of a sliding foot is not
antiparallel to its velocity (12-16 deg off in the tangent plane, true contact forces too) and a chattering
foot's velocity leaves the tangent plane, so the estimated normal is off by ~8 deg on flat ground and by
~13 deg (median) on the 22 deg ramp, where the terrain plane's normal is within 0.3 deg away from the
ramp's edges; the planner therefore keeps the plane's normal by default (``controller.slip.estimate_normal``) and takes
mu about it, with :func:`estimate_friction`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = ["SlipCone", "estimate_cone", "estimate_friction", "slipping"]


def slipping(foot_vel: np.ndarray, speed_mps: float) -> np.ndarray:
    """Whether stance feet moving at ``foot_vel`` (3,) or (n, 3) [m/s] are slipping: faster than
    ``speed_mps`` (a bool, or (n,) bools)."""
    v = np.asarray(foot_vel, dtype=float)
    return (v * v).sum(axis=-1) > speed_mps * abs(speed_mps)  # |v| > speed, without the square root


def estimate_friction(grf: np.ndarray, normal: np.ndarray, mu_min: float, mu_max: float) -> float:
    """Friction coefficient the slipping contact could hold: |f_t| / f_n of the GRF (3,) [N] about the unit
    ``normal`` (3,), clipped to [mu_min, mu_max]; mu_min when the normal force is not positive."""
    fn = float(grf @ normal)
    if fn <= 1e-6:
        return mu_min
    ft = float(np.linalg.norm(grf - fn * normal))
    return float(np.clip(ft / fn, mu_min, mu_max))


class SlipCone(NamedTuple):
    """Friction cone estimated at a sliding contact: unit ``normal`` (3,) and coefficient ``mu``."""

    normal: np.ndarray
    mu: float


def estimate_cone(
    grf: np.ndarray,
    slip_vel: np.ndarray,
    fallback_normal: np.ndarray,
    mu_min: float,
    mu_max: float,
    max_tilt_rad: float = np.pi / 3,
) -> SlipCone:
    """Terrain normal and friction coefficient at a contact sliding with ``slip_vel`` (3,) [m/s] under the
    ground force ``grf`` (3,) [N] (Section V-A).

    The sliding foot stays on the surface, so the velocity is tangent to it, and Coulomb friction opposes
    it: with v = slip_vel / |slip_vel|, the normal force is f_n = f - (f . v) v, the normal n = f_n / |f_n|
    and mu = -(f . v) / |f_n|. The estimate is rejected (``fallback_normal`` is kept and mu is taken about
    it, as :func:`estimate_friction`) when the velocity is too small to give a direction, when the force
    pushes along the sliding instead of against it, or when the normal would tilt more than
    ``max_tilt_rad`` from ``fallback_normal``. mu is clipped to [mu_min, mu_max].
    """
    f = np.asarray(grf, dtype=float)
    vel = np.asarray(slip_vel, dtype=float)
    n0 = np.asarray(fallback_normal, dtype=float)
    speed = float(np.linalg.norm(vel))
    if speed > 1e-6:
        v = vel / speed
        along = float(f @ v)  # friction: negative when it opposes the sliding
        f_n = f - along * v
        fn = float(np.linalg.norm(f_n))
        if along < 0.0 and fn > 1e-6:
            n = f_n / fn
            if float(n @ n0) >= np.cos(max_tilt_rad):
                return SlipCone(n, float(np.clip(-along / fn, mu_min, mu_max)))
    return SlipCone(n0 / np.linalg.norm(n0), estimate_friction(f, n0 / np.linalg.norm(n0), mu_min, mu_max))
