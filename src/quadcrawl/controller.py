"""The controller: sensors in, joint torques out (Fig. 3 of the paper, lower layers).

Each 1 kHz tick, from the joint encoders alone: joint impedance tau_pd = Kp (q_d - q) + Kd (qd_d - qd) on
top of the feed-forward torques tau_ff, saturated at the actuators' limits. Every ``decimation`` ticks
(250 Hz), from the full set of sensors: state estimation (Pinocchio), the planner's references, the trunk
controller (wrench, GRF QP, tau_ff) and the joint references by inverse kinematics of the planned feet seen
from the planned trunk pose (eqs. (3)-(4)), so the impedance agrees with the trunk controller.
"""

from __future__ import annotations

import logging

import numpy as np
import pinocchio as pin

from quadcrawl.config import ControllerParams
from quadcrawl.control.trunk import TrunkController
from quadcrawl.estimation.contact import contact_flags, estimate_grf
from quadcrawl.interface import (
    STAND_STILL,
    Command,
    JointReadings,
    Planner,
    PlannerOutput,
    RobotState,
    Sensors,
    TrunkOutput,
)
from quadcrawl.mathx.rotations import cross, matrix_to_rpy, quat_xyzw_to_matrix, skew
from quadcrawl.planning.stand import StandPlanner
from quadcrawl.robot.description import LEGS
from quadcrawl.robot.model import LegKinematics, RobotModel

__all__ = ["Controller", "build_controller", "shin_contact_normal"]

log = logging.getLogger(__name__)

_ORIGIN = np.zeros(3)
_VERTICAL_NORMALS = np.tile([0.0, 0.0, 1.0], (4, 1))
_VERTICAL_NORMALS.flags.writeable = False
_IK_PREDICT_MAX_M = 0.01  # [m] a foot target moving more than this in a trunk period: no linear IK prediction


def shin_contact_normal(r_contact: np.ndarray, r_foot: np.ndarray) -> np.ndarray:
    """Unit normal (3,) of a contact on the shin, pointing from the contact into the shin (Section V-D).

    The shin is a cylinder about the segment from the knee to the foot: the ground can push on it only
    perpendicular to its surface, towards its axis. ``r_contact`` and ``r_foot`` (3,) [m] are the contact
    point and the foot relative to the knee joint, world frame. NaNs when the point lies on the axis (no
    direction).
    """
    length = float(np.linalg.norm(r_foot))
    axis = r_foot / length
    s = min(max(float(r_contact @ axis), 0.0), length)
    to_axis = s * axis - r_contact
    dist = float(np.linalg.norm(to_axis))
    if dist < 1e-6:
        return np.full(3, np.nan)
    return to_axis / dist


class Controller:
    """Whole controller for one robot. ``step(sensors)`` once per simulator tick (1 kHz)."""

    def __init__(
        self, robot: RobotModel, params: ControllerParams | None = None, planner: Planner | None = None
    ) -> None:
        self.robot = robot
        self.params = params or ControllerParams()
        self.planner = planner or StandPlanner()
        self.data = robot.model.createData()
        self._trunk_dt = 1.0 / self.params.trunk_rate_hz  # [s]
        self.kin = LegKinematics(robot, tol=5e-5)  # 0.05 mm: ample for joint references, fewer Newton steps
        self.posture = np.array(
            [
                *self.params.posture_front,
                *self.params.posture_front,
                *self.params.posture_hind,
                *self.params.posture_hind,
            ]
        )
        q0 = robot.q_pin(np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]), self.posture)
        pin.ccrba(robot.model, self.data, q0, np.zeros(robot.nv))
        inertia_com = self.data.Ig.inertia.copy()
        self.trunk = TrunkController(self.params, robot.mass, inertia_com)
        self._knee_ids = [robot.model.getJointId(robot.desc.leg_joint_names[leg][2]) for leg in LEGS]
        self.shin_events = 0  # shin contacts that started (Section V-D), for the metrics
        self._shin_was = np.zeros(4, dtype=bool)
        self.limits = robot.torque_limits
        self._neg_limits = -self.limits
        self.reset()

    def reset(self) -> None:
        """Forget all state; the next ``step`` re-initialises the planner from the sensors."""
        self.tick = 0
        self.q_des = self.posture.copy()
        self._ik_last: tuple[np.ndarray, np.ndarray] | None = None  # last IK's targets and Jacobian inverses
        self.ik_residual = 0.0
        self.qd_des = np.zeros(12)
        self.tau_ff = np.zeros(12)
        self.tau_demand = np.zeros(12)
        self.state: RobotState | None = None
        self.plan: PlannerOutput | None = None
        self.trunk_out: TrunkOutput | None = None
        self._started = False

    # -- estimation ---------------------------------------------------------------------------------------
    def estimate(self, s: Sensors) -> RobotState:
        """State estimate from one tick's sensors (Pinocchio kinematics at the measured configuration)."""
        rb = self.robot
        R = quat_xyzw_to_matrix(s.base_quat_xyzw)
        q = rb.q_pin(_ORIGIN, s.base_quat_xyzw, s.joint_pos)  # base at the origin, world-aligned axes
        v = rb.v_pin(s.base_linvel_in_base, s.base_angvel_in_base, s.joint_vel)
        m, d = rb.model, self.data
        pin.centerOfMass(m, d, q, v)
        com_rel, com_vel = d.com[0].copy(), d.vcom[0].copy()
        pin.computeJointJacobians(m, d, q)
        J = np.empty((4, 3, 3))
        feet_rel = np.empty((4, 3))
        lwa = pin.LOCAL_WORLD_ALIGNED
        for i, (fid, c0) in enumerate(zip(self.kin._fids, self.kin._c0, strict=True)):
            feet_rel[i] = pin.updateFramePlacement(m, d, fid).translation
            J[i] = pin.getFrameJacobian(m, d, fid, lwa)[:3, c0 : c0 + 3]
        g = pin.computeGeneralizedGravity(m, d, q)[rb.v_sel]
        shin_points = shin_J = shin_normals = None
        if s.shin_contact_in_world is not None:
            shin_points = np.asarray(s.shin_contact_in_world, dtype=float)
            shin_J = np.zeros((4, 3, 3))
            shin_normals = np.full((4, 3), np.nan)
            base = np.asarray(s.base_pos_in_world, dtype=float)
            touching = [] if np.isnan(shin_points).all() else np.flatnonzero(~np.isnan(shin_points[:, 0])).tolist()
            for i in touching:
                # v_p = v_o + w x (p - o) for the point p on the lower leg (o: the knee joint, V-D)
                jid, c0 = self._knee_ids[i], self.kin._c0[i]
                Jj = pin.getJointJacobian(m, d, jid, pin.LOCAL_WORLD_ALIGNED)[:, c0 : c0 + 3]
                knee_rel = d.oMi[jid].translation
                r = shin_points[i] - base - knee_rel
                shin_J[i] = Jj[:3] - skew(r) @ Jj[3:]
                shin_normals[i] = shin_contact_normal(r, feet_rel[i] - knee_rel)
        if s.foot_force_in_world is not None:
            grf = np.asarray(s.foot_force_in_world, dtype=float)
        else:
            grf = estimate_grf(J, s.joint_torque, g)
        normals = self.plan.normals if self.plan is not None else _VERTICAL_NORMALS
        base = np.asarray(s.base_pos_in_world, dtype=float)
        omega = R.dot(s.base_angvel_in_base)
        qd = np.asarray(s.joint_vel, dtype=float)
        # foot velocities: base velocity + omega x r + J qd (each leg's own joints)
        feet_vel = cross(omega, feet_rel)
        feet_vel += R.dot(s.base_linvel_in_base)
        feet_vel += np.matmul(J, qd.reshape(4, 3, 1))[..., 0]
        return RobotState(
            t=s.t,
            base_pos=base,
            R_WB=R,
            omega=omega,
            com=base + com_rel,
            com_vel=com_vel,
            feet_pos=base + feet_rel,
            J=J,
            gravity_joints=g,
            grf=grf,
            contacts=contact_flags(grf, normals, self.params.contact_threshold_n),
            q=np.asarray(s.joint_pos, dtype=float),
            qd=qd,
            feet_vel=feet_vel,
            shin_points=shin_points,
            shin_J=shin_J,
            shin_normals=shin_normals,
        )

    # -- control ------------------------------------------------------------------------------------------
    def _joint_references(self, st: RobotState, plan: PlannerOutput) -> None:
        """q_d by IK of the planned feet seen from the planned trunk pose; qd_d by eq. (4)."""
        ref = plan.trunk
        R_d = ref.R_des
        com_off_world = R_d @ st.com_in_base
        base_des = ref.com_pos - com_off_world
        feet_in_base = (plan.feet_pos - base_des) @ R_d  # rows: R_d^T (x_f - p_b)
        # Warm start: one Newton step from last tick's solution with last tick's Jacobians, towards the new
        # targets (the references are smooth, so the IK usually starts within tolerance and stops there).
        # Where a target jumped (a touchdown resets the foot reference to the foot), that linearisation is
        # no good: start from last tick's solution moved on by its joint velocity instead.
        guess = self.q_des + self.qd_des * self._trunk_dt
        if self._ik_last is not None:
            feet_prev, J_inv_prev = self._ik_last
            step = feet_in_base - feet_prev
            if float(np.abs(step).max()) < _IK_PREDICT_MAX_M:
                guess = self.q_des + self.kin.joint_velocities(J_inv_prev, step)  # J^-1 dx, as eq. (4)
        ik = self.kin.inverse(feet_in_base, guess)
        q_des, J_inv, residual = ik.q, ik.jacobians_inv, ik.residual
        if not ik.converged.all():
            # Newton from a poor start can stall against a joint limit far from a reachable target (seen at
            # touchdowns, where the target jumps to the foot): try again from the measured joints and keep,
            # leg by leg, the closer solution.
            retry = self.kin.inverse(feet_in_base, st.q)
            better = retry.residual < residual
            if better.any():
                rows = np.repeat(better, 3)
                q_des = np.where(rows, retry.q, q_des)
                J_inv = np.where(better[:, None, None], retry.jacobians_inv, J_inv)
                residual = np.minimum(retry.residual, residual)
        self._ik_last = (feet_in_base, J_inv)
        self.q_des = q_des
        self.ik_residual = float(residual.max())  # [m] largest foot error of the last IK (diagnostic)
        # Eq. (3): foot velocity relative to the trunk = -(trunk motion) seen at the foot, plus the foot's own.
        base_vel_des = ref.com_vel - cross(ref.omega, com_off_world)
        rel_vel_world = plan.feet_vel - base_vel_des - cross(ref.omega, plan.feet_pos - base_des)
        # eq. (4): qd_i = J_i^-1 xd_i, with the inverses the IK already has
        self.qd_des = self.kin.joint_velocities(J_inv, rel_vel_world @ R_d)

    def _trunk_tick(self, s: Sensors, command: Command) -> None:
        st = self.estimate(s)
        if not self._started:
            yaw = matrix_to_rpy(st.R_WB)[2]
            self.planner.reset(st.com, yaw, st.feet_pos)
            self._started = True
        plan = self.planner.update(s.t, st, command)
        wrench = self.trunk.desired_wrench(plan.trunk, st.com, st.com_vel, st.R_WB, st.omega)
        shin_legs = np.zeros(0, dtype=int)
        if st.shin_points is not None and self.params.shin_contacts:
            touching = ~np.isnan(st.shin_points[:, 0])
            self.shin_events += int((touching & ~self._shin_was).sum())
            self._shin_was = touching
            # A stance leg's shin resting on an edge carries load; a swinging leg's shin that hits something
            # is an obstacle to the swing (the step reflex's business), not a support for the trunk.
            shin_legs = np.flatnonzero(touching & plan.stance)
        if shin_legs.size:
            grf, status, f_shin = self.trunk.distribute(
                wrench,
                st.feet_pos - st.com,
                plan.stance,
                plan.normals,
                plan.load_scale,
                plan.mu,
                shin_rel_com=st.shin_points[shin_legs] - st.com,
                shin_normals=np.where(
                    np.isnan(st.shin_normals[shin_legs]), plan.normals[shin_legs], st.shin_normals[shin_legs]
                ),
            )
        else:
            grf, status = self.trunk.distribute(
                wrench, st.feet_pos - st.com, plan.stance, plan.normals, plan.load_scale, plan.mu
            )
        g = st.gravity_joints if self.params.leg_gravity_compensation else np.zeros(12)
        self.tau_ff = self.trunk.feedforward_torques(st.J, grf, g)
        for k, leg in enumerate(shin_legs):  # tau = -J_shin^T f_shin for the shin contacts (V-D)
            self.tau_ff[3 * leg : 3 * leg + 3] -= st.shin_J[leg].T @ f_shin[k]
        self._joint_references(st, plan)
        self.state, self.plan = st, plan
        self.trunk_out = TrunkOutput(wrench_des=wrench, grf=grf, tau_ff=self.tau_ff, qp_status=status)

    @property
    def needs_full_sensors(self) -> bool:
        """Whether the next :meth:`step` is a trunk tick, which needs the full :class:`Sensors`; on the other
        ticks the joint impedance reads the encoders alone (:class:`JointReadings` is enough)."""
        return self.tick % self.params.decimation == 0

    def step(self, s: Sensors | JointReadings, command: Command = STAND_STILL) -> np.ndarray:
        """Joint torques (12,) [Nm], leg order, saturated at the actuator limits, for this tick's readings and
        the user's ``command`` (read on trunk ticks; between them the joint impedance runs alone).

        ``s`` must be the full :class:`Sensors` on trunk ticks (see :attr:`needs_full_sensors`)."""
        if self.tick % self.params.decimation == 0:
            if not isinstance(s, Sensors):
                raise TypeError(f"a trunk tick needs the full Sensors, got {type(s).__name__}")
            if not isinstance(command, Command):
                raise TypeError(f"command must be a quadcrawl Command, got {type(command).__name__}")
            self._trunk_tick(s, command)
        self.tick += 1
        p = self.params
        tau_pd = p.kp_joint * (self.q_des - s.joint_pos) + p.kd_joint * (self.qd_des - s.joint_vel)
        self.tau_demand = self.tau_ff + tau_pd
        return np.minimum(np.maximum(self.tau_demand, self._neg_limits), self.limits)  # np.clip, cheaper


def build_controller(params: ControllerParams | None = None, robot: RobotModel | None = None) -> Controller:
    """The crawl controller (Sections III-V) for ``robot`` (default: HyQ from example-robot-data) with
    ``params`` (default: :class:`ControllerParams`'s). Step it with ``step(readings, command)``."""
    from quadcrawl.planning.crawl import CrawlPlanner

    params = params or ControllerParams()
    robot = robot or RobotModel()
    return Controller(robot, params, planner=CrawlPlanner(params, robot.hips_in_base))
