"""The blind crawl planner: the state machine of Fig. 5 driving body motion (Section III), heuristic
stepping (Section IV-A) with haptic touchdown and searching motion, and time rescheduling (Section IV-D).

One step ahead, from the actual state: at the start of every body motion (right after a touchdown and its
load phase, the trunk still) the terrain plane is fitted through the *actual* stance feet and the CoM and
orientation targets are computed from the *actual* feet and trunk (footnote 6); at every lift-off the
foothold is computed from the actual hip and foot.

Timing. Eq. (9)'s T_cycle = DeltaL / v is read as the time of a whole gait cycle (every leg steps once and
the trunk advances DeltaL), so the commanded speed is tracked; each leg's turn (load/unload + body motion +
swing) lasts T_cycle / 4 and is split by the duty factor D as in the paper: T_mb = (T_cycle/4 - T_lu) D,
T_sw = (T_cycle/4 - T_lu)(1 - D).

Footholds (eqs. 10-12) are computed in the horizontal frame at the user's heading (the integral of the
commanded yaw rate), about the CoM, from the hips relative to their centre: foothold = CoM + hip + off +
k * DeltaL_bar. Eq. (12) read literally is k = 1 (a full default step ahead of the hip); on HyQ that makes
the trunk advance ~1.25 default steps per cycle, because the CoM targets follow the feet, so the crawl
overshoots the set-point. k = 0.5 centres the step on the hip (from half a step ahead to half a step
behind) and walks ~0.9 of the set-point; the default k = 0.6 (``foothold_step_fraction``) was measured to
walk 0.096 m/s for 0.1 m/s on flat ground.
"""

from __future__ import annotations

import logging
import math

import numpy as np

from quadcrawl.config import ControllerParams
from quadcrawl.estimation.terrain_plane import PlaneFit, affine_fit, terrain_frame, terrain_roll_pitch, vertical_fit
from quadcrawl.estimation.terrain_smart import SmartTerrainEstimator
from quadcrawl.interface import Command, PlannerOutput, PlannerStatus, RobotState, TrunkReference
from quadcrawl.mathx.rotations import matrix_to_rpy, rpy_to_matrix_zyx
from quadcrawl.planning.body_motion import (
    BodyMotion,
    com_target_on_slope,
    robot_height,
    support_triangle_target,
    yaw_from_ipsilateral_feet,
)
from quadcrawl.planning.state_machine import CrawlStateMachine, Phase, Transition
from quadcrawl.planning.stepping import StepPlan, default_step, default_step_about_hip, phase_durations
from quadcrawl.planning.swing import SwingTrajectory
from quadcrawl.reflexes.slip import estimate_cone, estimate_friction, slipping
from quadcrawl.reflexes.step_reflex import StepReflexTrajectory, frontal_impact

__all__ = ["CrawlPlanner"]

log = logging.getLogger(__name__)


def _norm3(v: np.ndarray) -> float:
    """Euclidean norm of a 3-vector, on plain floats (np.linalg.norm costs microseconds on such arrays)."""
    x, y, z = v.tolist()
    return math.sqrt(x * x + y * y + z * z)


_ALL_STANCE = np.ones(4, dtype=bool)
_ALL_STANCE.setflags(write=False)
_FULL_LOAD = np.ones(4)
_FULL_LOAD.setflags(write=False)


class CrawlPlanner:
    """Planner of the statically stable crawl; ``hips_in_base`` (4, 3) [m] the HAA joints. The user's set-point
    comes with every :meth:`update` (a :class:`~quadcrawl.interface.Command`, horizontal frame)."""

    def __init__(self, params: ControllerParams, hips_in_base: np.ndarray) -> None:
        self.p = params
        self.sp = params.stepping
        self.hips_in_base = np.asarray(hips_in_base, dtype=float)
        self.smart = SmartTerrainEstimator(params.terrain.smart) if params.terrain.estimator == "smart" else None
        self.fit = affine_fit if params.terrain.estimator == "affine" else vertical_fit
        self.sm = CrawlStateMachine(params.sequence, 1.0, 1.0, self.sp.load_unload_time_s)
        self._clear()

    def _clear(self) -> None:
        """Counters and reflex state back to the start (shared by ``__init__`` and ``reset``)."""
        self.touchdowns = 0
        self.transitions: list[Transition] = []  # every transition so far (for logs and tests)
        self.contact_ticks = 0
        self.reschedules = 0  # active phases rescheduled after a set-point change (Section IV-D)
        self.reflexes = {"step": 0, "height": 0, "slip": 0}  # reflex activations (Section V)
        self.mu = np.full(4, self.p.friction_mu)  # friction per foot passed to the trunk controller
        self.touchdown_pos = np.zeros((4, 3))  # where each stance foot touched down (world) [m]
        self.lost_leg: int | None = None
        self.slip_ticks = np.zeros(4, dtype=int)
        self._slip_start = np.zeros((4, 3))  # where the foot was when its current sliding episode started [m]
        self._slip_vel_sum = np.zeros((4, 3))  # sums over the current sliding episode (the cone estimate's window)
        self._slip_grf_sum = np.zeros((4, 3))
        self._slip_fired = np.zeros(4, dtype=bool)  # the current episode was detected as a slip
        self.slipped = np.zeros(4, dtype=bool)  # a slip was detected since the leg's last touchdown
        self.normal_override = np.full((4, 3), np.nan)  # per-foot contact normal estimated at a slip (NaN: none)
        self.reflex_pending = [False] * 4  # step reflexes missed in swing-down, done at the leg's next swing
        self.in_reflex = False
        self.height_offset = 0.0  # [m] trunk lowering of the height reflex (Section V-B)
        self.height_reflex_active = False
        self._swing_ref: tuple | None = None  # (swing, ts, swing.reference(ts)) of the current tick

    # -- set-up -------------------------------------------------------------------------------------------
    def reset(self, com_pos: np.ndarray, yaw: float, feet_pos: np.ndarray) -> None:
        """Start standing still at the given CoM (3,) [m], yaw [rad] and feet (4, 3) [m] (world)."""
        self._clear()
        self.feet_ref = np.array(feet_pos, dtype=float)
        self.touchdown_pos = self.feet_ref.copy()
        self.plane = self.fit(self.feet_ref)
        if self.smart is not None:
            self.smart.reset(self.plane.normal)
        self.plane_history: list[tuple[float, PlaneFit]] = []  # (t, plane) at every body-motion start
        self.height = self.p.body_height_m or robot_height(self.feet_ref, np.asarray(com_pos), self.plane.normal)
        rpy = np.array([0.0, 0.0, yaw])
        self.body = BodyMotion.plan(np.asarray(com_pos, float), rpy, np.asarray(com_pos, float), rpy, 1e-3)
        self.body_t0 = 0.0
        self.swing: SwingTrajectory | None = None
        self.swing_t0 = 0.0
        self.last_cmd: tuple[float, float, float] | None = None
        self.yaw_des = float(yaw)  # [rad] the user's heading: integral of the commanded yaw rate
        self.t_last: float | None = None
        self.step_plan = self._plan_steps((0.0, 0.0, 0.0))
        self.sm.reset(0.0, idle=True)

    def _plan_steps(self, cmd: tuple[float, float, float]) -> StepPlan:
        plan = default_step(np.array(cmd[:2]), cmd[2], self.sp)  # eq. (5)
        T_mb, T_sw = phase_durations(plan.cycle_time / 4.0, self.sp)
        self.sm.t_move_body, self.sm.t_swing = T_mb, T_sw
        return plan

    # -- events -------------------------------------------------------------------------------------------
    def _start_body_motion(self, t: float, st) -> None:
        """One-shot at the start of a body motion: terrain plane, CoM and orientation targets (Section III)."""
        feet = st.feet_pos
        self.feet_ref = feet.copy()  # stance feet references: where they actually are
        # The height reflex ends here: the new body motion starts from the actual (lowered) CoM and goes back
        # to the nominal height above the new terrain plane.
        self.height_offset = 0.0
        self.height_reflex_active = False
        if self.smart is not None:
            self.plane = self.smart.update(feet)  # Section VI-C: smart correction when e_LS is large
        else:
            self.plane = self.fit(feet, fallback_normal=self.plane.normal)
        self.plane_history.append((t, self.plane))
        leg = self.sm.swing_leg
        proj = support_triangle_target(feet[:, :2], leg, self.p.com_margin_m)  # Fig. 6
        # Robot height: constant on flat ground, scaled by the cosine of the terrain inclination on slopes (the
        # paper's suggestion, Section III): the CoM keeps its vertical distance from the plane, which keeps the
        # legs inside their workspace when the CoM must stand vertically over the support triangle.
        height = self.height * float(self.plane.normal[2]) if self.p.height_follows_slope else self.height
        com_tg = com_target_on_slope(proj, self.plane, height)  # eq. (2)
        yaw_tg = yaw_from_ipsilateral_feet(feet)  # Fig. 4 right
        rpy_now = matrix_to_rpy(st.R_WB)
        # Roll and pitch of the terrain plane about the target heading.
        roll, pitch = terrain_roll_pitch(self.plane.normal, yaw_tg)
        self.body = BodyMotion.plan(st.com, rpy_now, com_tg, np.array([roll, pitch, yaw_tg]), self.sm.t_move_body)
        self.body_t0 = t

    def _liftoff(self, t: float, st) -> None:
        """One-shot at lift-off: the foothold by eqs. (10)-(12) and the swing trajectory (eq. 13)."""
        leg = self.sm.swing_leg
        R_WB = st.R_WB
        # The horizontal frame (footnote 9) is taken at the user's heading rather than the trunk's yaw: the
        # trunk's yaw swings by several degrees as the feet lines change from step to step (Fig. 4), and
        # footholds rotated with it would make the crawl drift (ours).
        R_WH = rpy_to_matrix_zyx(0.0, 0.0, self.yaw_des)
        # The hip relative to the centre of the hips, at the user's heading, placed about the CoM: the body
        # motion centres the CoM on the feet, so a foothold referred to the base origin (HyQ's CoM is ~5 cm
        # ahead of it) would make the crawl creep backwards by that offset every cycle (ours).
        hip_rel_b = self.hips_in_base[leg] - self.hips_in_base.mean(axis=0)
        hip_h = np.array([hip_rel_b[0], hip_rel_b[1], 0.0])  # in H (the trunk at the user's heading)
        plan = self.step_plan
        L_bar = default_step_about_hip(plan.step_xy, plan.heading_step, hip_h)  # eqs. (10)-(11)
        sign = np.sign(hip_h[:2])
        off = np.array([sign[0] * self.sp.stance_offset_x_m, sign[1] * self.sp.stance_offset_y_m])
        target_h = hip_h[:2] + off + self.p.foothold_step_fraction * L_bar  # eq. (12), see module docstring
        target_xy = st.com[:2] + (R_WH[:2, :2] @ target_h)
        n, p0 = self.plane.normal, self.plane.point
        z = p0[2] - (n[0] * (target_xy[0] - p0[0]) + n[1] * (target_xy[1] - p0[1])) / n[2]
        target = np.array([target_xy[0], target_xy[1], z])  # blind: on the terrain plane
        R_WS = terrain_frame(n, R_WB[:, 0])  # swing frame = terrain frame (blind)
        self.swing = SwingTrajectory(
            st.feet_pos[leg],
            target,
            R_WS,
            self.sm.t_swing,
            self.sp.step_height_m,
            self.sp.apex_ratio,
            self.p.touchdown.search_speed_mps,
        )
        self.swing_t0 = t

    def _start_step_reflex(self, t: float, st, leg: int, r_x: float) -> None:
        """Replace the swing by the step reflex from the actual foot (Section V-C, eqs. 22-23)."""
        sw = self.swing
        ts = t - self.swing_t0
        t_rfx = max(self.sm.t_swing - ts, self.p.step_reflex.min_time_s)  # eq. (22), with a floor (ours)
        self.swing = StepReflexTrajectory(
            st.feet_pos[leg], sw.p_tg, sw.R, r_x, self.p.step_reflex.height_m, t_rfx, self.p.touchdown.search_speed_mps
        )
        self.swing_t0 = t
        self.in_reflex = True
        self.reflexes["step"] += 1
        log.debug("step reflex on leg %d at t=%.2f (r_x=%.3f m)", leg, t, r_x)

    def _check_step_reflex(self, t: float, st, leg: int) -> None:
        """Frontal impact detection during the swing (Fig. 13): reflex in swing-up, scheduled in swing-down."""
        sw = self.swing
        ts = t - self.swing_t0
        ref, ref_vel, searching = self._swing_reference(ts)
        if searching or self.in_reflex:
            return
        p = self.p
        up = sw.swing_up(ts)
        # In swing-down a touchdown's friction also pushes the foot back; only a force close to horizontal
        # (a riser hit: half the cone) counts as a missed reflex there.
        cone = p.step_reflex.cone_deg if up else 0.5 * p.step_reflex.cone_deg
        hit = frontal_impact(
            st.grf[leg],
            sw.R,
            st.feet_pos[leg],
            ref,
            p.step_reflex.threshold_n,
            cone,
            p.step_reflex.lag_m,
            st.feet_vel[leg],
            ref_vel,
        )
        if not hit:
            return
        if up:
            r_x = float(sw.R[:, 0] @ (ref - sw.p_lo))  # eq. (23): distance covered along the swing X axis
            self._start_step_reflex(t, st, leg, r_x)
        else:
            self.reflex_pending[leg] = True

    def _swing_reference(self, ts: float) -> tuple[np.ndarray, np.ndarray, bool]:
        """``self.swing.reference(ts)``, computed once per tick: the step-reflex check, the workspace check and
        the output all ask for it. The arrays are only read (the output copies them into its own)."""
        sw = self.swing
        cached = self._swing_ref
        if cached is not None and cached[0] is sw and cached[1] == ts:
            return cached[2]
        ref = sw.reference(ts)
        self._swing_ref = (sw, ts, ref)
        return ref

    def _height_reflex(self, t: float, dt: float, st, leg: int, ref: np.ndarray) -> None:
        """Section V-B: lower the trunk while the searching foot nears its workspace limit."""
        hip_w = st.base_pos + st.R_WB @ self.hips_in_base[leg]
        if np.linalg.norm(ref - hip_w) > self.p.leg_reach_m - self.p.height_reflex.margin_m:
            if not self.height_reflex_active:
                self.height_reflex_active = True
                self.reflexes["height"] += 1
                log.debug("height reflex for leg %d at t=%.2f", leg, t)
            self.height_offset = max(
                self.height_offset - self.p.touchdown.search_speed_mps * dt, -self.p.height_reflex.max_m
            )

    def _check_slip(self, t: float, st) -> None:
        """Section V-A on every loaded stance foot: detection from the foot's velocity, then the friction cone
        under it (normal and mu) estimated from the sliding, averaged over the episode's ticks."""
        p = self.p
        unloaded = self.sm.swing_leg if self.sm.phase in (Phase.SWING, Phase.UNLOAD, Phase.LOAD) else None
        fast = slipping(st.feet_vel, p.slip.speed_mps).tolist()
        for leg in range(4):
            if leg == unloaded:
                self.slip_ticks[leg] = 0
                continue
            vel = st.feet_vel[leg]
            if fast[leg]:
                if self.slip_ticks[leg] == 0:  # a sliding episode starts
                    self._slip_start[leg] = st.feet_pos[leg]
                    self._slip_vel_sum[leg] = 0.0
                    self._slip_grf_sum[leg] = 0.0
                    self._slip_fired[leg] = False
                self.slip_ticks[leg] += 1
                self._slip_vel_sum[leg] += vel
                self._slip_grf_sum[leg] += st.grf[leg]
                # A slip: fast for slip_ticks ticks (not a bounce) and slid slip_min_slide_m (not a stick-slip
                # chatter of the contact that stops by itself); one detection per episode.
                if (
                    not self._slip_fired[leg]
                    and self.slip_ticks[leg] >= p.slip.ticks
                    and _norm3(st.feet_pos[leg] - self._slip_start[leg]) >= p.slip.min_slide_m
                ):
                    self._slip_fired[leg] = True
                    self._on_slip(t, leg)
            else:
                self.slip_ticks[leg] = 0
            # A foot that slid far from where it touched down (off an edge, a stone rolling away) is lost: it is
            # placed again before anything else (gait-sequence rescheduling, ours; cf. Section VII-B).
            if p.slip.restep_lost_feet and _norm3(st.feet_pos[leg] - self.touchdown_pos[leg]) > p.slip.foot_lost_m:
                if self.lost_leg is None and self.sm.phase in (Phase.MOVE_BODY, Phase.UNLOAD):
                    self.lost_leg = leg
            # The impedance bounds the error of a foot that has slipped: its reference follows the foot.
            if self.slipped[leg] and p.slip.follow_m > 0.0:
                err = st.feet_pos[leg] - self.feet_ref[leg]
                dist = _norm3(err)
                if dist > p.slip.follow_m:
                    self.feet_ref[leg] = st.feet_pos[leg] - err * (p.slip.follow_m / dist)

    def _on_slip(self, t: float, leg: int) -> None:
        """A detected slip of ``leg``: the friction cone under it from the sliding (Section V-A), averaged over
        the episode's ticks and kept until the leg's next touchdown. With ``slip_estimate_normal`` the foot's
        contact normal is the estimated one and mu is taken about it; without, the plane's normal stays and mu
        is the GRF's tangential/normal ratio about that normal (the cone the trunk controller then uses)."""
        p = self.p
        n = self.slip_ticks[leg]
        grf = self._slip_grf_sum[leg] / n
        vel = self._slip_vel_sum[leg] / n
        self.reflexes["slip"] += 1
        self.slipped[leg] = True
        if p.slip.estimate_normal:
            tilt = np.radians(p.slip.normal_max_tilt_deg)
            cone = estimate_cone(grf, vel, self.plane.normal, p.slip.mu_min, p.friction_mu, tilt)
            self.normal_override[leg] = cone.normal
            mu = cone.mu
        else:
            mu = estimate_friction(grf, self.plane.normal, p.slip.mu_min, p.friction_mu)
        self.mu[leg] = max(min(self.mu[leg], p.slip.mu_factor * mu), p.slip.mu_min)
        log.debug("slip of leg %d at t=%.2f: mu -> %.2f", leg, t, self.mu[leg])

    def _touchdown(self, t: float, st, leg: int) -> None:
        self.touchdown_pos[leg] = st.feet_pos[leg]
        self.mu[leg] = self.p.friction_mu  # a new contact: the default friction and the plane's normal again
        self.normal_override[leg] = np.nan
        self.slipped[leg] = False
        self.slip_ticks[leg] = 0
        self.feet_ref[leg] = st.feet_pos[leg]
        self.touchdowns += 1
        self.swing = None

    # -- rescheduling ---------------------------------------------------------------------------------------
    def _on_command_change(self, t: float, cmd: tuple[float, float, float]) -> None:
        """Time rescheduling (Section IV-D): new durations take effect inside the active phase."""
        self.step_plan = self._plan_steps(cmd)
        phase = self.sm.phase
        if phase is Phase.MOVE_BODY:
            tb = t - self.body_t0
            T_new = self.sm.t_move_body
            if tb < self.body.com.duration and 0.0 < tb < 0.6 * T_new:
                self.body.reschedule(tb, T_new)
                self.reschedules += 1
            else:  # too late in the phase to reschedule: it finishes as planned
                self.sm.t_move_body = max(self.body.com.duration, tb)
        elif phase is Phase.SWING and self.swing is not None:
            ts = t - self.swing_t0
            if self.swing.reschedule(ts, self.sm.t_swing):
                self.reschedules += 1
            else:
                self.sm.t_swing = self.swing.duration

    # -- main -----------------------------------------------------------------------------------------------
    def update(self, t: float, st: RobotState, command: Command) -> PlannerOutput:
        """References at time t [s] for the controller's estimate ``st`` and the user's ``command``."""
        self._swing_ref = None
        cmd = command.as_tuple()
        moving = not command.is_zero
        dt = 0.0 if self.t_last is None else t - self.t_last
        self.yaw_des += cmd[2] * dt
        self.t_last = t
        if cmd != self.last_cmd:
            if self.last_cmd is not None:
                self._on_command_change(t, cmd)
            else:
                self.step_plan = self._plan_steps(cmd)
            self.last_cmd = cmd
        sm = self.sm
        if self.p.slip.enabled and sm.phase is not Phase.IDLE:
            self._check_slip(t, st)
        if self.lost_leg is not None:
            leg, self.lost_leg = self.lost_leg, None
            self.reflexes["restep"] = self.reflexes.get("restep", 0) + 1
            log.debug("leg %d lost its foothold at t=%.2f: it steps again", leg, t)
            tr = sm.restep(t, leg)
            self.transitions.append(tr)
            self._start_body_motion(t, st)
            self.touchdown_pos[leg] = st.feet_pos[leg]
            return self._output(t)
        touchdown = False
        if sm.phase is Phase.SWING and self.swing is not None:
            leg = sm.swing_leg
            if self.p.step_reflex.enabled:
                self._check_step_reflex(t, st, leg)
            ts = t - self.swing_t0
            # Haptic touchdown: the GRF estimate says contact *and* the foot has stopped (the swing leg's own
            # acceleration also shows in the torque-based estimate, but then the foot is moving fast).
            in_contact = (
                self.swing.touchdown_allowed(ts, self.p.touchdown.after_fraction)
                and st.contacts[leg]
                and _norm3(st.feet_vel[leg]) < self.p.touchdown.max_speed_mps
            )
            self.contact_ticks = self.contact_ticks + 1 if in_contact else 0
            if self.contact_ticks >= self.p.touchdown.ticks:
                touchdown = True  # haptic touchdown
            else:
                ref, _, searching = self._swing_reference(ts)
                if searching:
                    if self.p.height_reflex.enabled:
                        self._height_reflex(t, dt, st, leg, ref)
                    hip_w = st.base_pos + st.R_WB @ self.hips_in_base[leg]
                    if np.linalg.norm(ref - hip_w) > self.p.leg_reach_m:
                        touchdown = True  # workspace limit: stance is triggered in any case
                        log.debug("leg %d reached the workspace limit while searching at t=%.2f", leg, t)
        for tr in sm.update(t, touchdown=touchdown, moving=moving):
            self.transitions.append(tr)
            if tr.to is Phase.MOVE_BODY:
                self._start_body_motion(t, st)
            elif tr.to is Phase.SWING:
                self._liftoff(t, st)
                self.contact_ticks = 0
            elif tr.to is Phase.LOAD:
                self._touchdown(t, st, tr.leg)
        return self._output(t)

    def _output(self, t: float) -> PlannerOutput:
        sm = self.sm
        c, cd, cdd, R, w, wd = self.body.reference(t - self.body_t0)
        if self.height_offset != 0.0:
            c[2] += self.height_offset  # c is a fresh array
        trunk = TrunkReference(com_pos=c, com_vel=cd, com_acc=cdd, R_des=R, omega=w, omega_dot=wd)
        feet = self.feet_ref.copy()
        feet_vel = np.zeros((4, 3))
        stance = _ALL_STANCE.copy()
        load = _FULL_LOAD.copy()
        leg = sm.swing_leg
        phase = sm.phase
        if phase is Phase.SWING and self.swing is not None:
            p, v, _ = self._swing_reference(t - self.swing_t0)
            feet[leg], feet_vel[leg] = p, v
            stance[leg] = False
            load[leg] = 0.0
        elif phase is Phase.UNLOAD:
            load[leg] = 1.0 - sm.load_fraction(t)
        elif phase is Phase.LOAD:
            load[leg] = sm.load_fraction(t)
        normals = np.empty((4, 3))
        normals[:] = self.plane.normal  # the terrain plane's normal under every foot ...
        for i in np.flatnonzero(self.slipped):
            if stance[i] and not np.isnan(self.normal_override[i, 0]):
                normals[i] = self.normal_override[i]  # ... but the one estimated under a foot that slipped (V-A)
        return PlannerOutput(
            trunk=trunk,
            feet_pos=feet,
            feet_vel=feet_vel,
            stance=stance,
            load_scale=load,
            normals=normals,
            mu=self.mu.copy(),
        )

    @property
    def status(self) -> PlannerStatus:
        """Counters so far: touchdowns, reschedulings, reflexes."""
        return PlannerStatus(
            phase=self.sm.phase.value,
            touchdowns=self.touchdowns,
            reschedules=self.reschedules,
            reflexes=dict(self.reflexes),
        )

    @property
    def phase(self) -> Phase:
        """The current phase of the state machine."""
        return self.sm.phase

    @property
    def plane_fit(self) -> PlaneFit:
        """The last terrain plane."""
        return self.plane
