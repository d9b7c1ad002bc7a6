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

Footholds (eqs. 10-12, :func:`~quadcrawl.planning.stepping.blind_foothold`) are computed in the horizontal
frame at the user's heading (the integral of the commanded yaw rate), about the CoM, from the hips relative to
their centre: foothold = CoM + hip + off + k * DeltaL_bar; their height by eq. (13): a step along the terrain
plane from the lift-off foot. Eq. (12) read literally is k = 1 (a full default step ahead of the hip); on HyQ that makes
the trunk advance ~1.25 default steps per cycle, because the CoM targets follow the feet, so the crawl
overshoots the set-point. k = 0.5 centres the step on the hip (from half a step ahead to half a step
behind) and walks ~0.9 of the set-point; the default k = 0.6 (``foothold_step_fraction``) was measured to
walk 0.096 m/s for 0.1 m/s on flat ground.

The planner owns the state machine, the body motion and the swing; the parts with state of their own are
objects it holds, each with its frozen parameters in :class:`~quadcrawl.config.ControllerParams`: the terrain
estimator (:mod:`quadcrawl.estimation.terrain`, ``terrain``), slip detection (:mod:`quadcrawl.reflexes.slip`,
``slip``), the step reflex (:mod:`quadcrawl.reflexes.step_reflex`, ``step_reflex``) and the height reflex
(:mod:`quadcrawl.reflexes.height_reflex`, ``height_reflex``).
"""

from __future__ import annotations

import logging
import math
from collections import deque

import numpy as np

from quadcrawl.config import ControllerParams
from quadcrawl.estimation.terrain import TerrainEstimator
from quadcrawl.estimation.terrain_plane import PlaneFit, terrain_frame, terrain_roll_pitch
from quadcrawl.interface import Command, MapView, PlannerOutput, PlannerStatus, RobotState, TrunkReference
from quadcrawl.mathx.rotations import matrix_to_rpy, rpy_to_matrix_zyx, wrap_angle, yaw_of
from quadcrawl.planning.body_motion import (
    GRAVITY,
    BodyMotion,
    com_target_on_slope,
    friction_limited_duration,
    lift_room_shift,
    reachable_fraction,
    robot_height,
    stable_fraction,
    support_triangle_target,
    yaw_from_ipsilateral_feet,
)
from quadcrawl.planning.clearance import optimise_clearance
from quadcrawl.planning.line_hold import LineHold
from quadcrawl.planning.stairs import (
    conservative_foothold,
    detect_stairs,
    resequence_leg,
    riser_lift_point,
    step_back_foothold,
)
from quadcrawl.planning.state_machine import (
    CrawlStateMachine,
    Phase,
    Transition,
    sequence_for_quadrant,
    travel_quadrant,
)
from quadcrawl.planning.stepping import StepPlan, blind_foothold, default_step, phase_durations
from quadcrawl.planning.swing import StepReflexTrajectory, SwingTrajectory
from quadcrawl.planning.vision import map_height, project_terrain_normal, swing_frame, vision_foothold
from quadcrawl.planning.zmp_shift import ZmpShift
from quadcrawl.reflexes.height_reflex import HeightReflex
from quadcrawl.reflexes.slip import SlipDetector
from quadcrawl.reflexes.step_reflex import StepReflex, TrunkLift
from quadcrawl.robot.model import LegKinematics

__all__ = ["CrawlPlanner", "integrate_heading"]

log = logging.getLogger(__name__)

_ALL_STANCE = np.ones(4, dtype=bool)
_ALL_STANCE.setflags(write=False)
_FULL_LOAD = np.ones(4)
_FULL_LOAD.setflags(write=False)
_UNLOADED_PHASES = (Phase.SWING, Phase.UNLOAD, Phase.LOAD)
# a swing foot's force this far below the terrain plane (15 deg) comes from an edge above the foot
_PUSHED_DOWN_SIN = math.sin(math.radians(15.0))


def _norm3(v: np.ndarray) -> float:
    """Euclidean norm of a 3-vector, on plain floats (np.linalg.norm costs microseconds on such arrays)."""
    x, y, z = v.tolist()
    return math.sqrt(x * x + y * y + z * z)


def integrate_heading(yaw_des: float, yaw_rate: float, dt: float, yaw: float, lead_max: float) -> float:
    """The user's heading [rad] one tick on: ``yaw_des`` + ``yaw_rate`` dt, with anti-windup (ours): the
    integration stops where it would put the set-point more than ``lead_max`` [rad] ahead of the trunk's
    measured ``yaw`` [rad] in the turn's direction. It never moves the set-point back against the rate (a
    trunk that lags, or sways, drags nothing: on a straight walk, yaw rate 0, the set-point holds).

    The footholds are planned in the heading frame (:meth:`CrawlPlanner._blind_target`) and the trunk's yaw
    follows the feet one step at a time, so a commanded turn faster than the crawl can turn would rotate
    every foothold further and further from its hip: on a flight turning 64 deg the set-point ran 12 deg
    ahead of the trunk and the front foot's foothold crossed under the trunk (benchmarks/stairs_courses.py,
    seed 2)."""
    new = yaw_des + yaw_rate * dt
    if yaw_rate == 0.0 or not math.isfinite(lead_max):
        return new
    lead_now = wrap_angle(yaw_des - yaw)
    if yaw_rate > 0.0:
        return max(yaw_des, min(new, yaw_des - lead_now + lead_max))
    return min(yaw_des, max(new, yaw_des - lead_now - lead_max))


_RATE_TOL = 1e-3  # a planned rate this much (relative) under the set-point's is a limited set-point


class CrawlPlanner:
    """Planner of the statically stable crawl; ``hips_in_base`` (4, 3) [m] the HAA joints, ``foot_radius`` [m] the
    feet's (their centres, which the planner places, stand that far above the height map's surface). The user's
    set-point comes with every :meth:`update` (a :class:`~quadcrawl.interface.Command`, horizontal frame)."""

    def __init__(
        self,
        params: ControllerParams,
        hips_in_base: np.ndarray,
        joint_limits: tuple[np.ndarray, np.ndarray] | None = None,
        foot_radius: float = 0.0,
        mass_kg: float | None = None,
        kinematics: LegKinematics | None = None,
    ) -> None:
        self.p = params
        # the legs' kinematics, to keep a body motion within their reach (None: the targets go unchecked)
        self.kinematics = kinematics
        self.mass_kg = mass_kg
        self.foot_radius = float(foot_radius)  # [m] a foot's centre stands this far above the map's surface
        # the ZMP shift of the CoM target (eqs. 38-40); needs the robot's mass [kg] (None: no shift)
        self.zmp = ZmpShift(mass_kg, params.zmp_shift_filter_s, params.zmp_shift_max_m) if mass_kg else None
        self._cos_touchdown_cone = math.cos(math.radians(params.touchdown.force_cone_deg))
        lead = params.heading_lead_max_deg
        self._heading_lead_max = math.inf if lead is None else math.radians(lead)  # [rad]
        # (12,) [rad] lower and upper joint limits, leg order: a foot held back at the end of its leg's range is
        # no obstacle for the step reflex (None: unknown, never the case for a robot built from its URDF)
        self._q_lower, self._q_upper = (None, None) if joint_limits is None else map(np.asarray, joint_limits)
        self.sp = params.stepping
        self.hips_in_base = np.asarray(hips_in_base, dtype=float)
        # the hips relative to their centre, in the trunk's horizontal frame (the footholds' reference)
        self._hips_centred = centred = self.hips_in_base - self.hips_in_base.mean(axis=0)  # (4, 3) [m]
        self._hips_h = [np.array([h[0], h[1], 0.0]) for h in centred]
        self.sm = CrawlStateMachine(params.sequence, 1.0, 1.0, self.sp.load_unload_time_s)
        self.terrain = TerrainEstimator(params.terrain)
        self.slip = SlipDetector(params.slip, params.friction_mu)
        self.step_reflex = StepReflex(params.step_reflex)
        self.trunk_lift = TrunkLift(params.step_reflex)  # a reflex at a joint limit raises the trunk (ours)
        self.height_reflex = HeightReflex(params.height_reflex, params.touchdown.search_speed_mps)
        lh = params.line_hold
        self.line_hold = LineHold(lh.deadband_m, lh.gain, lh.max_shift_m) if lh.enabled else None
        self.reset(np.zeros(3), 0.0, np.zeros((4, 3)))

    # -- set-up -------------------------------------------------------------------------------------------
    def reset(self, com_pos: np.ndarray, yaw: float, feet_pos: np.ndarray) -> None:
        """Start standing still at the given CoM (3,) [m], yaw [rad] and feet (4, 3) [m] (world)."""
        self.touchdowns = 0
        self.zmp_offset = np.zeros(2)  # [m] the last ZMP shift of the CoM target (x, y; eq. 40)
        if self.zmp is not None:
            self.zmp.reset()
        self.reschedules = 0  # active phases rescheduled after a set-point change (Section IV-D)
        self.resteps = 0  # stance feet lost and placed again (restep_lost_feet)
        self.missed_resteps = 0  # swings short after a missed reflex, swung again (step_reflex.missed_restep_fraction)
        self.reach_limited = 0  # body motions drawn back within the support legs' torques (body_reach_torque_fraction)
        self.transitions: list[Transition] = []  # every transition so far (for logs and tests)
        self.contact_ticks = 0
        self.feet_ref = np.array(feet_pos, dtype=float)
        self.plane = self.terrain.reset(self.feet_ref)
        self.slip.reset(self.feet_ref)
        self.step_reflex.reset()
        self.trunk_lift.reset()
        self.height_reflex.reset()
        if self.line_hold is not None:
            self.line_hold.reset()
        self.liftoff_z = np.array(self.feet_ref[:, 2])  # [m] each leg's last lift-off height (world)
        self.rises: deque[float] = deque(maxlen=max(self.p.rise_memory_swings, 1))  # sensed rises [m]
        com = np.asarray(com_pos, dtype=float)
        self.height = self.p.body_height_m or robot_height(self.feet_ref, com, self.plane.normal)
        rpy = np.array([0.0, 0.0, yaw])
        self.body = BodyMotion.plan(com, rpy, com, rpy, 1e-3)
        self.body_t0 = 0.0
        self.swing: SwingTrajectory | StepReflexTrajectory | None = None
        self.swing_t0 = 0.0
        self._reflexes_in_swing = 0  # step reflexes started in the current swing
        self._descent: SwingTrajectory | None = None  # the current swing if it is a full-vision one down a step
        self.step_backs = 0  # step-down swings held at a joint limit that stepped back (vision.step_back)
        self._stepped_back = [False] * 4  # whether the leg's last swing stepped back
        self._swing_ref: tuple | None = None  # (swing, ts, swing.reference(ts)) of the current tick
        self.last_cmd: tuple[float, float, float] | None = None
        self.limited_setpoints = 0  # set-points (changes of it) the steps made slower than asked
        self.first_limited: tuple[tuple, tuple] | None = None  # the first of them and the rates planned for it
        self.clipped_since: float | None = None  # [s] when a set-point speed was first clipped
        self.clipped_speed = 0.0  # [m/s] the largest set-point speed clipped
        self.yaw_des = float(yaw)  # [rad] the user's heading: integral of the commanded yaw rate
        # [m] (4, 2) where each leg's last foothold was planned from (the CoM less the ZMP shift at its lift-off;
        # NaN until the leg's first swing: the stance a run starts from was planned from nowhere)
        self.foothold_origins = np.full((4, 2), np.nan)
        self.t_last: float | None = None
        self.step_plan = self._plan_steps((0.0, 0.0, 0.0))
        self.sm.reset(0.0, idle=True)
        self.sm.sequence = tuple(self.p.sequence)  # resequencing (stair mode) changes it
        self.travel_quadrant = 0  # the direction of travel the sequence is turned to (0 forward, 1 left, ...)
        self.sequence_changes = 0  # sequences turned to a new direction of travel
        # vision (Section IV-B/C, VII-B): the map of the last update, the stair mode's state, the counters
        self._map: MapView | None = None
        self.stairs_active = False
        self.vision_counts = dict.fromkeys(
            (
                "footholds",
                "fallbacks",
                "full",
                "conservative_shifts",
                "resequences",
                "stair_body_motions",
                "lift_room_shifts",
            ),
            0,
        )
        # (t, leg, lift-off foot (3,), foothold (3,), step height [m], apex ratio, map used, stair mode) per swing
        self.swing_log: list[tuple] = []
        self.touchdown_errors: list[float] = []  # [m] planned foothold z - touchdown z, every touchdown

    def _plan_steps(self, cmd: tuple[float, float, float]) -> StepPlan:
        plan = default_step(np.array(cmd[:2]), cmd[2], self.sp)  # eq. (5)
        T_mb, T_sw = phase_durations(plan.cycle_time / 4.0, self.sp)
        self.sm.t_move_body, self.sm.t_swing = T_mb, T_sw
        rates = plan.rates
        if any(abs(r) < abs(c) * (1.0 - _RATE_TOL) for r, c in zip(rates, cmd, strict=True)):
            if self.first_limited is None:
                self.first_limited = (cmd, rates)
            self.limited_setpoints += 1
        return plan

    def _speed_limited(self, t: float, cmd: tuple[float, float, float]) -> tuple[float, float, float]:
        """The set-point with its horizontal speed clipped to ``set_point_speed_max_mps`` (the yaw rate as given);
        notes the first time [s] it clipped and the largest speed asked for."""
        vx, vy, wz = cmd
        speed = math.hypot(vx, vy)
        v_max = self.p.set_point_speed_max_mps
        if speed <= v_max:
            return cmd
        if self.clipped_since is None:
            self.clipped_since = t
            log.warning("set-point %.3f m/s clipped to the crawl's largest speed %.3f m/s (t=%.2f s)", speed, v_max, t)
        self.clipped_speed = max(self.clipped_speed, speed)
        k = v_max / speed
        return (vx * k, vy * k, wz)

    @property
    def warnings(self) -> tuple[str, ...]:
        """What the user should know of the run so far: a set-point speed clipped to the largest, set-points
        faster than the crawl steps (the first, and how many)."""
        out = []
        if self.clipped_since is not None:
            out.append(
                f"set-point speed {self.clipped_speed:.3f} m/s clipped to this robot's largest crawl speed "
                f"{self.p.set_point_speed_max_mps:.3f} m/s (controller.set_point_speed_max_mps) from "
                f"t={self.clipped_since:.2f} s"
            )
        if self.first_limited is not None:
            (vx, vy, wz), (rx, ry, rz) = self.first_limited
            n = self.limited_setpoints
            out.append(
                f"set-point (vx, vy, yaw_rate) = ({vx:.3g} m/s, {vy:.3g} m/s, {wz:.3g} rad/s) is faster than the crawl "
                f"steps: planned at ({rx:.3g} m/s, {ry:.3g} m/s, {rz:.3g} rad/s) (controller.stepping.cycle_time_min_s "
                f"= {self.sp.cycle_time_min_s:g} s)" + (f"; {n} such set-points in the run" if n > 1 else "")
            )
        return tuple(out)

    # -- events -------------------------------------------------------------------------------------------
    def _start_body_motion(self, t: float, st: RobotState) -> None:
        """One-shot at the start of a body motion: terrain plane, CoM and orientation targets (Section III)."""
        feet = st.feet_pos
        self.feet_ref = feet.copy()  # stance feet references: where they actually are
        # The height reflex ends here: the new body motion starts from the actual (lowered) CoM and goes back
        # to the nominal height above the new terrain plane.
        self.height_reflex.end()
        self.trunk_lift.end()
        self.plane = self.terrain.update(t, feet)
        self._update_stair_mode(st)
        proj = support_triangle_target(feet[:, :2], self.sm.swing_leg, self.p.com_margin_m)  # Fig. 6
        # Robot height: constant on flat ground, scaled by the cosine of the terrain inclination on slopes (the
        # paper's suggestion, Section III): the CoM keeps its vertical distance from the plane, which keeps the
        # legs inside their workspace when the CoM must stand vertically over the support triangle.
        height = self.height * float(self.plane.normal[2]) if self.p.height_follows_slope else self.height
        com_tg = com_target_on_slope(proj, self.plane, height)  # eq. (2)
        if self.p.zmp_shift and self.zmp is not None:  # eqs. (38)-(40): the ZMP, not the CoM, lands on proj
            shifted = self.zmp.target(com_tg, self.plane.height_at(float(proj[0]), float(proj[1])))
            self.zmp_offset, com_tg = shifted[:2] - com_tg[:2], shifted  # the footholds refer to the ZMP (ours)
        com_tg[2] += self._step_back_rise(st)
        yaw_tg = yaw_from_ipsilateral_feet(feet, self.travel_quadrant, self._path_across())  # Fig. 4 right
        rpy_now = matrix_to_rpy(st.R_WB)
        roll, pitch = terrain_roll_pitch(self.plane.normal, yaw_tg)  # the plane's, about the target heading
        if self.stairs_active:  # ours: the front legs' HFE meets its limit on a flight with the trunk at its slope
            plane_pitch, pitch = pitch, pitch * self.p.vision.stair_pitch_fraction
            if self.p.vision.stair_descent_lowering and float(self._travel_axis(st) @ self.plane.normal) > 0.0:
                com_tg[2] -= self._downhill_hip_drop(roll, plane_pitch, pitch, yaw_tg)  # the plane falls ahead
        R_tg = rpy_to_matrix_zyx(roll, pitch, yaw_tg)
        com_tg = self._room_to_lift(st, com_tg, R_tg)
        com_tg = self._within_reach(st, com_tg, R_tg)
        duration = self._body_motion_duration(com_tg - st.com, self.sm.t_move_body)
        if duration > self.sm.t_move_body:
            self.sm.hold_phase(duration)
        self.body = BodyMotion.plan(st.com, rpy_now, com_tg, np.array([roll, pitch, yaw_tg]), duration)
        self.body_t0 = t

    def _downhill_hip_drop(self, roll: float, plane_pitch: float, pitch: float, yaw: float) -> float:
        """[m] how much lower the trunk's plane pitch would put its lowest-going hip than ``pitch`` does (ours).

        Stepping down a flight, the leading feet reach for the next tread below: at half the plane's pitch HyQ's
        front hips stood 0.66-0.68 m above their feet on 16 cm rises and a front foot's next tread was 0.89 m from
        its hip (its leg reaches 0.765 m). The full pitch puts them lower, but turns the trailing legs towards
        their HFE stops (stairs course 1120 fell so). Lowering the trunk by this much instead gives the leading hips
        the full pitch's height and leaves the trailing legs' angles to the trunk as at ``pitch``."""
        hips = self._hips_centred
        z_full = (hips @ rpy_to_matrix_zyx(roll, plane_pitch, yaw).T)[:, 2]  # the rotated hips' heights
        z_now = (hips @ rpy_to_matrix_zyx(roll, pitch, yaw).T)[:, 2]
        return max(0.0, float((z_now - z_full).max()))

    def _room_to_lift(self, st: RobotState, com_tg: np.ndarray, R_tg: np.ndarray) -> np.ndarray:
        """The CoM target ``com_tg`` (3,) moved back against the travel, along the terrain plane, as far as the
        next swing's leg needs to lift its foot over the nose of a higher riser ahead of it (ours,
        ``vision.stair_lift_room``; README, room to lift over a riser). At most ``vision.stair_lift_shift_max_m``,
        and the target stays ``body_reach_depth_m`` inside the support triangle (its ZMP there). Only in stair
        mode (the full map)."""
        vp = self.p.vision
        if not (self.stairs_active and vp.stair_lift_room) or self.kinematics is None or self._map is None:
            return com_tg
        leg = self.sm.swing_leg
        u = self._travel_axis(st)
        point = riser_lift_point(
            st.feet_pos[leg],
            u,
            self._map.height_map,
            foot_radius_m=self.foot_radius,
            look_ahead_m=self.sp.step_length_max_x_m,
            flat_m=vp.flat_tol_m,
            margin_m=vp.clearance_margin_m,
        )
        if point is None:
            return com_tg
        zmp = self.zmp_offset
        legs = [i for i in range(4) if i != leg]
        n = self.plane.normal
        b = -u[:2] / float(np.hypot(u[0], u[1]))  # back against the travel, horizontally
        back = np.array([b[0], b[1], -float(n[0] * b[0] + n[1] * b[1]) / float(n[2])])  # along the plane
        shift = lift_room_shift(
            self.kinematics,
            st.q,
            st.feet_pos,
            leg,
            point,
            com_tg,
            R_tg,
            st.com_in_base,
            back,
            st.feet_pos[legs, :2] + zmp,  # the ZMP stands in the triangle: the CoM in the triangle moved by it
            self.p.body_reach_depth_m,
            vp.stair_lift_shift_max_m,
        )
        if shift <= 0.0:
            return com_tg
        self.vision_counts["lift_room_shifts"] += 1
        return com_tg + shift * back  # its height above the plane kept

    def _within_reach(self, st: RobotState, com_tg: np.ndarray, R_tg: np.ndarray) -> np.ndarray:
        """The CoM target ``com_tg`` (3,) drawn back towards the CoM as far as the support legs of the next swing
        need to carry the trunk within ``body_reach_torque_fraction`` of their torques at the target pose
        (orientation ``R_tg``), but no further than ``body_reach_depth_m`` inside their triangle (its ZMP there;
        ours, :func:`~quadcrawl.planning.body_motion.reachable_fraction`)."""
        fraction = self.p.body_reach_torque_fraction
        if self.kinematics is None or fraction is None or self.mass_kg is None:
            return com_tg
        swing = self.sm.swing_leg
        legs = [i for i in range(4) if i != swing]
        zmp = self.zmp_offset
        s_min = stable_fraction(st.com[:2] - zmp, com_tg[:2] - zmp, st.feet_pos[legs, :2], self.p.body_reach_depth_m)
        if s_min >= 1.0:
            return com_tg
        com_in_base = st.com_in_base
        weight = self.mass_kg * GRAVITY
        s = reachable_fraction(
            self.kinematics, st.q, st.feet_pos, legs, st.com, com_tg, R_tg, com_in_base, zmp, weight, fraction, s_min
        )
        if s >= 1.0:
            return com_tg
        self.reach_limited += 1
        return st.com + s * (com_tg - st.com)

    def _body_motion_duration(self, displacement: np.ndarray, nominal: float) -> float:
        """[s] the body motion's duration: the gait's ``nominal``, or longer where its peak acceleration would
        leave the friction cone about the terrain normal (the stance feet's smallest estimated mu, a share
        ``body_motion_friction_fraction`` of it)."""
        mu = self.p.body_motion_friction_fraction * float(np.min(self.slip.mu))
        return friction_limited_duration(displacement, self.plane.normal, mu, nominal)

    def _liftoff(self, t: float, st: RobotState) -> None:
        """One-shot at lift-off: the foothold by eqs. (10)-(13) and the swing trajectory; a step reflex missed in
        this leg's last swing starts it (V-C)."""
        leg = self.sm.swing_leg
        lo = st.feet_pos[leg]
        shift = None
        if self.line_hold is not None and self.last_cmd is not None:
            shift = self.line_hold.shift(self.last_cmd, self.yaw_des, st.feet_pos[:, :2])
        target = self._blind_target(st, leg, shift)
        R_WS = terrain_frame(self.plane.normal, self._travel_axis(st))  # swing frame = terrain frame (blind)
        step_height, apex_ratio, used = self.step_height, self.sp.apex_ratio, False
        if self._map is not None:
            target, R_WS, step_height, apex_ratio, used = self._vision_step(st, lo, target, R_WS, step_height)
        search = self.p.touchdown.search_speed_mps
        self.liftoff_z[leg] = lo[2]
        self.foothold_origins[leg] = self._foothold_origin(st)
        self._reflexes_in_swing = 0
        self._descent = None
        retry = self._stepped_back[leg]  # this leg stepped back in its last swing: it goes over the nose now
        self._stepped_back[leg] = False
        if self.step_reflex.take_pending(leg):  # a missed reflex: this swing starts with it (r_x = 0, eq. 23)
            T = max(self.sm.t_swing, self.p.step_reflex.min_time_s)  # eq. (22) at t = 0
            self.swing = self._reflex_trajectory(lo, target, R_WS, 0.0, T)
            self.step_reflex.started(leg, t)
            self._reflexes_in_swing = 1
        else:
            T_sw = self.sm.t_swing
            if used and self._map.use == "full":  # ours: a rise the foot can follow (the quintic peaks at 1.875 h / t)
                vp = self.p.vision
                T_sw = max(T_sw, 1.875 * step_height / (apex_ratio * vp.rise_speed_max_mps))
                T_sw = max(T_sw, 1.875 * math.hypot(target[0] - lo[0], target[1] - lo[1]) / vp.swing_speed_max_mps)
            # a vision swing frame is tilted to the step; the searching motion stays along the terrain normal n_t
            # (IV-A): along the tilted axis a foot that searches for a lower tread creeps towards the next riser
            normal = self.plane.normal if used and self._map.use == "full" else None
            self.swing = SwingTrajectory(lo, target, R_WS, T_sw, step_height, apex_ratio, search, normal)
            down = used and self._map.use == "full" and lo[2] - target[2] > self.p.vision.stair_min_rise_m
            if down and not retry:
                self._descent = self.swing
        self.swing_t0 = t
        if self._map is not None:
            self.swing_log.append((t, leg, lo.copy(), target, step_height, apex_ratio, used, self.stairs_active))

    def _path_across(self) -> np.ndarray | None:
        """(4, 2) [m] (world) Fig. 4's rule takes each foot from (ours), or None: the feet as they are.

        Each foot is placed from where the CoM stood at its own lift-off (``foothold_origins``), and the CoM
        moves between one lift-off and the next: the lines through the feet carry that path. Along the axis of
        the travel's quadrant it only lengthens or shortens them, and across it the sway between the support
        triangles evens out over a cycle: forward, backward and sideways the paper's rule is left as it is. A
        step with a part across the axis (a diagonal set-point) tilts the lines one way after one pair has
        stepped and the other way after the other: at (0.0707, 0.0707) m/s on flat ground the trunk swung 10.3
        deg peak to peak and sat 5.9 deg off its heading, the feet met the edge of the legs' reach (height
        reflexes), and ``stairs`` climbed diagonally fell. So the origins' part across the axis is taken out of
        the feet, by 3 tan(theta), theta the step's angle off the axis (all of it from 18.4 deg on: with tan(theta)
        alone the trunk sat 2.6 deg off its heading at (0.2, 0.1) m/s, with 8 height reflexes in 30 s; with 3
        tan(theta) 0.2 deg and none). None until every leg has swung (the stance a run starts from was planned
        from nowhere)."""
        sx, sy = (float(v) for v in self.step_plan.step_xy)
        along, across = (sx, sy) if self.travel_quadrant % 2 == 0 else (sy, sx)  # in H, about the axis
        if across == 0.0 or np.isnan(self.foothold_origins).any():
            return None
        weight = min(1.0, 3.0 * abs(across) / abs(along)) if along != 0.0 else 1.0
        axis = self.yaw_des + 0.5 * math.pi * (self.travel_quadrant + 1)  # across the travel's axis (world)
        unit = np.array([math.cos(axis), math.sin(axis)])
        return np.outer(weight * (self.foothold_origins @ unit), unit)

    def _foothold_origin(self, st: RobotState) -> tuple[float, float]:
        """(x, y) [m] (world) the footholds of a lift-off now are planned from: the CoM less the ZMP shift."""
        return float(st.com[0] - self.zmp_offset[0]), float(st.com[1] - self.zmp_offset[1])

    def _blind_target(self, st: RobotState, leg: int, shift: tuple[float, float] | None = None) -> np.ndarray:
        """The heuristic foothold (3,) [m] (world) of ``leg`` lifting off now: eqs. (10)-(13), planned from an
        origin moved by ``shift`` (dx, dy) [m] (world; the line hold's, :mod:`~quadcrawl.planning.line_hold`)."""
        # The horizontal frame (footnote 9) is taken at the user's heading rather than the trunk's yaw: the
        # trunk's yaw swings by several degrees as the feet lines change from step to step (Fig. 4), and
        # footholds rotated with it would make the crawl drift (ours). Its origin is the CoM, and the hips are
        # taken relative to their centre: the body motion centres the CoM on the feet, so a foothold referred to
        # the base origin (HyQ's CoM is ~5 cm ahead of it) would make the crawl creep backwards by that offset
        # every cycle (ours).
        c, s = math.cos(self.yaw_des), math.sin(self.yaw_des)
        # With a ZMP shift (eq. 40) the CoM leans off the support by the shift: the footholds refer to the ZMP,
        # or the crawl would step the lean ahead again every cycle and run faster than the set-point (ours).
        com_x, com_y = self._foothold_origin(st)
        if shift is not None:
            com_x, com_y = com_x + shift[0], com_y + shift[1]
        lo = st.feet_pos[leg]
        dx, dy = lo[0] - com_x, lo[1] - com_y
        foot_h = np.array([c * dx + s * dy, -s * dx + c * dy, lo[2]])  # the lift-off foot in H (z: world)
        plane = self.plane

        def rise(dx_h: float, dy_h: float) -> float:  # the plane's rise over a step given in H
            return plane.rise_along(c * dx_h - s * dy_h, s * dx_h + c * dy_h)

        tg = blind_foothold(self.step_plan, self.p.foothold_step_fraction, self._hips_h[leg], foot_h, rise, self.sp)
        return np.array([com_x + c * tg[0] - s * tg[1], com_y + s * tg[0] + c * tg[1], tg[2]])

    # -- vision (Sections IV-B, IV-C, VII-B) ---------------------------------------------------------------
    def _vision_step(
        self, st: RobotState, lo: np.ndarray, target: np.ndarray, R_WS: np.ndarray, step_height: float
    ) -> tuple[np.ndarray, np.ndarray, float, float, bool]:
        """The heuristic foothold ``target`` corrected by the map (eq. 14; first moved away from edges, VII-B 2,
        in stair mode and, with ``vision.conservative_everywhere``, with every full map) and, with the full map,
        the swing frame of eq. (15) tilted to the map's normal and the apex of eq. (16). Returns (foothold, R_WS,
        step height, apex ratio, map used); a foothold on an unknown cell keeps the blind rule (foothold, terrain
        frame, blind step height)."""
        mv = self._map
        hm, vp, sp = mv.height_map, self.p.vision, self.sp
        full = mv.use == "full"
        if full and (self.stairs_active or vp.conservative_everywhere):
            target, shift = conservative_foothold(
                lo,
                target,
                hm,
                edge_margin_m=vp.edge_margin_m,
                max_shift_m=vp.edge_shift_max_m,
                flat_m=vp.flat_tol_m,
            )
            self.vision_counts["conservative_shifts"] += shift != 0.0
        corrected, used = vision_foothold(target, hm, self.foot_radius)  # eq. (14)
        if not used:
            self.vision_counts["fallbacks"] += 1
            return target, R_WS, step_height, sp.apex_ratio, False
        self.vision_counts["footholds"] += 1
        if not full:
            return corrected, R_WS, step_height, sp.apex_ratio, True
        self.vision_counts["full"] += 1
        R = swing_frame(lo, corrected, st.R_WB)  # eq. (15)
        if R is not None:
            R_WS = project_terrain_normal(R, hm.normal(corrected[0], corrected[1], vp.normal_radius_m))
        r = np.array([0.0, 0.0, self.foot_radius])  # eq. (16) for the feet's lowest points, on the surface
        c = optimise_clearance(  # eq. (16)
            lo - r,
            corrected - r,
            hm,
            vp.clearance_samples,
            vp.clearance_margin_m,
            sp.step_height_m,
            vp.step_height_max_m,
            sp.apex_ratio,
            dilation_m=vp.clearance_dilation_m,
        )
        if c.valid:
            return corrected, R_WS, c.step_height_m, c.apex_ratio, True
        return corrected, R_WS, step_height, sp.apex_ratio, True

    def _update_stair_mode(self, st: RobotState) -> None:
        """Stair mode (VII-B) at a body-motion start: on with a full map when ``stair_mode`` is "on"; with "auto"
        when the detector sees a flight around the robot, and it stays on while any riser remains in view."""
        mv, mode = self._map, self.p.stair_mode
        if mv is None or mv.use != "full" or mode == "off":
            self.stairs_active = False
        elif mode == "on":
            self.stairs_active = True
        else:
            vp = self.p.vision
            det = detect_stairs(  # along the direction of travel: the heading turned by its quadrant
                mv.height_map,
                st.com[:2],
                self.yaw_des + 0.5 * math.pi * self.travel_quadrant,
                flat_m=vp.flat_tol_m,
                min_tread_m=vp.stair_min_tread_m,
                max_tread_m=vp.stair_max_tread_m,
                min_rise_m=vp.stair_min_rise_m,
                max_rise_m=vp.stair_max_rise_m,
            )
            self.stairs_active = det.found or (self.stairs_active and det.any_riser)
        self.vision_counts["stair_body_motions"] += self.stairs_active

    def _resequence(self, st: RobotState, leg: int) -> None:
        """Gait resequencing at the touchdown of ``leg`` (VII-B 1): the other foot of its pair swings next when
        that brings both onto the same step (:func:`~quadcrawl.planning.stairs.resequence_leg`)."""
        sideways = self.travel_quadrant % 2 == 1
        other = leg ^ (2 if sideways else 1)  # the leg beside it, across the direction of travel
        if self.sm.sequence[(self.sm.index + 1) % 4] == other:
            return
        vp = self.p.vision
        hm = self._map.height_map
        target = self._blind_target(st, other)
        target, _ = conservative_foothold(
            st.feet_pos[other],
            target,
            hm,
            edge_margin_m=vp.edge_margin_m,
            max_shift_m=vp.edge_shift_max_m,
            flat_m=vp.flat_tol_m,
        )
        corrected, used = vision_foothold(target, hm, self.foot_radius)
        z_next = float(corrected[2]) if used else math.nan
        if resequence_leg(leg, st.feet_pos[:, 2], z_next, vp.resequence_tol_m, sideways) is not None:
            self.sm.swap_next(other)
            self.vision_counts["resequences"] += 1
            log.debug("stair mode: leg %d swings next (its pair's other foot, leg %d, landed a step away)", other, leg)

    @property
    def step_height(self) -> float:
        """[m] the swing apex above lift-off: ``step_height_m``, or, with ``rise_memory_swings``, enough to clear
        the largest rise a foot climbed in the last swings by ``step_clearance_m`` (at most ``step_height_max_m``)."""
        sp = self.sp
        if self.p.rise_memory_swings == 0 or not self.rises:
            return sp.step_height_m
        return min(max(sp.step_height_m, max(self.rises) + sp.step_clearance_m), sp.step_height_max_m)

    def _reflex_trajectory(
        self, foot: np.ndarray, target: np.ndarray, R_WS: np.ndarray, r_x: float, t_rfx: float
    ) -> StepReflexTrajectory:
        """The reflex from ``foot``: the impact point, or for a missed reflex the lift-off foot (r_x = 0).

        Both go back by at least ``back_min_m``. A missed reflex's foot landed where the impact in swing-down
        left it, against the riser: lifted straight up (the paper's alpha_rfx = 90 deg at r_x = 0) it scraped
        the riser, and on a course of 12 cm rises crossed backwards a hind foot was held at the nose, came
        down under the trunk and the robot rolled over (benchmarks/rough_courses.py --travel backward, seed
        5021)."""
        p = self.p.step_reflex
        search = self.p.touchdown.search_speed_mps
        return StepReflexTrajectory(
            foot, target, R_WS, r_x, p.height_m, t_rfx, search, back_min=p.back_min_m, past_obstacle=p.past_obstacle_m
        )

    def _check_step_reflex(self, t: float, st: RobotState, leg: int) -> None:
        """Frontal impact detection during the swing (Fig. 13): the reflex in swing-up, scheduled in swing-down;
        none while searching (past the nominal swing, the foot's contacts are touchdowns)."""
        sw = self.swing
        ts = t - self.swing_t0
        ref, ref_vel, searching = self._swing_reference(ts)
        if searching or self._reflexes_in_swing >= self.p.step_reflex.max_per_swing:
            return
        force = _norm3(st.grf[leg])
        if force < self.p.step_reflex.threshold_n:  # no impact (frontal_impact's own first test)
            return
        if self._at_joint_limit(st, leg):
            return
        # Ours: past the apex the paper schedules the reflex for the leg's next swing (the contact there is taken
        # for a touchdown). A force that points into the terrain is no touchdown: the ground never pulls a foot
        # down, an edge above it does (a riser's nose caught from below). On a turning flight a front foot swung
        # diagonally met the next nose just after its apex and pushed on under it for the rest of the swing
        # (~200 N back for 0.5 s): the trunk was dragged back 20 cm and a hind foot off its tread (stairs course
        # 1209). Such an impact, at least 15 deg below the terrain plane, is answered as one in swing-up; a push
        # along the plane (a riser's face met square) stays the paper's.
        f = st.grf[leg]
        down = self.p.step_reflex.pushed_down_reflex and float(f @ self.plane.normal) < -_PUSHED_DOWN_SIN * force
        up = sw.swing_up(ts) or down
        hit = self.step_reflex.check(leg, up, f, sw.R, st.feet_pos[leg], ref, st.feet_vel[leg], ref_vel)
        if hit:  # replace the swing by the reflex from the actual foot (eqs. 22-23)
            r_x = float(sw.R[:, 0] @ (ref - sw.p_lo))  # eq. (23): distance covered along the swing X axis
            t_rfx = max(sw.duration - ts, self.p.step_reflex.min_time_s)  # eq. (22), with a floor (ours)
            self.swing = self._reflex_trajectory(st.feet_pos[leg], sw.p_tg, sw.R, r_x, t_rfx)
            self.swing_t0 = t
            self.step_reflex.started(leg, t)
            self._reflexes_in_swing += 1
            if self._near_joint_limit(st, leg):  # the leg cannot follow its retraction: raise its hip (ours)
                self.trunk_lift.start(t, self._stance_reach_room(st, leg))

    def _check_step_back(self, t: float, st: RobotState, leg: int) -> None:
        """Ours (``vision.step_back``; README, stepping back on a descent): a full-vision swing down a step whose
        foot is held at a joint limit of its leg while still over the tread it leaves, lagging its reference by
        ``held_lag_m`` along the swing, cannot get past the nose: on the descents a hind leg met its HFE limit
        mid-swing a few cm short of the nose while the reference ran on, and the foot came down on the nose. The
        swing is replaced by a short one from the foot back onto that tread, to the nearest level place behind it
        (at least ``edge_margin_m`` from the edge); the leg steps over the nose at its next swing, with the trunk
        higher (:meth:`_step_back_rise`). Once per swing, and not in the swing after one that stepped back
        (stepping back every time, course 128 stalled: its hind feet met the limit again); never while searching."""
        sw = self.swing
        if sw is None or sw is not self._descent or not self.p.vision.step_back or self._map is None:
            return
        ts = t - self.swing_t0
        ref, _, searching = self._swing_reference(ts)
        foot = st.feet_pos[leg]
        if searching or float(sw.R[:, 0] @ (ref - foot)) < self.p.step_reflex.held_lag_m:
            return
        if not self._near_joint_limit(st, leg):
            return
        vp, hm = self.p.vision, self._map.height_map
        under = map_height(hm, foot[0], foot[1])
        upper = self.liftoff_z[leg] - self.foot_radius  # the surface of the tread the foot leaves
        if not math.isfinite(under) or under < upper - vp.flat_tol_m:  # already over the lower tread
            return
        back = step_back_foothold(
            foot,
            sw.p_tg[:2] - sw.p_lo[:2],
            hm,
            edge_margin_m=vp.edge_margin_m,
            max_shift_m=vp.edge_shift_max_m,
            flat_m=vp.flat_tol_m,
        )
        if back is None:
            return
        back[2] += self.foot_radius
        R_WS = terrain_frame(self.plane.normal, self._travel_axis(st))
        search = self.p.touchdown.search_speed_mps
        self.swing = SwingTrajectory(foot, back, R_WS, self.sm.t_swing, 0.03, 0.5, search)
        self.swing_t0 = t
        self._descent = None
        self._stepped_back[leg] = True
        self.step_backs += 1
        log.debug("leg %d held at a joint limit short of the nose at t=%.2f: it steps back", leg, t)

    def _step_back_rise(self, st: RobotState) -> float:
        """[m] how much higher the body motion before a leg's swing puts the CoM when that leg stepped back in its
        last swing (:meth:`_check_step_back`): ``step_reflex.lift_m``, no more than the stance legs can extend.
        Ours: from 10 cm before the nose a hind leg at its HFE limit still came down on it (a hip 0.35 m above
        the tread bends the knee, and the thigh goes forward with it); a higher hip leaves the leg straighter. The
        lift-off of that swing clears the leg's flag, so the body motion after it starts the CoM back down."""
        if not self._stepped_back[self.sm.swing_leg]:  # set only by the rule, so only with vision.step_back
            return 0.0
        leg = self.sm.swing_leg
        return min(self.p.step_reflex.lift_m, self._stance_reach_room(st, leg))

    def _at_joint_limit(self, st: RobotState, leg: int) -> bool:
        """Whether a joint of ``leg`` is within ``step_reflex.joint_limit_margin_rad`` of a limit (encoders)
        while the estimated force on the foot stays under twice the reflex threshold: the impedance pushing a
        joint into its limit shows as a foot force of that size (61-160 N measured, a hind leg at its HFE limit
        on the 22 deg descent), a foot that hit a riser feels more (500-600 N, a front foot at a stair's riser
        with its knee at the limit)."""
        if _norm3(st.grf[leg]) >= 4.0 * self.p.step_reflex.threshold_n:
            return False
        return self._near_joint_limit(st, leg)

    def _near_joint_limit(self, st: RobotState, leg: int) -> bool:
        """Whether a joint of ``leg`` is within ``step_reflex.joint_limit_margin_rad`` of a limit (encoders)."""
        if self._q_lower is None:
            return False
        j = slice(3 * leg, 3 * leg + 3)
        margin = self.p.step_reflex.joint_limit_margin_rad
        q = st.q[j]
        return bool(np.any(q <= self._q_lower[j] + margin) or np.any(q >= self._q_upper[j] - margin))

    def _hip_in_world(self, st: RobotState, leg: int) -> np.ndarray:
        """(3,) [m] the leg's HAA joint in the world, at the estimated trunk pose."""
        return st.base_pos + st.R_WB @ self.hips_in_base[leg]

    def _stance_reach_room(self, st: RobotState, swing_leg: int) -> float:
        """[m] how much farther the stance legs' hips may rise before a leg reaches ``leg_reach_m`` (the least
        over the stance legs of the reach left, hip to foot)."""
        room = math.inf
        for leg in range(4):
            if leg != swing_leg:
                room = min(room, self.p.leg_reach_m - _norm3(self._hip_in_world(st, leg) - st.feet_pos[leg]))
        return max(room, 0.0)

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

    def _touchdown(self, st: RobotState, leg: int) -> None:
        if self.swing is not None:  # how far the planned foothold's height was off the haptic touchdown's
            self.touchdown_errors.append(float(self.swing.p_tg[2] - st.feet_pos[leg, 2]))
        again = self.swing is not None and self._short_after_missed_reflex(st, leg)
        self.slip.on_touchdown(leg, st.feet_pos[leg])
        self.feet_ref[leg] = st.feet_pos[leg]
        if self.p.rise_memory_swings:
            self.rises.append(max(float(st.feet_pos[leg, 2] - self.liftoff_z[leg]), 0.0))
        self.touchdowns += 1
        self.swing = None
        self._follow_travel()
        if self.stairs_active and self._map is not None and self._map.use == "full":
            self._resequence(st, leg)
        if again and self.sm.swing_again():  # after the stair mode's resequencing: this leg goes first
            self.missed_resteps += 1
            log.debug("leg %d landed short after a missed reflex at t=%.2f: it swings again", leg, st.t)

    def _short_after_missed_reflex(self, st: RobotState, leg: int) -> bool:
        """Ours: whether the swing of ``leg`` now touching down had its frontal impact in swing-down (V-C's missed
        reflex, scheduled for the leg's next swing) and lands short of its foothold by more than
        ``step_reflex.missed_restep_fraction`` of its step; such a leg swings again at once, the reflex with it.
        Left for its next turn, it stands behind while the other three swing and the trunk moves on: on stairs
        course 1341 (a turning flight of 15.3 cm rises) a front foot 21 cm short of its foothold had its HFE at the
        stop by then, and the robot fell backwards."""
        fraction = self.p.step_reflex.missed_restep_fraction
        if fraction is None or not self.step_reflex.pending[leg]:
            return False
        sw = self.swing
        tx, ty = float(sw.p_tg[0]), float(sw.p_tg[1])
        x, y = (float(v) for v in st.feet_pos[leg, :2])
        return math.hypot(tx - x, ty - y) > fraction * math.hypot(tx - float(sw.p_lo[0]), ty - float(sw.p_lo[1]))

    def _travel_axis(self, st: RobotState) -> np.ndarray:
        """(3,) the base's X axis turned to the quadrant of travel (world): the blind swing frame's X, along which
        the step reflex feels for an impact and retracts (V-C: "if the robot walks sideways, the step will be
        triggered along the swing-plane, which will be oriented laterally"; backwards, along -X)."""
        R = st.R_WB
        q = self.travel_quadrant
        return R[:, 0] if q == 0 else R[:, 1] if q == 1 else -R[:, 0] if q == 2 else -R[:, 1]

    def _follow_travel(self) -> None:
        """At a touchdown, or before walking off from rest: the gait sequence turned to the quadrant of the
        set-point's direction when that quadrant changed (:func:`~quadcrawl.planning.state_machine.travel_quadrant`;
        the sequence goes on from the leg that swung last). A stair-mode swap holds until then."""
        if not self.p.gait_follows_travel or self.last_cmd is None:
            return
        quadrant = travel_quadrant(self.last_cmd[0], self.last_cmd[1], self.travel_quadrant)
        if quadrant != self.travel_quadrant:
            self.travel_quadrant = quadrant
            self.sm.change_sequence(sequence_for_quadrant(tuple(self.p.sequence), quadrant))
            self.sequence_changes += 1
            log.debug("gait sequence turned to quadrant %d of travel: %s", quadrant, self.sm.sequence)

    # -- rescheduling ---------------------------------------------------------------------------------------
    def _on_command_change(self, t: float, cmd: tuple[float, float, float]) -> None:
        """Time rescheduling (Section IV-D): new durations take effect inside the active phase; where it is too
        late in the phase to reschedule, the phase finishes as planned and the phases after it take the new
        durations."""
        self.step_plan = self._plan_steps(cmd)
        phase = self.sm.phase
        if phase is Phase.MOVE_BODY:
            tb = t - self.body_t0
            T_new = self.sm.t_move_body
            if tb < self.body.com.duration and 0.0 < tb < 0.6 * T_new:
                move = self.body.com.eval(self.body.com.duration)[0] - self.body.com.eval(0.0)[0]
                T_new = self._body_motion_duration(move, T_new)
                if T_new > self.sm.t_move_body:
                    self.sm.hold_phase(T_new)
                self.body.reschedule(tb, T_new)
                self.reschedules += 1
            else:
                self.sm.hold_phase(max(self.body.com.duration, tb))
        elif phase is Phase.SWING and self.swing is not None:
            if self.swing.reschedule(t - self.swing_t0, self.sm.t_swing):
                self.reschedules += 1

    # -- main -----------------------------------------------------------------------------------------------
    def update(self, t: float, st: RobotState, command: Command, map_view: MapView | None = None) -> PlannerOutput:
        """References at time t [s] for the controller's estimate ``st`` and the user's ``command``; ``map_view``
        the height map and how to use it (None: blind, Section IV-A; "z_only": eq. 14; "full": eqs. 14-16 and
        the stair mode)."""
        self._swing_ref = None
        self._map = map_view
        cmd = self._speed_limited(t, command.as_tuple())
        moving = not command.is_zero
        dt = 0.0 if self.t_last is None else t - self.t_last
        self.yaw_des = integrate_heading(self.yaw_des, cmd[2], dt, yaw_of(st.R_WB), self._heading_lead_max)
        self.t_last = t
        if self.zmp is not None:
            self.zmp.update(dt, st.external_wrench)
        if cmd != self.last_cmd:
            if self.last_cmd is not None:
                self._on_command_change(t, cmd)
            else:
                self.step_plan = self._plan_steps(cmd)
            self.last_cmd = cmd
        sm = self.sm
        if self.p.slip.enabled and sm.phase is not Phase.IDLE:
            unloaded = sm.swing_leg if sm.phase in _UNLOADED_PHASES else None
            self.slip.update(t, st, unloaded, self.plane.normal)
            lost = self.slip.lost(st.feet_pos, unloaded) if sm.phase in (Phase.MOVE_BODY, Phase.UNLOAD) else []
            self.slip.follow(st.feet_pos, self.feet_ref, unloaded)
            if lost:  # a stance foot slid off: it is placed again before anything else (gait resequencing, ours)
                leg = lost[0]
                self.resteps += 1
                log.debug("leg %d lost its foothold at t=%.2f: it steps again", leg, t)
                self.transitions.append(sm.restep(t, leg))
                self._start_body_motion(t, st)
                self.slip.touchdown_pos[leg] = st.feet_pos[leg]
                return self._output(t)
        if sm.phase is Phase.IDLE and moving:  # walking off: in the sequence of the set-point's direction
            self._follow_travel()
        touchdown = False
        if sm.phase is Phase.SWING and self.swing is not None:
            leg = sm.swing_leg
            self._check_step_reflex(t, st, leg)
            self._check_step_back(t, st, leg)
            touchdown = self._touchdown_detected(t, dt, st, leg)
        for tr in sm.update(t, touchdown=touchdown, moving=moving):
            self.transitions.append(tr)
            if tr.to is Phase.MOVE_BODY:
                self._start_body_motion(t, st)
            elif tr.to is Phase.SWING:
                self._liftoff(t, st)
                self.contact_ticks = 0
            elif tr.to is Phase.LOAD:
                self._touchdown(st, tr.leg)
        return self._output(t)

    def _touchdown_detected(self, t: float, dt: float, st: RobotState, leg: int) -> bool:
        """Haptic touchdown of the swing ``leg``, or its workspace limit reached while searching (Section IV-A);
        drives the height reflex meanwhile (V-B)."""
        p = self.p.touchdown
        ts = t - self.swing_t0
        # Haptic touchdown: the GRF estimate says contact *and* the foot has stopped (the swing leg's own
        # acceleration also shows in the torque-based estimate, but then the foot is moving fast) *and* the
        # ground holds the foot up: its force within touchdown.force_cone_deg of the terrain normal (ours: the
        # face or the nose of a riser pushes the foot back, and a foot set there slides off).
        in_contact = (
            self.swing.touchdown_allowed(ts, p.after_fraction)
            and st.contacts[leg]
            and _norm3(st.feet_vel[leg]) < p.max_speed_mps
            and self.swing.past_obstacle(st.feet_pos[leg])
            and self._supported(st.grf[leg])
        )
        self.contact_ticks = self.contact_ticks + 1 if in_contact else 0
        if self.contact_ticks >= p.ticks:
            return True
        ref, _, searching = self._swing_reference(ts)
        if not searching:
            return False
        margin = self.p.leg_reach_m - float(np.linalg.norm(ref - self._hip_in_world(st, leg)))  # [m] left to the limit
        self.height_reflex.update(t, dt, leg, margin)
        if margin < 0.0:
            log.debug("leg %d reached the workspace limit while searching at t=%.2f", leg, t)
            return True  # stance is triggered in any case
        return False

    def _supported(self, grf: np.ndarray) -> bool:
        """Whether the force (3,) [N] on a foot lies within ``touchdown.force_cone_deg`` of the terrain normal."""
        f_n = float(grf @ self.plane.normal)
        return f_n > 0.0 and f_n >= self._cos_touchdown_cone * _norm3(grf)

    def _output(self, t: float) -> PlannerOutput:
        sm = self.sm
        c, cd, cdd, R, w, wd = self.body.reference(t - self.body_t0)
        if self.height_reflex.offset != 0.0:
            c[2] += self.height_reflex.offset  # c is a fresh array
        if self.trunk_lift.active:
            c[2] += self.trunk_lift.offset(t)
            cd[2] += self.trunk_lift.rate(t)  # cd is a fresh array too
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
        return PlannerOutput(
            trunk=trunk,
            feet_pos=feet,
            feet_vel=feet_vel,
            stance=stance,
            load_scale=load,
            normals=self.slip.normals(self.plane.normal, stance),
            mu=self.slip.mu.copy(),
        )

    # -- what others read -----------------------------------------------------------------------------------
    @property
    def reflexes(self) -> dict[str, int]:
        """Reflex activations so far by name (Section V): step, height, slip (and lift, step_back, restep,
        missed_restep, and reach, body motions drawn back within the support legs' torques, when they happened)."""
        out = {"step": self.step_reflex.count, "height": self.height_reflex.count, "slip": self.slip.count}
        if self.trunk_lift.count:
            out["lift"] = self.trunk_lift.count
        if self.step_backs:
            out["step_back"] = self.step_backs
        if self.resteps:
            out["restep"] = self.resteps
        if self.missed_resteps:
            out["missed_restep"] = self.missed_resteps
        if self.reach_limited:
            out["reach"] = self.reach_limited
        return out

    @property
    def status(self) -> PlannerStatus:
        """Counters so far: touchdowns, reschedulings, reflexes."""
        return PlannerStatus(
            phase=self.sm.phase.value,
            touchdowns=self.touchdowns,
            reschedules=self.reschedules,
            reflexes=self.reflexes,
            warnings=self.warnings,
        )

    @property
    def phase(self) -> Phase:
        """The current phase of the state machine."""
        return self.sm.phase

    @property
    def plane_fit(self) -> PlaneFit:
        """The last terrain plane."""
        return self.plane

    @property
    def plane_history(self) -> list[tuple[float, PlaneFit]]:
        """(t [s], plane) at every body-motion start."""
        return self.terrain.history

    @property
    def slipped(self) -> np.ndarray:
        """(4,) bool: a slip was detected since the leg's last touchdown."""
        return self.slip.slipped
