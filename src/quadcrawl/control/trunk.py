"""The Trunk Controller (Section II, Fig. 3; Focchi et al. 2017): a virtual-model attractor on the CoM and
the trunk orientation plus gravity compensation gives a desired wrench, which a QP distributes over the
stance feet under unilateral and friction-cone constraints; feed-forward torques follow from the GRFs.

    W_d = W_vm + W_g                                   (desired wrench on the CoM, world frame)
    W_vm = [Kp_x (x_d - x) + Kd_x (xd_d - xd) + m xdd_d ;  Kp_o e_o + Kd_o (w_d - w)]
    W_g  = [m g e_z ; 0]
    f* = argmin |A f - W_d|_S^2 + alpha |f|^2  s.t. friction cones along each foot normal
    tau_ff = g_j(q) - sum_i J_i^T f_i                   (leg gravity compensation minus the GRF map)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from quadcrawl.config import ControllerParams
from quadcrawl.control.grf_qp import GrfQp
from quadcrawl.mathx.rotations import rotation_error

__all__ = ["TrunkController", "TrunkReference", "TrunkOutput"]

GRAVITY = 9.81  # [m/s^2]


@dataclass
class TrunkReference:
    """Desired trunk motion: CoM position (3,) [m], velocity (3,) [m/s], acceleration (3,) [m/s^2] in the
    world; orientation R_WB_des (3, 3); angular velocity (3,) [rad/s] and acceleration (3,) in the world."""

    com_pos: np.ndarray
    com_vel: np.ndarray
    com_acc: np.ndarray
    R_des: np.ndarray
    omega: np.ndarray
    omega_dot: np.ndarray


@dataclass(frozen=True)
class TrunkOutput:
    """One trunk-controller tick: wrench_des (6,), grf (4, 3) [N] (zero for legs not in the contact set),
    tau_ff (12,) [Nm], qp_status."""

    wrench_des: np.ndarray
    grf: np.ndarray
    tau_ff: np.ndarray
    qp_status: str


class TrunkController:
    """Desired wrench, GRF distribution and feed-forward torques; stateless but for the QP solver's cache."""

    def __init__(self, params: ControllerParams, mass: float, inertia_com: np.ndarray) -> None:
        self.params = params
        self.mass = mass  # [kg] whole robot
        self.inertia_com = inertia_com  # (3, 3) [kg m^2] centroidal inertia (base-aligned) used for feed-forward
        self.qp = GrfQp(params.qp_solver)
        self.kp_com = np.array(params.kp_com)
        self.kd_com = np.array(params.kd_com)
        self.kp_ori = np.array(params.kp_ori)
        self.kd_ori = np.array(params.kd_ori)
        self.weights = np.array(params.wrench_weights, dtype=float)

    def desired_wrench(
        self,
        ref: TrunkReference,
        com_pos: np.ndarray,
        com_vel: np.ndarray,
        R_WB: np.ndarray,
        omega_in_world: np.ndarray,
        external_wrench: np.ndarray | None = None,
    ) -> np.ndarray:
        """W_d = W_vm + W_g (- W_ext when an estimate is given) (6,): force [N] and torque about the CoM [Nm]."""
        force = self.kp_com * (ref.com_pos - com_pos) + self.kd_com * (ref.com_vel - com_vel) + self.mass * ref.com_acc
        force[2] += self.mass * GRAVITY  # W_g
        I_world = R_WB @ self.inertia_com @ R_WB.T
        torque = (
            self.kp_ori * rotation_error(ref.R_des, R_WB)
            + self.kd_ori * (ref.omega - omega_in_world)
            + I_world @ ref.omega_dot
        )
        w = np.concatenate([force, torque])
        if external_wrench is not None:
            w -= external_wrench
        return w

    def distribute(
        self,
        wrench_des: np.ndarray,
        feet_rel_com: np.ndarray,
        stance: np.ndarray,
        normals: np.ndarray,
        load_scale: np.ndarray,
        mu: np.ndarray | float | None = None,
        shin_rel_com: np.ndarray | None = None,
        shin_normals: np.ndarray | None = None,
    ) -> tuple[np.ndarray, str] | tuple[np.ndarray, str, np.ndarray]:
        """GRFs (4, 3) [N] for the legs flagged in ``stance`` (4,) bool; ``load_scale`` (4,) in [0, 1] scales
        each leg's largest normal force (load/unload ramps); normals (4, 3) unit terrain normals per foot.

        Section V-D: extra contact points on the shins (``shin_rel_com`` (k, 3) [m], ``shin_normals`` (k, 3))
        join the contact set and share the wrench; then the return value also holds their forces (k, 3).
        """
        grf = np.zeros((4, 3))
        idx = np.flatnonzero(stance)
        k_shin = 0 if shin_rel_com is None else len(shin_rel_com)
        if idx.size == 0 and k_shin == 0:
            return grf, "no_contacts"
        p = self.params
        scale = np.clip(load_scale[idx], 0.0, 1.0)
        f_max = p.f_max_n * scale
        f_max[f_max < 1.0] = 0.0  # a leg with less than 1 N allowed is unloaded (out of the QP)
        f_min = np.minimum(p.f_min_n, 0.5 * f_max)  # never f_min == f_max: a degenerate equality
        mu_v = np.full(idx.size, p.friction_mu) if mu is None else np.broadcast_to(mu, (4,))[idx]
        points, nrm = feet_rel_com[idx], normals[idx]
        if k_shin:
            points = np.vstack([points, shin_rel_com])
            nrm = np.vstack([nrm, shin_normals])
            mu_v = np.concatenate([mu_v, np.full(k_shin, p.friction_mu)])
            f_min = np.concatenate([f_min, np.zeros(k_shin)])  # a shin may carry nothing
            f_max = np.concatenate([f_max, np.full(k_shin, p.shin_f_max_n)])
        sol = self.qp.solve(wrench_des, points, nrm, mu_v, f_min, f_max, self.weights, p.qp_alpha)
        grf[idx] = sol.forces[: idx.size]
        if shin_rel_com is not None:
            return grf, sol.status, np.array(sol.forces[idx.size :])
        return grf, sol.status

    @staticmethod
    def feedforward_torques(J_world: np.ndarray, grf: np.ndarray, gravity_joints: np.ndarray) -> np.ndarray:
        """tau_ff = g_j - J_i^T f_i per leg: J_world (4, 3, 3) [d foot_W / d q_leg], grf (4, 3), g_j (12,)."""
        return gravity_joints - np.einsum("lji,lj->li", J_world, grf).reshape(12)
