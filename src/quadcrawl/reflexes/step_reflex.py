"""Step reflex (Section V-C, Fig. 13, eqs. 22-23): a frontal impact during the swing-up phase retracts the
foot backwards and upwards in the swing frame, along alpha_rfx = atan2(r_z, r_x), and the swing then goes
on over the obstacle to the foothold (with the searching motion still possible).

Detection (ours, the paper gives the cone only): the swing foot's estimated GRF exceeds ``threshold_n``
inside a cone of half-angle ``cone_deg`` around the swing frame's backward axis (a force that opposes the
swing), and the foot lags its reference by more than ``lag_m`` along the swing X axis (so the leg's own
acceleration, which also shows in the torque-based GRF estimate, is not taken for an impact).

Held foot (ours, the paper has none): a foot caught on a riser's face while it rises is held there by friction,
and the force on it is then mostly *vertical* (it opposes the rise), outside Fig. 13's cone about the swing's
backward axis; the foot may even be ahead of its reference along that axis (a swing frame tilted to the step
first moves the reference back). Measured on a degraded-map flight (stairs course 7, t = 18.2 s): a front foot
4 cm before a riser, 0.14 s into a 2 m/s rise, 9 cm under its reference and 3 cm ahead of it, with 775 N on
it, 43 deg from the backward axis and 21 deg from the reference's backward motion; it stayed wedged 0.4 s and
the trunk slid back down the flight. With ``held_reflex`` the same test is also made about the reference's
own motion (:func:`held_foot`): in swing-up, a force over the threshold within the cone about -v_ref, the
foot stopped (or thrown off) and lagging by more than ``held_lag_m`` along v_ref starts the same reflex; only for
a reference that rises and a force with no upward part (the ground's support is no riser's face).

Missed reflex (V-C): an impact detected in swing-down does not trigger the reflex then; it is scheduled for
the beginning of that leg's next swing, which then starts with the retraction (r_x = 0: straight up by r_z).
The reflex's own motion (:class:`~quadcrawl.planning.swing.StepReflexTrajectory`) is the planner's.

Trunk lift (ours, the paper has none): a reflex whose leg has a joint at a limit cannot follow its retraction.
Measured on blind stairs (rough courses 101 and 109): a front foot that lifted off a few cm short of a riser, the
trunk pitched to the flight, met its HFE upper limit 5-6 cm up; then the leg can raise its foot only by moving it
forward (knee flexion), into the riser, and the foot stayed wedged there through two reflexes (~1.5 s) and was set
down short of the riser again. Raising the hip gives the foot its height back: the trunk rises by up to
``lift_m`` at ``lift_speed_mps`` (no more than the stance legs can extend) and comes back down in the next body
motion, which starts from the actual CoM (as the height reflex does, V-B).
"""

from __future__ import annotations

import logging

import numpy as np

from quadcrawl.config import StepReflexParams

__all__ = ["StepReflex", "TrunkLift", "frontal_impact", "held_foot", "retraction_angle"]

log = logging.getLogger(__name__)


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
    reference, and not following it at all: either stopped (slower than half its reference's speed) or
    thrown off it (its velocity off the reference's by more than the reference's speed: a rebound).

    A free swing leg that accelerates shows a force in the torque-based GRF estimate too, and its foot lags
    its reference: measured on the 22 deg ramp, 60-100 N backwards with 3-6 cm of lag, while the foot flew
    at 0.6-1.1 times its reference's speed, 7-10 cm clear of the ground. A foot held by a riser moved at
    0.07-0.16 times its reference's speed; one that bounced off a riser's face, 5 times (stairs-blind)."""
    return _held_along(grf, R_WS[:, 0], foot_pos, foot_ref, threshold_n, cone_deg, lag_m, foot_vel, foot_ref_vel)


def held_foot(
    grf: np.ndarray,
    foot_pos: np.ndarray,
    foot_ref: np.ndarray,
    foot_vel: np.ndarray,
    foot_ref_vel: np.ndarray,
    threshold_n: float,
    cone_deg: float,
    lag_m: float,
) -> bool:
    """Whether the swing foot is held by something against its reference's motion (ours, module docstring):
    :func:`frontal_impact`'s test with the swing's X axis replaced by the reference's direction of motion
    v_ref / |v_ref| (a rise along a riser's face, held there by friction: the force is then mostly vertical), for
    a reference that rises (at least 30 deg above the horizontal) and a force that does not push the foot up.
    grf (3,) [N], the foot's and its reference's positions (3,) [m] and velocities (3,) [m/s] (world)."""
    ref_vel = np.asarray(foot_ref_vel, dtype=float)
    speed = float(np.linalg.norm(ref_vel))
    if speed < 0.2:  # a reference that barely moves holds nothing back
        return False
    # A rise, held down: the reference climbs at least 30 deg above the horizontal and nothing pushes the foot
    # up (a foot dragged along a tread at a step-down swing's start feels the ground's support, 133 N up and 81 N
    # back, and lags 4 cm: stairs course 0 on the way down; that is no riser's face).
    if float(ref_vel[2]) < 0.5 * speed or float(grf[2]) > 0.0:
        return False
    return _held_along(grf, ref_vel / speed, foot_pos, foot_ref, threshold_n, cone_deg, lag_m, foot_vel, ref_vel)


def _held_along(
    grf: np.ndarray,
    axis: np.ndarray,
    foot_pos: np.ndarray,
    foot_ref: np.ndarray,
    threshold_n: float,
    cone_deg: float,
    lag_m: float,
    foot_vel: np.ndarray | None,
    foot_ref_vel: np.ndarray | None,
) -> bool:
    """The impact test about a unit ``axis`` (3,) the foot should move along: the force within ``cone_deg``
    of -axis, the foot held back (with the velocities) and lagging its reference by ``lag_m`` along it."""
    mag = float(np.linalg.norm(grf))  # the force first: on most swing ticks it rejects alone
    if mag < threshold_n:
        return False
    if float(-axis @ grf) < mag * np.cos(np.deg2rad(cone_deg)):
        return False
    if foot_vel is not None and foot_ref_vel is not None:
        v_ref = float(axis @ foot_ref_vel)
        if v_ref < 0.2 or float(axis @ foot_vel) > 0.3 * v_ref:
            return False
        speed_ref = float(np.linalg.norm(foot_ref_vel))
        stopped = float(np.linalg.norm(foot_vel)) < 0.5 * speed_ref
        thrown_off = float(np.linalg.norm(np.asarray(foot_vel) - foot_ref_vel)) > speed_ref
        if not (stopped or thrown_off):
            return False
    lag = float(axis @ (foot_ref - foot_pos))
    return lag > lag_m


def retraction_angle(r_x: float, r_z: float) -> float:
    """alpha_rfx = atan2(r_z, r_x) [rad] (Section V-C) for the distance r_x [m] already covered along the
    swing X axis (eq. 23) and the maximum vertical retraction r_z [m]."""
    return float(np.arctan2(r_z, r_x))


class StepReflex:
    """Impact detection during the swing and the missed reflexes scheduled per leg (Section V-C).

    ``count`` is the number of reflexes started (immediate or scheduled), for the metrics.
    """

    def __init__(self, params: StepReflexParams) -> None:
        self.params = params
        self.reset()

    def reset(self) -> None:
        """No reflex scheduled, none counted."""
        self.pending = [False] * 4  # reflexes missed in swing-down, done at the leg's next swing
        self.count = 0

    def check(
        self,
        leg: int,
        swing_up: bool,
        grf: np.ndarray,
        R_WS: np.ndarray,
        foot_pos: np.ndarray,
        foot_ref: np.ndarray,
        foot_vel: np.ndarray,
        foot_ref_vel: np.ndarray,
    ) -> bool:
        """Whether the swing foot of ``leg`` hit an obstacle in front while rising (start the reflex now); an
        impact in swing-down schedules the reflex for the leg's next swing instead (and returns False)."""
        p = self.params
        if not p.enabled:
            return False
        # In swing-down a touchdown's friction also pushes the foot back; only a force close to horizontal
        # (a riser hit: half the cone) counts as a missed reflex there.
        cone = p.cone_deg if swing_up else 0.5 * p.cone_deg
        hit = frontal_impact(grf, R_WS, foot_pos, foot_ref, p.threshold_n, cone, p.lag_m, foot_vel, foot_ref_vel)
        if not hit and swing_up and p.held_reflex:  # a foot held on a riser's face while it rises (ours)
            hit = held_foot(grf, foot_pos, foot_ref, foot_vel, foot_ref_vel, p.threshold_n, p.cone_deg, p.held_lag_m)
        if hit and not swing_up:
            if not self.pending[leg]:
                log.debug("missed step reflex on leg %d: scheduled for its next swing", leg)
            self.pending[leg] = True
            return False
        return hit

    def take_pending(self, leg: int) -> bool:
        """Whether a missed reflex of ``leg`` is due at this swing's start (and clear it)."""
        due = self.params.enabled and self.pending[leg]
        self.pending[leg] = False
        return due

    def started(self, leg: int, t: float) -> None:
        """Count a reflex started on ``leg`` at time t [s]."""
        self.count += 1
        log.debug("step reflex on leg %d at t=%.2f", leg, t)


class TrunkLift:
    """The trunk's rise ``offset(t)`` [m] (>= 0) after a step reflex at a joint limit (module docstring):
    ``start`` it with the rise the stance legs allow, ``end`` it at the next body motion; ``count`` starts."""

    def __init__(self, params: StepReflexParams) -> None:
        self.params = params
        self.t0: float | None = None  # [s] when the rise started (None: no rise)
        self.height = 0.0  # [m] how high it goes
        self.count = 0

    def reset(self) -> None:
        """No rise, none counted."""
        self.end()
        self.count = 0

    def end(self) -> None:
        """The body motion starts from the actual (raised) CoM: no offset any more."""
        self.t0, self.height = None, 0.0

    @property
    def active(self) -> bool:
        """Whether the trunk is being (or has been) raised since the last body-motion start."""
        return self.t0 is not None

    def start(self, t: float, room_m: float) -> bool:
        """A reflex at a joint limit at time t [s]; ``room_m`` [m] how far the stance legs can still extend.
        Returns whether a rise starts (not when one is already on, nor without room, nor when disabled)."""
        p = self.params
        height = min(p.lift_m, room_m)
        if self.active or p.lift_m <= 0.0 or height <= 0.0:
            return False
        self.t0, self.height = t, height
        self.count += 1
        log.debug("trunk lift of %.3f m at t=%.2f (step reflex at a joint limit)", height, t)
        return True

    def offset(self, t: float) -> float:
        """[m] the rise at time t [s]: up at ``lift_speed_mps`` to ``height``."""
        if self.t0 is None:
            return 0.0
        return min(self.height, self.params.lift_speed_mps * max(t - self.t0, 0.0))

    def rate(self, t: float) -> float:
        """[m/s] the rise's rate at time t [s] (``lift_speed_mps`` while rising, 0 once up)."""
        if self.t0 is None or self.offset(t) >= self.height:
            return 0.0
        return self.params.lift_speed_mps
