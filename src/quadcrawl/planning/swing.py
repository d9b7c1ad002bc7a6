"""Swing trajectory (Section IV-A, eq. 13, Fig. 8) and the searching motion.

In the swing frame S (blind: the terrain frame; columns x_t, y_t, n_t in the world), p(t) goes from (0, 0)
to the step s_DeltaL_xy in X and Y by a quintic, and in Z by two quintics through the apex of height
s_DeltaL_z at T_sw * chi, ending at the target's height. The foot reference is the actual foot position at
lift-off plus p (eq. 13). After T_sw, if no touchdown happened, the *searching motion* continues the foot
linearly along -n_t until haptic touchdown or the workspace limit (checked by the planner).
"""

from __future__ import annotations

import numpy as np

from quadcrawl.mathx.quintic import Quintic, SwingZProfile, swing_z_two_pieces
from quadcrawl.reflexes.step_reflex import retraction_angle

__all__ = ["StepReflexTrajectory", "SwingTrajectory"]


class SwingTrajectory:
    """One leg's swing: from ``foot_liftoff`` (3,) [m] to ``foot_target`` (3,) [m] (world) in ``duration``
    [s], expressed in the swing frame ``R_WS`` (3, 3); apex ``step_height`` [m] at ``apex_ratio``; search
    along -R_WS[:, 2] (or -``search_normal`` (3,), unit) at ``search_speed`` [m/s] after the end."""

    def __init__(
        self,
        foot_liftoff: np.ndarray,
        foot_target: np.ndarray,
        R_WS: np.ndarray,
        duration: float,
        step_height: float,
        apex_ratio: float,
        search_speed: float,
        search_normal: np.ndarray | None = None,
    ) -> None:
        self.p_lo = np.array(foot_liftoff, dtype=float)
        self.p_tg = np.array(foot_target, dtype=float)
        self.R = np.array(R_WS, dtype=float)
        self.step_height = step_height
        self.apex_ratio = apex_ratio
        self.search_speed = search_speed
        d = self.R.T @ (self.p_tg - self.p_lo)  # the step in the swing frame
        self.d = d
        self.xy = Quintic.rest_to_rest(np.zeros(2), d[:2], duration)
        self.z: SwingZProfile = swing_z_two_pieces(max(step_height, d[2] + 0.02), duration, apex_ratio, d[2])
        self.duration = duration
        # Plain-float copies for `reference` (called every tick): cheaper than products of tiny arrays.
        self._R_rows = self.R.tolist()
        self._p_lo = self.p_lo.tolist()
        self._p_tg = self.p_tg.tolist()
        # the searching motion's direction (up): the swing frame's Z axis, or the terrain normal given
        self._search = (self.R[:, 2] if search_normal is None else np.asarray(search_normal, dtype=float)).tolist()

    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray, bool]:
        """(foot position (3,), velocity (3,), searching) in the world at swing time t [s]."""
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = self._R_rows
        if t <= self.duration:
            (x, y), (vx, vy), _ = self.xy.eval_floats(t)
            z, vz, _ = self.z.eval(t)
            l0, l1, l2 = self._p_lo
            # eq. (13): the lift-off foot plus p(t) (swing frame) rotated into the world
            p = np.array(
                [
                    l0 + (r00 * x + r01 * y + r02 * z),
                    l1 + (r10 * x + r11 * y + r12 * z),
                    l2 + (r20 * x + r21 * y + r22 * z),
                ]
            )
            v = np.array(
                [r00 * vx + r01 * vy + r02 * vz, r10 * vx + r11 * vy + r12 * vz, r20 * vx + r21 * vy + r22 * vz]
            )
            return p, v, False
        # searching: along -n_t (the swing frame's Z axis, or the normal given) from the target
        depth = self.search_speed * (t - self.duration)
        g0, g1, g2 = self._p_tg
        s = self.search_speed
        r02, r12, r22 = self._search
        return (
            np.array([g0 - depth * r02, g1 - depth * r12, g2 - depth * r22]),
            np.array([-s * r02, -s * r12, -s * r22]),
            True,
        )

    def swing_up(self, t: float) -> bool:
        """Whether the foot is still rising (before the apex): where the step reflex may trigger."""
        return t < self.z.t_apex

    def touchdown_allowed(self, t: float, fraction: float) -> bool:
        """Whether a haptic touchdown is accepted at swing time t [s]: after ``fraction`` of the swing (the
        foot has left the ground; earlier contacts are the lift-off itself) or while searching."""
        return t >= fraction * self.duration

    def past_obstacle(self, foot_pos: np.ndarray) -> bool:
        """Whether a contact of the foot at ``foot_pos`` (3,) [m] may be a foothold: always (no obstacle known)."""
        return True

    def reschedule(self, t_now: float, duration_new: float) -> bool:
        """Time rescheduling (Section IV-D) of the remaining swing to end at ``duration_new`` [s]; the new
        polynomials pass through the current point. Returns False (and changes nothing) when the switch is
        too close to the new end (eq. 21's start point would blow up) or the swing is already over."""
        if t_now >= self.duration or duration_new <= t_now or t_now / duration_new > 0.8:
            return False
        xy = self.xy.reschedule(t_now, duration_new)
        chi = self.apex_ratio
        t_apex_new = chi * duration_new
        if t_now < self.z.t_apex:
            if t_now >= 0.8 * t_apex_new:
                return False
            rise = self.z.rise.reschedule(t_now, t_apex_new)
            fall = Quintic.rest_to_rest(
                self.z.fall.eval(0.0)[0], self.z.fall.eval(self.z.fall.duration)[0], duration_new - t_apex_new
            )
        else:
            t_fall = t_now - self.z.t_apex
            rise = self.z.rise
            fall_new = duration_new - self.z.t_apex
            if t_fall >= 0.8 * fall_new:
                return False
            fall = self.z.fall.reschedule(t_fall, fall_new)
        self.xy = xy
        self.z = SwingZProfile(rise, fall)
        self.duration = duration_new
        return True


class StepReflexTrajectory:
    """The step reflex's foot motion (Section V-C, eqs. 22-23; detection in
    :mod:`quadcrawl.reflexes.step_reflex`) from the impact point ``foot_now`` (3,) [m]: back and up by (-r_x, +r_z) in
    the swing frame (the direction alpha_rfx) over 40 % of T_rfx, then a swing over the obstacle to the
    original ``foot_target`` in the remaining 60 %, staying high until most of it is done (and the searching
    motion after it). Same interface as
    :class:`~quadcrawl.planning.swing.SwingTrajectory` (``reference``, ``touchdown_allowed``).

    Ours, for risers hit close to the foot (the paper gives none of these): the retraction goes back by at
    least ``back_min`` [m] (straight up, the foot would scrape the riser it is pressed on, and its friction
    holds it down); the foothold is at least ``past_obstacle`` [m] beyond the impact point along the swing X
    axis (a foot set on the edge of a step slides off it); and no touchdown is taken before the reference is
    ``past_obstacle / 2`` beyond the impact point, nor while the foot itself is short of that (a contact
    before that is the riser again, not a foothold). An impact while the reference is still short of it starts
    the reflex again from there (:meth:`swing_up`).
    """

    def __init__(
        self,
        foot_now: np.ndarray,
        foot_target: np.ndarray,
        R_WS: np.ndarray,
        r_x: float,
        r_z: float,
        t_reflex: float,
        search_speed: float,
        back_min: float = 0.0,
        past_obstacle: float = 0.0,
    ) -> None:
        self.R = np.array(R_WS, dtype=float)
        self.alpha = retraction_angle(r_x, r_z)
        foot = np.asarray(foot_now, dtype=float)
        self.p_lo = foot  # the impact point: where a reflex started again measures its r_x (eq. 23) from
        self.p_up = foot + self.R @ np.array([-max(r_x, back_min, 0.0), 0.0, r_z])
        self.t_retract = 0.4 * t_reflex
        self.retract = Quintic.rest_to_rest(foot, self.p_up, self.t_retract)
        x_axis = self.R[:, 0]
        target = np.array(foot_target, dtype=float)
        short = float(x_axis @ (foot - target)) + past_obstacle  # [m] the foothold is short of foot + past by this
        if short > 0.0:
            target += short * x_axis
        # Over the obstacle: the foot keeps its height while most of the step is done (apex late, at 75 %,
        # where the quintic has covered ~90 % of the way) and only then comes down to the foothold.
        self.forward = SwingTrajectory(self.p_up, target, R_WS, t_reflex - self.t_retract, 0.03, 0.75, search_speed)
        self.p_tg = self.forward.p_tg
        self.duration = t_reflex
        # the forward time at which the reference is past_obstacle / 2 beyond the impact point (the quintic in
        # X is monotonic: bisection)
        self.x_clear = float(x_axis @ foot) + 0.5 * past_obstacle  # [m] along the swing X axis (world origin)
        x_fwd = self.x_clear - float(x_axis @ self.p_up)  # the same in the forward swing's X
        self.t_clear = self.t_retract + _time_reaching(self.forward.xy, 0, x_fwd, self.forward.duration)

    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray, bool]:
        """(foot position (3,), velocity (3,), searching) at reflex time t [s]."""
        if t < self.t_retract:
            p, v, _ = self.retract.eval(t)
            return p, v, False
        return self.forward.reference(t - self.t_retract)

    def touchdown_allowed(self, t: float, fraction: float) -> bool:
        """Haptic touchdown only in the forward part, after ``fraction`` of it and past the obstacle."""
        return t >= max(self.t_retract + fraction * self.forward.duration, self.t_clear)

    def past_obstacle(self, foot_pos: np.ndarray) -> bool:
        """Whether the foot at ``foot_pos`` (3,) [m] is past the obstacle (a contact short of it is the riser)."""
        return float(self.R[:, 0] @ foot_pos) >= self.x_clear

    def swing_up(self, t: float) -> bool:
        """An impact is the obstacle again (a new reflex) while the forward reference is short of it."""
        return self.t_retract <= t < self.t_clear

    def reschedule(self, t_now: float, duration_new: float) -> bool:
        """A running reflex is not rescheduled."""
        return False


def _time_reaching(q: Quintic, axis: int, value: float, duration: float) -> float:
    """The first time in [0, duration] [s] at which the monotonic quintic ``q``'s coordinate ``axis`` reaches
    ``value`` (0 if it starts there or beyond, ``duration`` if it never gets there)."""
    start, end = float(q.eval(0.0)[0][axis]), float(q.eval(duration)[0][axis])
    if (value - start) * (end - start) <= 0.0:
        return 0.0
    if (value - end) * (end - start) >= 0.0:
        return duration
    lo, hi = 0.0, duration
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        if (float(q.eval(mid)[0][axis]) - value) * (end - start) < 0.0:
            lo = mid
        else:
            hi = mid
    return hi
