"""The controller stack: sensors and the user's command in, joint torques out (Fig. 3 of the paper).

It runs at two rates, as HyQ's real-time computer does (Section V-E). Every 1 kHz tick, from the joint
encoders alone: the joint impedance tau = tau_ff + Kp (q_d - q) + Kd (qd_d - qd), saturated at the actuators'
limits (:mod:`quadcrawl.control.impedance`). Every ``decimation`` ticks (250 Hz), from the full set of sensors:
state estimation (:mod:`quadcrawl.estimation.state`), the planner's references for the command
(:mod:`quadcrawl.planning.crawl`), the trunk controller (wrench, GRF QP, tau_ff; :mod:`quadcrawl.control.trunk`)
and the joint references (:mod:`quadcrawl.control.joint_references`).

The controller sees only :class:`~quadcrawl.interface.Sensors` (or :class:`~quadcrawl.interface.JointReadings`
between trunk ticks) and a :class:`~quadcrawl.interface.Command`: it can drive a simulator or a robot alike.

Every reading is checked first (:mod:`quadcrawl.estimation.sensor_check`): a bad one (non-finite, absurd,
frozen) is replaced by what the other sensors give, and a fault that lasts ``fault_timeout_s`` or longer
makes a safe stop: the crawl planner is replaced by :class:`~quadcrawl.planning.safe_stop.SafeStopPlanner`
for the rest of the run, and :attr:`Controller.safe_stop` says which signal stopped it, why and when.

The height map (``Sensors.height_map``) reaches the planner as a :class:`~quadcrawl.interface.MapView`, or not
at all, as ``perception_mode`` says: blind: never; vision: always, for full use (eqs. 14-16); auto: the use
the map's measured quality allows (:mod:`quadcrawl.perception.quality`: residuals against the stance feet at
every new map and at every touchdown; the map re-registered vertically by its measured bias). A map that is
missing, stale (older than its expected latency plus ``perception_quality.map_timeout_s``: a frozen
perception system) or empty (every cell NaN) is no map: the planner steps blind until a fresh one comes.
"""

from __future__ import annotations

import logging
import math

import numpy as np
import pinocchio as pin

from quadcrawl.config import ControllerParams
from quadcrawl.control.impedance import JointImpedance
from quadcrawl.control.joint_references import JointReferences
from quadcrawl.control.trunk import TrunkController
from quadcrawl.estimation.disturbance_observer import DisturbanceObserver, contact_weights
from quadcrawl.estimation.sensor_check import SensorCheck, SensorFaultEvent, stance_leg_velocity
from quadcrawl.estimation.state import StateEstimator
from quadcrawl.interface import (
    STAND_STILL,
    Command,
    JointReadings,
    MapView,
    Planner,
    PlannerOutput,
    RobotState,
    Sensors,
    TrunkOutput,
)
from quadcrawl.mathx.rotations import matrix_to_rpy
from quadcrawl.perception.heightmap import HeightMap
from quadcrawl.perception.quality import MapQuality
from quadcrawl.planning.safe_stop import SafeStopPlanner
from quadcrawl.planning.stand import StandPlanner
from quadcrawl.robot.model import LegKinematics, RobotModel

__all__ = ["PERCEPTION_MODES", "Controller", "build_controller"]

PERCEPTION_MODES = ("blind", "vision", "auto")

log = logging.getLogger(__name__)

_VERTICAL_NORMALS = np.tile([0.0, 0.0, 1.0], (4, 1))
_VERTICAL_NORMALS.flags.writeable = False
_INF = math.inf
_NO_LEGS = np.zeros(0, dtype=int)
_NO_LEGS.flags.writeable = False


class Controller:
    """Whole controller for one robot. ``step(readings, command)`` once per simulator tick (1 kHz).

    After a trunk tick, ``state`` (the estimate), ``plan`` (the planner's output) and ``trunk_out`` (wrench,
    GRFs, feed-forward) hold that tick's values; ``tau_demand`` the last torque asked for before saturation.
    ``sensor_check`` holds the checks of the readings (its ``events``: every fault seen); ``safe_stop`` is
    None, or the fault that stopped the crawl (signal, reason, and ``t_start``; ``safe_stop_t`` [s] when the
    stop began).

    ``perception_mode`` (blind | vision | auto) says how the height map is used, ``map_age_s`` [s] how old
    a healthy map of the perception system can be (its latency plus a scan period; a map older than that plus
    ``perception_quality.map_timeout_s`` is stale). ``map_quality`` measures the map against the stance feet at
    every new map and at every touchdown (vision and auto); ``map_view`` is the view the planner got at the last
    trunk tick (None: blind); ``stale_map_ticks`` counts the trunk ticks that had a map but could not use it
    (stale or empty).
    """

    def __init__(
        self,
        robot: RobotModel,
        params: ControllerParams | None = None,
        planner: Planner | None = None,
        perception_mode: str = "blind",
        map_age_s: float = 0.0,
    ) -> None:
        if perception_mode not in PERCEPTION_MODES:
            raise ValueError(f"perception_mode: {perception_mode!r} must be one of {PERCEPTION_MODES}")
        self.robot = robot
        self.params = p = params or ControllerParams()
        self.perception_mode = perception_mode
        self.map_age_s = float(map_age_s)
        self.map_quality = MapQuality(p.perception_quality)
        self.planner: Planner = planner or StandPlanner()
        self.posture = robot.posture(p.posture_front, p.posture_hind)
        self.estimator = StateEstimator(robot, p.contact_threshold_n)
        self.observer = DisturbanceObserver(robot, p.observer) if p.observer.enabled else None
        # the joint limits as plain floats (the observer's hold tests them joint by joint at every trunk tick)
        self._limits_list = (np.asarray(robot.joint_lower).tolist(), np.asarray(robot.joint_upper).tolist())
        data = robot.model.createData()
        q0 = robot.q_pin(np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]), self.posture)
        pin.ccrba(robot.model, data, q0, np.zeros(robot.nv))
        self.trunk = TrunkController(p, robot.mass, data.Ig.inertia.copy(), robot.torque_limits)
        self.references = JointReferences(robot, self.posture, 1.0 / p.trunk_rate_hz)
        self.impedance = JointImpedance(p.kp_joint, p.kd_joint, robot.torque_limits)
        self.limits = self.impedance.limits
        self._decimation = p.decimation
        self.sensor_check = SensorCheck(self.posture, 1.0 / p.trunk_rate_hz)
        self.reset()

    def reset(self) -> None:
        """Forget all state; the next ``step`` re-initialises the planner from the sensors."""
        self.tick = 0
        self.references.reset()
        self.tau_ff = np.zeros(12)
        self.tau_demand = np.zeros(12)
        self.state: RobotState | None = None
        self.plan: PlannerOutput | None = None
        self.trunk_out: TrunkOutput | None = None
        self.shin_events = 0  # shin contacts that started (Section V-D), for the metrics
        self._shin_was = [False] * 4  # (4,) which shins touched at the last trunk tick
        self._started = False
        self.sensor_check.reset()
        if self.observer is not None:
            self.observer.reset()
        if isinstance(self.planner, SafeStopPlanner):  # the planner it took over from walks again
            self.planner = self.planner.previous
        self.safe_stop: SensorFaultEvent | None = None
        self.safe_stop_t: float | None = None
        self.bad_torque_ticks = 0  # ticks whose torques were not finite (replaced by zero: a last line)
        self.map_quality.reset()
        self.map_view: MapView | None = None
        self.stale_map_ticks = 0
        self._map_checked: HeightMap | None = None  # the last map found non-empty (checked once per map)
        self._map_scanned: HeightMap | None = None  # the last map checked against the stance feet

    @property
    def q_des(self) -> np.ndarray:
        """Joint position references (12,) [rad] of the impedance."""
        return self.references.q_des

    @property
    def qd_des(self) -> np.ndarray:
        """Joint velocity references (12,) [rad/s] of the impedance."""
        return self.references.qd_des

    @property
    def ik_residual(self) -> float:
        """[m] largest foot error of the last inverse kinematics (diagnostic)."""
        return self.references.ik_residual

    def estimate(self, s: Sensors) -> RobotState:
        """The state estimate for one tick's sensors (contact flags along the planner's last normals)."""
        return self.estimator.estimate(s, self.plan.normals if self.plan is not None else _VERTICAL_NORMALS)

    def _check_faults(self, t: float) -> None:
        """Latch the safe stop once a fault has lasted ``fault_timeout_s`` (from the last references)."""
        if self.safe_stop is not None or self.plan is None:
            return
        fault = self.sensor_check.expired(t, self.params.fault_timeout_s)
        if fault is None:
            return
        log.warning("safe stop at t=%.3f s: %s (%s since t=%.3f s)", t, fault.signal, fault.reason, fault.t_start)
        check = self.sensor_check
        self.planner = SafeStopPlanner(
            self.planner, t, self.plan, self.params, contacts_trusted=lambda: check.contacts_trusted
        )
        self.safe_stop, self.safe_stop_t = fault, t

    def _trunk_tick(self, s: Sensors, command: Command) -> None:
        s = self.sensor_check.check(s)
        self._check_faults(s.t)
        st = self.estimate(s)
        if self.sensor_check.twist_bad and self.plan is not None:
            st = stance_leg_velocity(st, self.plan.stance & (self.plan.load_scale > 0.5))
        if self.observer is not None:
            st = st.with_external_wrench(self._observe(s, st))
        if not self._started:
            self.planner.reset(st.com, matrix_to_rpy(st.R_WB)[2], st.feet_pos)
            self._started = True
        if self.perception_mode == "blind":
            plan = self.planner.update(s.t, st, command)
        else:
            hm = self._usable_map(s)
            if hm is not None and hm is not self._map_scanned and self.plan is not None:
                self._check_scan(hm, st, self.plan.stance)
            self.map_view = view = self._map_view(hm)
            plan = self.planner.update(s.t, st, command, view)
            if hm is not None and self.plan is not None:
                self._measure_map(hm, st, self.plan.stance, plan.stance)
        w_ext = st.external_wrench if self.params.disturbance_compensation else None
        wrench = self.trunk.desired_wrench(plan.trunk, st.com, st.com_vel, st.R_WB, st.omega, w_ext)
        shin_legs = self._loaded_shins(st, plan)
        g = st.gravity_joints if self.params.leg_gravity_compensation else np.zeros(12)
        shin = {}
        if shin_legs.size:
            normals = st.shin_normals[shin_legs]
            shin = {
                "shin_rel_com": st.shin_points[shin_legs] - st.com,
                "shin_normals": np.where(np.isnan(normals), plan.normals[shin_legs], normals),
                "shin_legs": shin_legs,
                "shin_jacobians": st.shin_J[shin_legs],
            }
        out = self.trunk.distribute(
            wrench,
            st.feet_pos - st.com,
            plan.stance,
            plan.normals,
            plan.load_scale,
            plan.mu,
            J_world=st.J,
            gravity_joints=g,
            **shin,
        )
        grf, status = out[0], out[1]
        f_shin = out[2] if shin else None
        self.tau_ff = self.trunk.feedforward_torques(st.J, grf, g)
        for k, leg in enumerate(shin_legs):  # tau = -J_shin^T f_shin for the shin contacts (V-D)
            self.tau_ff[3 * leg : 3 * leg + 3] -= st.shin_J[leg].T @ f_shin[k]
        self.references.update(st, plan)
        self.state, self.plan = st, plan
        self.trunk_out = TrunkOutput(wrench_des=wrench, grf=grf, tau_ff=self.tau_ff, qp_status=status)

    def _usable_map(self, s: Sensors) -> HeightMap | None:
        """The delivered map if it can be used now: present, fresh and not empty."""
        hm = s.height_map
        if hm is None:
            return None
        if s.t - hm.t > self.map_age_s + self.params.perception_quality.map_timeout_s:
            self.stale_map_ticks += 1
            return None
        if hm is not self._map_checked:
            if not np.isfinite(hm.heights).any():
                self.stale_map_ticks += 1
                return None
            self._map_checked = hm
        return hm

    def _measure_map(self, hm: HeightMap, st: RobotState, stance_was: np.ndarray, stance: np.ndarray) -> None:
        """The map's residual at each haptic touchdown of this tick: a leg the planner swung and now puts in
        stance (its touchdown detected), at the foot's estimated position less its radius."""
        radius = self.robot.foot_radius
        for leg, (was, now) in enumerate(zip(stance_was.tolist(), stance.tolist(), strict=True)):
            if now and not was:
                x, y, z = st.feet_pos[leg].tolist()
                self.map_quality.add_touchdown(hm, (x, y, z - radius))

    def _check_scan(self, hm: HeightMap, st: RobotState, stance: np.ndarray) -> None:
        """A new map against every foot the planner has in stance and whose contact is detected (the haptic
        ground truth of the quality's bias and noise), once per map."""
        self._map_scanned = hm
        radius = self.robot.foot_radius
        points = {}
        for leg, (planned, touching) in enumerate(zip(stance.tolist(), st.contacts.tolist(), strict=True)):
            if planned and touching:
                x, y, z = st.feet_pos[leg].tolist()
                points[leg] = (x, y, z - radius)
        self.map_quality.check_scan(hm, points)

    def _map_view(self, hm: HeightMap | None) -> MapView | None:
        """What the planner sees of the map ``hm`` (None: no usable map): per perception mode and quality.
        Vision: the map as delivered, always in full; auto: the use its quality allows, the map re-registered
        vertically by its measured bias (``perception_quality.register_vertically``)."""
        if hm is None:
            return None
        if self.perception_mode == "vision":
            return MapView(hm, "full")
        q = self.map_quality
        return None if q.use == "blind" else MapView(q.registered(hm), q.use)

    def _observe(self, s: Sensors, st: RobotState) -> np.ndarray:
        """The disturbance observer's estimate (6,) at this trunk tick (Section VIII): the measured centroidal
        momentum against gravity and the estimated GRFs, a swinging leg's (planner's last output) counted only
        as far as its force says it touches (:func:`contact_weights`); held while a reading is bad (replaced by
        the sensor checks), a shin touches something or a loaded leg's joint is at a limit (then its joint
        torques miss the load the shin or the stop takes)."""
        obs, p = self.observer, self.params.observer
        if self.sensor_check.bad_signals:  # readings replaced by the checks: the momentum is not measured now
            return obs.hold().copy()
        if st.shin_points is not None and any(x == x for x in st.shin_points[:, 0].tolist()):  # a row not NaN
            return obs.hold().copy()  # a shin's load is not in the torque-based GRFs: hold the estimate
        if self.plan is None:
            weights = None
        else:
            weights = contact_weights(st.grf, ~self.plan.stance, p.swing_force_ramp_n)
        if st.J is not None and s.foot_force_in_world is None:  # torque-based GRFs: a joint stop's torque is unseen
            if self._loaded_leg_at_limit(st.q, weights, p.joint_limit_margin_rad):
                return obs.hold().copy()
        h = obs.momentum(s.base_quat_xyzw, st.q, s.base_linvel_in_base, s.base_angvel_in_base, st.qd)
        return obs.update(s.t, h, st.com, st.feet_pos, st.grf, weights, st.R_WB, st.omega).copy()

    def _loaded_leg_at_limit(self, q: np.ndarray, weights: np.ndarray | None, margin: float) -> bool:
        """Whether a leg whose force counts (weight > 0; every leg without weights) has a joint within
        ``margin`` [rad] of a limit, on plain floats for the twelve joints (a NaN joint is at no limit)."""
        lo, hi = self._limits_list
        qs = q.tolist()
        w = weights.tolist() if weights is not None else [1.0] * 4
        for leg in range(4):
            if w[leg] > 0.0:
                for j in range(3 * leg, 3 * leg + 3):
                    if qs[j] <= lo[j] + margin or qs[j] >= hi[j] - margin:
                        return True
        return False

    def _loaded_shins(self, st: RobotState, plan: PlannerOutput) -> np.ndarray:
        """Legs whose shin touches something and may carry load (Section V-D); counts new shin contacts."""
        if st.shin_points is None or not self.params.shin_contacts:
            return _NO_LEGS
        # plain Python for the four legs (numpy's per-call cost dominates here): the same flags and counts
        touching = [x == x for x in st.shin_points[:, 0].tolist()]  # not NaN
        self.shin_events += sum(t and not w for t, w in zip(touching, self._shin_was, strict=True))
        self._shin_was = touching
        # A stance leg's shin resting on an edge carries load; a swinging leg's shin that hits something is an
        # obstacle to the swing (the step reflex's business), not a support for the trunk.
        legs = [i for i, (t, s) in enumerate(zip(touching, plan.stance.tolist(), strict=True)) if t and s]
        return np.array(legs, dtype=np.intp) if legs else _NO_LEGS

    @property
    def needs_full_sensors(self) -> bool:
        """Whether the next :meth:`step` is a trunk tick, which needs the full :class:`Sensors`; on the other
        ticks the joint impedance reads the encoders alone (:class:`JointReadings` is enough)."""
        return self.tick % self._decimation == 0

    def step(self, s: Sensors | JointReadings, command: Command = STAND_STILL) -> np.ndarray:
        """Joint torques (12,) [Nm], leg order, saturated at the actuator limits, for this tick's readings and
        the user's ``command`` (read on trunk ticks; between them the joint impedance runs alone).

        ``s`` must be the full :class:`Sensors` on trunk ticks (see :attr:`needs_full_sensors`)."""
        if self.tick % self._decimation == 0:
            if not isinstance(s, Sensors):
                raise TypeError(f"a trunk tick needs the full Sensors, got {type(s).__name__}")
            if not isinstance(command, Command):
                raise TypeError(f"command must be a quadcrawl Command, got {type(command).__name__}")
            self._trunk_tick(s, command)
            q, qd = self.state.q, self.state.qd
        else:
            q, qd = self.sensor_check.check_joints(s)
        self.tick += 1
        refs = self.references
        self.tau_demand = self.impedance.demand(self.tau_ff, refs.q_des, refs.qd_des, q, qd)
        tau = self.impedance.saturate(self.tau_demand)
        if not tau.dot(tau) < _INF:  # NaN or inf: never out of the controller (the checks should prevent it)
            self.bad_torque_ticks += 1
            if self.bad_torque_ticks == 1:
                log.error("non-finite joint torques at t=%.3f s: replaced by zero", s.t)
            tau = np.where(np.isfinite(tau), tau, 0.0)
        return tau


def build_controller(
    params: ControllerParams | None = None,
    robot: RobotModel | None = None,
    perception_mode: str = "blind",
    map_age_s: float = 0.0,
) -> Controller:
    """The crawl controller (Sections III-V) for ``robot`` (default: HyQ from example-robot-data) with
    ``params`` (default: :class:`ControllerParams`'s), using the height map as ``perception_mode`` says
    (blind | vision | auto; ``map_age_s`` [s]: how old a healthy map can be). Step it with
    ``step(readings, command)``."""
    from quadcrawl.planning.crawl import CrawlPlanner

    params = params or ControllerParams()
    robot = robot or RobotModel()
    limits = (robot.joint_lower, robot.joint_upper)
    planner = CrawlPlanner(
        params,
        robot.hips_in_base,
        joint_limits=limits,
        foot_radius=robot.foot_radius,
        mass_kg=robot.mass,
        kinematics=LegKinematics(robot),
    )
    return Controller(robot, params, planner=planner, perception_mode=perception_mode, map_age_s=map_age_s)
