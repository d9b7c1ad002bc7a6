"""The controller's robot model: Pinocchio, built from the same URDF as the simulator's MuJoCo model.

Joint vectors in quadcrawl are always in *leg order*: ``LEGS`` x (HAA, HFE, KFE), a (12,) array; this module
maps them to and from Pinocchio's configuration and velocity vectors by joint name, once, at start-up.

Leg kinematics (forward, inverse, Jacobian; eq. (4) of the paper) are computed in the *base frame*, for all
four legs at once: a batched Newton IK warm-started from the previous solution.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from quadcrawl.mathx.linalg3 import inv3
from quadcrawl.robot.description import LEGS, RobotDescription, load_description

__all__ = ["IkResult", "LegKinematics", "RobotModel", "as_slice"]


class RobotModel:
    """Pinocchio model of a quadruped with index maps from leg order to Pinocchio's vectors.

    Attributes: ``model`` (pin.Model with a free-flyer root), ``mass`` [kg], ``q_idx`` / ``v_idx`` (12,)
    indices of the leg-order joints into q (nq,) / v (nv,), ``foot_frame_ids`` (4,), ``knee_joint_ids`` (4,),
    ``leg_v_start`` (4,) first column of each leg's joints in v, ``torque_limits`` (12,) [Nm],
    ``joint_lower`` / ``joint_upper`` (12,) [rad], ``foot_radius`` [m], ``mirror_signs`` (12,) (:meth:`posture`).
    """

    def __init__(self, desc: RobotDescription | None = None) -> None:
        self.desc = desc or load_description("hyq")
        self.model: pin.Model = pin.buildModelFromUrdf(str(self.desc.urdf_path), pin.JointModelFreeFlyer())
        names = [n for leg in LEGS for n in self.desc.leg_joint_names[leg]]
        jids = [self.model.getJointId(n) for n in names]
        self.joint_names: tuple[str, ...] = tuple(names)
        self.q_idx = np.array([self.model.joints[j].idx_q for j in jids])
        self.v_idx = np.array([self.model.joints[j].idx_v for j in jids])
        self.foot_frame_ids = np.array([self._foot_frame(leg) for leg in LEGS])
        knees = [self.model.getJointId(self.desc.leg_joint_names[leg][2]) for leg in LEGS]
        self.knee_joint_ids: tuple[int, ...] = tuple(int(j) for j in knees)  # KFE joints, leg order
        cols = self.v_idx.reshape(4, 3)
        if any(list(c) != list(range(int(c[0]), int(c[0]) + 3)) for c in cols):
            raise ValueError("each leg's joints must be consecutive in Pinocchio's velocity vector")
        # first column of each leg's three joints in v (nv,): a leg's Jacobian block is [:, c : c + 3]
        self.leg_v_start: tuple[int, ...] = tuple(int(c[0]) for c in cols)
        haa = [self.model.getJointId(self.desc.leg_joint_names[leg][0]) for leg in LEGS]
        self.hips_in_base = np.array([self.model.jointPlacements[j].translation for j in haa])  # (4, 3) [m]
        self.torque_limits = np.array([self.desc.joints[n].effort for n in names])
        self.joint_lower = np.array([self.desc.joints[n].lower for n in names])
        self.joint_upper = np.array([self.desc.joints[n].upper for n in names])
        self.mass = float(pin.computeTotalMass(self.model))
        self.foot_radius = self.desc.foot_radius
        self.nq, self.nv = self.model.nq, self.model.nv
        # the joint entries as slices where they are consecutive (they are for a URDF's leg chains)
        self.q_sel = as_slice(self.q_idx)
        self.v_sel = as_slice(self.v_idx)
        self.mirror_signs = self._mirror_signs()

    def _mirror_signs(self) -> np.ndarray:
        """(12,) +-1, leg order: the sign that turns a left leg's joint angle into the one that puts the right
        leg in its mirror image (+1 where the URDF's right joint axis is the mirror of the left's, as HyQ's
        are; -1 where both axes point the same way, as a Unitree's HAA axes do)."""
        data = self.model.createData()
        pin.forwardKinematics(self.model, data, self.q_pin(np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]), np.zeros(12)))
        axes = []
        for n in self.joint_names:
            axes.append(data.oMi[self.model.getJointId(n)].rotation @ self.desc.joints[n].axis)
        axes = np.array(axes).reshape(4, 3, 3)
        signs = np.ones((4, 3))
        for left, right in ((0, 1), (2, 3)):
            # a rotation axis is a pseudo-vector: the mirror (y -> -y) of a rotation about a is about -(ax, -ay, az)
            image = -axes[left] * np.array([1.0, -1.0, 1.0])
            signs[right] = np.where(np.einsum("ij,ij->i", image, axes[right]) >= 0.0, 1.0, -1.0)
        return signs.reshape(12)

    def posture(self, front: np.ndarray, hind: np.ndarray) -> np.ndarray:
        """Leg-order joint angles (12,) [rad] of a posture given by the left legs' (HAA, HFE, KFE): ``front``
        (LF), ``hind`` (LH); the right legs take their mirror images (:attr:`mirror_signs`)."""
        return np.array([*front, *front, *hind, *hind]) * self.mirror_signs

    def _foot_frame(self, leg: str) -> int:
        """The frame of ``leg``'s foot point: the foot link's, or a frame added at its contact sphere's centre
        where that is off the link's origin (ANYmal's)."""
        link = self.desc.foot_link_names[leg]
        fid = self.model.getFrameId(link)
        offset = self.desc.foot_offsets.get(leg)
        if offset is None or not np.any(offset):
            return int(fid)
        parent = self.model.frames[fid]
        placement = parent.placement * pin.SE3(np.eye(3), np.asarray(offset, dtype=float))
        frame = pin.Frame(f"{link}_contact", parent.parentJoint, fid, placement, pin.FrameType.OP_FRAME)
        return int(self.model.addFrame(frame))

    def q_pin(self, base_pos: np.ndarray, base_quat_xyzw: np.ndarray, q_joints: np.ndarray) -> np.ndarray:
        """Pinocchio configuration (nq,) from base position (3,) [m], orientation quaternion (x, y, z, w)
        and leg-order joint positions (12,) [rad]."""
        q = np.empty(self.nq)
        q[:3] = base_pos
        q[3:7] = base_quat_xyzw
        q[self.q_sel] = q_joints
        return q

    def v_pin(self, v_base_in_base: np.ndarray, w_base_in_base: np.ndarray, qd_joints: np.ndarray) -> np.ndarray:
        """Pinocchio velocity (nv,): base twist in the base frame [m/s, rad/s], joint rates (12,) [rad/s]."""
        v = np.empty(self.nv)
        v[:3] = v_base_in_base
        v[3:6] = w_base_in_base
        v[self.v_sel] = qd_joints
        return v

    def joints_from_q(self, q: np.ndarray) -> np.ndarray:
        """Leg-order joint positions (12,) from a Pinocchio configuration."""
        return q[self.q_idx]


def as_slice(idx: np.ndarray) -> slice | np.ndarray:
    """``idx`` as an equivalent slice when its entries are consecutive and increasing, else ``idx``."""
    if idx.size and np.array_equal(idx, np.arange(idx[0], idx[0] + idx.size)):
        return slice(int(idx[0]), int(idx[0]) + idx.size)
    return idx


_INF4_LIST = [np.inf] * 4  # the IK's "previous error" before its first step [m]
_IK_STALL = 0.9  # a leg whose IK error shrank by less than 10 % in a Newton step has stalled [-]


@dataclass(frozen=True)
class IkResult:
    """Inverse kinematics of the four legs: q (12,) [rad], residual (4,) [m], converged (4,) bool, and the
    base-frame leg Jacobians (4, 3, 3) at the last linearisation point (within ``tol`` of q)."""

    q: np.ndarray
    residual: np.ndarray
    converged: np.ndarray
    jacobians: np.ndarray
    jacobians_inv: np.ndarray  # (4, 3, 3) inverses of ``jacobians`` (eq. 4 uses them)


class LegKinematics:
    """Forward/inverse kinematics and Jacobians of the legs in the base frame (own ``pin.Data``)."""

    def __init__(self, robot: RobotModel, tol: float = 1e-6, max_iter: int = 20) -> None:
        self.robot = robot
        self.data = robot.model.createData()
        self.tol = tol  # [m]
        self.max_iter = max_iter
        self._q = robot.q_pin(np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]), np.zeros(12))
        # Plain ints and contiguous column ranges: the per-call Python overhead is most of the cost here.
        self._fids = [int(f) for f in robot.foot_frame_ids]
        self._c0 = list(robot.leg_v_start)
        self._feet_buf = np.empty((4, 3))
        self._foot_cols = [(i, fid, c0) for i, (fid, c0) in enumerate(zip(self._fids, self._c0, strict=True))]

    def _update(self, q_joints: np.ndarray, jacobians: bool) -> None:
        self._q[self.robot.q_sel] = q_joints
        if jacobians:
            pin.computeJointJacobians(self.robot.model, self.data, self._q)
        else:
            pin.forwardKinematics(self.robot.model, self.data, self._q)
        m, d, buf = self.robot.model, self.data, self._feet_buf
        for i, fid in enumerate(self._fids):
            buf[i] = pin.updateFramePlacement(m, d, fid).translation

    def _feet(self) -> np.ndarray:
        return self._feet_buf.copy()

    def _jacobians(self) -> np.ndarray:
        out = np.empty((4, 3, 3))
        m, d, lwa = self.robot.model, self.data, pin.LOCAL_WORLD_ALIGNED
        for i, (fid, c0) in enumerate(zip(self._fids, self._c0, strict=True)):
            out[i] = pin.getFrameJacobian(m, d, fid, lwa)[:3, c0 : c0 + 3]
        return out

    def _feet_and_jacobians(self, q_joints: np.ndarray) -> np.ndarray:
        """``_update(q_joints, jacobians=True)`` then ``_jacobians()`` in one pass over the feet (the same
        Pinocchio calls, each foot's placement before its Jacobian): the feet in ``_feet_buf``, the Jacobians
        (4, 3, 3) returned."""
        m, d = self.robot.model, self.data
        self._q[self.robot.q_sel] = q_joints
        pin.computeJointJacobians(m, d, self._q)
        buf, out, lwa = self._feet_buf, np.empty((4, 3, 3)), pin.LOCAL_WORLD_ALIGNED
        for i, fid, c0 in self._foot_cols:
            buf[i] = pin.updateFramePlacement(m, d, fid).translation
            out[i] = pin.getFrameJacobian(m, d, fid, lwa)[:3, c0 : c0 + 3]
        return out

    def foot_positions(self, q_joints: np.ndarray) -> np.ndarray:
        """Feet (4, 3) [m] in the base frame for leg-order joint positions (12,)."""
        self._update(q_joints, jacobians=False)
        return self._feet()

    def jacobians(self, q_joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Feet (4, 3) [m] and leg Jacobians (4, 3, 3) d(foot in base)/d(q_leg), in the base frame."""
        self._update(q_joints, jacobians=True)
        return self._feet(), self._jacobians()

    def inverse(self, feet_in_base: np.ndarray, q_guess: np.ndarray) -> IkResult:
        """Joint positions (12,) that put the feet at ``feet_in_base`` (4, 3) [m] (damped Newton, all legs).

        Joint limits are respected by clipping each Newton step to the joint box. A leg whose target is out of
        reach (beyond the workspace or past a joint limit) stops where its clipped steps stall, which is not in
        general the closest reachable point: with the knee straight, a clipped step keeps turning the hip, and
        for a target a few centimetres out of reach the foot can end tens of centimetres from it (the README's
        open items). Such a leg is reported with ``converged`` False.
        """
        lo, hi = self.robot.joint_lower, self.robot.joint_upper
        q = np.minimum(np.maximum(np.asarray(q_guess, dtype=float), lo), hi)  # np.clip, without its overhead
        err = np.zeros((4, 3))
        J = J_inv = np.zeros((4, 3, 3))
        tol = self.tol
        prev = _INF4_LIST
        for _ in range(self.max_iter):
            J = self._feet_and_jacobians(q)
            J_inv = inv3(J)
            err = feet_in_base - self._feet_buf  # a new array: the buffer itself is not kept
            # each leg's largest error (numpy's max: NaN propagates), then the tests on plain floats
            e0, e1, e2, e3 = e = np.abs(err).max(axis=1).tolist()
            if e0 < tol and e1 < tol and e2 < tol and e3 < tol:  # max(e) < tol (False on NaN)
                break
            # An unreachable target (beyond the workspace or past a joint limit): that leg stops improving.
            # Stop once every leg has converged or stalled instead of spending max_iter iterations.
            if all(x < tol or x > _IK_STALL * p for x, p in zip(e, prev, strict=True)):
                break
            prev = e
            # Newton step per leg: the leg Jacobians are square (3 joints, point foot; footnote 8)
            dq = np.matmul(J_inv, err[..., None])
            q = np.minimum(np.maximum(q + dq.reshape(12), lo), hi)
        else:
            err = feet_in_base - self.foot_positions(q)
        # |err| per leg on plain floats: numpy's row sum of three is ((x + y) + z), and both square roots are
        # correctly rounded
        res = np.array([math.sqrt(x * x + y * y + z * z) for x, y, z in err.tolist()])
        return IkResult(q=q, residual=res, converged=res < 10 * self.tol, jacobians=J, jacobians_inv=J_inv)

    @staticmethod
    def joint_velocities(J_inv: np.ndarray, foot_vel_in_base: np.ndarray) -> np.ndarray:
        """Eq. (4): qd_i = J_i^-1 xd_i for each leg, from the inverses J_inv (4, 3, 3) (an IK result's
        ``jacobians_inv``) and the foot velocities (4, 3) -> (12,) [rad/s]."""
        return np.matmul(J_inv, np.asarray(foot_vel_in_base)[..., None]).reshape(12)
