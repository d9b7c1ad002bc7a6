"""Step reflex (Section V-C, Fig. 13, eqs. 22-23): a frontal impact during the swing-up phase retracts the
foot backwards and upwards in the swing frame, along alpha_rfx = atan2(r_z, r_x), and the swing then goes
on over the obstacle to the foothold (with the searching motion still possible).

Detection (ours, the paper gives the cone only): the swing foot's estimated GRF exceeds ``threshold_n``
inside a cone of half-angle ``cone_deg`` around the swing frame's backward axis (a force that opposes the
swing), and the foot lags its reference by more than ``lag_m`` along the swing X axis (so the leg's own
acceleration, which also shows in the torque-based GRF estimate, is not taken for an impact).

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

__all__ = ["StepReflex", "TrunkLift", "frontal_impact", "retraction_angle"]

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
    mag = float(np.linalg.norm(grf))  # the force first: on most swing ticks it rejects alone
    if mag < threshold_n:
        return False
    backward = -R_WS[:, 0]
    if float(backward @ grf) < mag * np.cos(np.deg2rad(cone_deg)):
        return False
    if foot_vel is not None and foot_ref_vel is not None:
        v_ref = float(R_WS[:, 0] @ foot_ref_vel)
        if v_ref < 0.2 or float(R_WS[:, 0] @ foot_vel) > 0.3 * v_ref:
            return False
        speed_ref = float(np.linalg.norm(foot_ref_vel))
        stopped = float(np.linalg.norm(foot_vel)) < 0.5 * speed_ref
        thrown_off = float(np.linalg.norm(np.asarray(foot_vel) - foot_ref_vel)) > speed_ref
        if not (stopped or thrown_off):
            return False
    lag = float(R_WS[:, 0] @ (foot_ref - foot_pos))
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
