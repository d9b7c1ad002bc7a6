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

import logging
import math
from typing import NamedTuple

import numpy as np

from quadcrawl.config import SlipParams

__all__ = ["SlipCone", "SlipDetector", "estimate_cone", "estimate_friction", "slipping", "tangential"]

log = logging.getLogger(__name__)


def slipping(foot_vel: np.ndarray, speed_mps: float) -> np.ndarray:
    """Whether stance feet moving at ``foot_vel`` (3,) or (n, 3) [m/s] are slipping: faster than
    ``speed_mps`` (a bool, or (n,) bools)."""
    v = np.asarray(foot_vel, dtype=float)
    return (v * v).sum(axis=-1) > speed_mps * abs(speed_mps)  # |v| > speed, without the square root


def tangential(v: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """The part of ``v`` (3,) or (n, 3) in the plane of the unit ``normal`` (3,): v - (v . n) n."""
    v = np.asarray(v, dtype=float)
    return v - (v @ normal)[..., None] * normal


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


def _norm3(v: np.ndarray) -> float:
    """Euclidean norm of a 3-vector, on plain floats (np.linalg.norm costs microseconds on such arrays)."""
    x, y, z = v.tolist()
    return math.sqrt(x * x + y * y + z * z)


class SlipDetector:
    """Section V-A on the loaded stance feet, every trunk tick: which feet slip, and the friction cone under each
    (``mu`` (4,), and with ``params.estimate_normal`` a per-foot normal), kept until the foot's next touchdown.

    ``friction_mu`` is the cone coefficient assumed where no slip was seen. A slip is a foot faster than
    ``speed_mps`` for ``ticks`` trunk ticks (not a landing bounce) that slid ``min_slide_m`` meanwhile (not a
    contact's stick-slip chatter, which stops by itself); one detection per sliding episode. The cone is
    estimated from the force and velocity averaged over the episode's ticks.
    """

    def __init__(self, params: SlipParams, friction_mu: float) -> None:
        self.params = params
        self.friction_mu = friction_mu
        self.reset(np.zeros((4, 3)))

    def reset(self, feet_pos_in_world: np.ndarray) -> None:
        """No slip anywhere; the feet (4, 3) [m] are where they touched down."""
        self.mu = np.full(4, self.friction_mu)  # friction cone coefficient per foot for the trunk controller
        self.normal_override = np.full((4, 3), np.nan)  # per-foot contact normal estimated at a slip (NaN: none)
        self.slipped = np.zeros(4, dtype=bool)  # a slip was detected since the leg's last touchdown
        self.count = 0  # slips detected so far
        self.touchdown_pos = np.array(feet_pos_in_world, dtype=float)  # where each stance foot touched down [m]
        self._ticks = np.zeros(4, dtype=int)  # consecutive fast ticks of the current sliding episode
        self._start = np.zeros((4, 3))  # where the foot was when its current sliding episode started [m]
        self._vel_sum = np.zeros((4, 3))  # sums over the current sliding episode (the cone estimate's window)
        self._grf_sum = np.zeros((4, 3))
        self._fired = np.zeros(4, dtype=bool)  # the current episode was detected as a slip

    def on_touchdown(self, leg: int, foot_pos_in_world: np.ndarray) -> None:
        """A new contact of ``leg``: the default friction and the plane's normal again."""
        self.touchdown_pos[leg] = foot_pos_in_world
        self.mu[leg] = self.friction_mu
        self.normal_override[leg] = np.nan
        self.slipped[leg] = False
        self._ticks[leg] = 0

    def update(self, t: float, st, unloaded_leg: int | None, plane_normal: np.ndarray) -> list[int]:
        """Check every loaded stance foot of the state estimate ``st`` (``unloaded_leg``: the leg being unloaded,
        in swing or being loaded, or None); returns the legs whose slip was detected on this tick.

        A slip is a foot sliding on the ground under load (ours, where V-A says "stance foot"): the foot's
        velocity and its slide are taken in the terrain plane (``plane_normal``), and only while its contact flag
        says it carries load. A stance foot the trunk's rocking lifted and sets down again moves fast, mostly
        along the normal, while it carries no load: a1's front feet on flat ground did so at every hind swing
        (38 slips in 53 s)."""
        p = self.params
        fast = slipping(st.feet_vel, p.speed_mps).tolist()
        if True not in fast:  # the speed in the plane is never more than the speed: most ticks end here
            self._ticks[:] = 0
            return []
        n = np.asarray(plane_normal, dtype=float)
        fast = slipping(tangential(st.feet_vel, n), p.speed_mps).tolist()
        loaded = st.contacts.tolist()
        detected = []
        for leg in range(4):
            if leg == unloaded_leg or not fast[leg] or not loaded[leg]:
                self._ticks[leg] = 0
                continue
            if self._ticks[leg] == 0:  # a sliding episode starts
                self._start[leg] = st.feet_pos[leg]
                self._vel_sum[leg] = 0.0
                self._grf_sum[leg] = 0.0
                self._fired[leg] = False
            self._ticks[leg] += 1
            self._vel_sum[leg] += st.feet_vel[leg]
            self._grf_sum[leg] += st.grf[leg]
            if (
                not self._fired[leg]
                and self._ticks[leg] >= p.ticks
                and _norm3(tangential(st.feet_pos[leg] - self._start[leg], n)) >= p.min_slide_m
            ):
                self._fired[leg] = True
                self._estimate(t, leg, plane_normal)
                detected.append(leg)
        return detected

    def _estimate(self, t: float, leg: int, plane_normal: np.ndarray) -> None:
        """The friction cone under ``leg`` from its sliding episode. With ``estimate_normal`` the contact normal
        is the estimated one and mu is taken about it; without, the plane's normal stays and mu is the GRF's
        tangential/normal ratio about that normal (the cone the trunk controller then uses)."""
        p = self.params
        n = self._ticks[leg]
        grf = self._grf_sum[leg] / n
        vel = self._vel_sum[leg] / n
        self.count += 1
        self.slipped[leg] = True
        if p.estimate_normal:
            tilt = np.radians(p.normal_max_tilt_deg)
            cone = estimate_cone(grf, vel, plane_normal, p.mu_min, self.friction_mu, tilt)
            self.normal_override[leg] = cone.normal
            mu = cone.mu
        else:
            mu = estimate_friction(grf, plane_normal, p.mu_min, self.friction_mu)
        self.mu[leg] = max(min(self.mu[leg], p.mu_factor * mu), p.mu_min)
        log.debug("slip of leg %d at t=%.2f: mu -> %.2f", leg, t, self.mu[leg])

    def lost(self, feet_pos_in_world: np.ndarray, unloaded_leg: int | None) -> list[int]:
        """Loaded stance legs whose foot slid farther than ``foot_lost_m`` from where it touched down (off an
        edge, a stone rolling away), when ``restep_lost_feet`` is on; empty otherwise."""
        if not self.params.restep_lost_feet:
            return []
        lim = self.params.foot_lost_m
        return [
            leg
            for leg in range(4)
            if leg != unloaded_leg and _norm3(feet_pos_in_world[leg] - self.touchdown_pos[leg]) > lim
        ]

    def follow(self, feet_pos_in_world: np.ndarray, feet_ref: np.ndarray, unloaded_leg: int | None) -> None:
        """With ``follow_m`` > 0: a loaded foot's reference that slipped (rows of ``feet_ref``, changed in place)
        follows the foot beyond that error, so the impedance bounds the error of a foot that has slipped."""
        lim = self.params.follow_m
        if lim <= 0.0:
            return
        for leg in np.flatnonzero(self.slipped).tolist():
            if leg == unloaded_leg:
                continue
            err = feet_pos_in_world[leg] - feet_ref[leg]
            dist = _norm3(err)
            if dist > lim:
                feet_ref[leg] = feet_pos_in_world[leg] - err * (lim / dist)

    def normals(self, plane_normal: np.ndarray, stance: np.ndarray) -> np.ndarray:
        """Contact normals (4, 3) for the trunk controller: the terrain plane's under every foot, but the one
        estimated under a stance foot that slipped (V-A)."""
        out = np.empty((4, 3))
        out[:] = plane_normal
        for i in np.flatnonzero(self.slipped).tolist():
            if stance[i] and not math.isnan(self.normal_override[i, 0]):
                out[i] = self.normal_override[i]
        return out
