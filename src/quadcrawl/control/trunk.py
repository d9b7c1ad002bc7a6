"""The Trunk Controller (Section II, Fig. 3; Focchi et al. 2017): a virtual-model attractor on the CoM and
the trunk orientation plus gravity compensation gives a desired wrench, which a QP distributes over the
stance feet under unilateral and friction-cone constraints; feed-forward torques follow from the GRFs.

    W_d = W_vm + W_g                                   (desired wrench on the CoM, world frame)
    W_vm = [Kp_x (x_d - x) + Kd_x (xd_d - xd) + m xdd_d ;  Kp_o e_o + Kd_o (w_d - w)]
    W_g  = [m g e_z ; 0]
    f* = argmin |A f - W_d|_S^2 + alpha |f|^2  s.t. friction cones (mu) along each foot normal (GrfQp)
                                                  and |g_i - J_i^T f_i| <= (1 - margin) tau_limit per joint
    tau_ff = g_j(q) - sum_i J_i^T f_i                   (leg gravity compensation minus the GRF map)

The torque rows keep the feed-forward within the actuators' limits less a share (``qp_torque_margin``) left to
the joint impedance's feedback; a leg whose shin also carries load (Section V-D) has its rows on the foot's
force alone (the shin's ``J_shin^T f_shin`` is added to tau_ff afterwards).
"""

from __future__ import annotations

import numpy as np

from quadcrawl.config import ControllerParams
from quadcrawl.control.grf_qp import GrfQp
from quadcrawl.interface import TrunkReference
from quadcrawl.mathx.rotations import rotation_error

__all__ = ["GRAVITY", "TrunkController"]

GRAVITY = 9.81  # [m/s^2]


class TrunkController:
    """Desired wrench, GRF distribution and feed-forward torques; stateless but for the QP solver's cache."""

    def __init__(
        self,
        params: ControllerParams,
        mass: float,
        inertia_com: np.ndarray,
        torque_limits: np.ndarray | None = None,
    ) -> None:
        """``torque_limits`` (12,) [Nm]: the actuators' limits, for the QP's torque rows (None: no rows)."""
        self.params = params
        self.mass = mass  # [kg] whole robot
        self.inertia_com = inertia_com  # (3, 3) [kg m^2] centroidal inertia (base-aligned) used for feed-forward
        self.qp = GrfQp(params.qp_solver)
        self.kp_com = np.array(params.kp_com)
        self.kd_com = np.array(params.kd_com)
        self.kp_ori = np.array(params.kp_ori)
        self.kd_ori = np.array(params.kd_ori)
        self.weights = np.array(params.wrench_weights, dtype=float)
        self.feedforward_limits: np.ndarray | None = None  # (4, 3) [Nm] bounds of |tau_ff| the QP keeps
        if torque_limits is not None and params.qp_torque_limits:
            self.feedforward_limits = _frozen(
                (1.0 - params.qp_torque_margin) * np.asarray(torque_limits, dtype=float).reshape(4, 3)
            )
        self.relaxed_torque_rows = 0  # torque rows the last QP relaxed (diagnostic)
        self._bounds_key: tuple | None = None  # inputs of the cached _contact_bounds result
        self._bounds: tuple = ()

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
        # Plain floats: for 3-vectors they beat a dozen numpy operations on tiny arrays (same arithmetic).
        m = float(self.mass)
        # W_vm force: Kp_x (x_d - x) + Kd_x (xd_d - xd) + m xdd_d
        force = _pd3(
            self.kp_com.tolist(), ref.com_pos.tolist(), com_pos.tolist(),
            self.kd_com.tolist(), ref.com_vel.tolist(), com_vel.tolist(),
            m, ref.com_acc.tolist(),
        )  # fmt: skip
        force[2] += m * GRAVITY  # W_g
        i_wd = R_WB.dot(self.inertia_com.dot(ref.omega_dot.dot(R_WB)))  # I_world omega_dot, I_world = R I R^T
        # W_vm torque: Kp_o e_o + Kd_o (w_d - w) + I_world wd_d (e_o is already the error: minus zero)
        torque = _pd3(
            self.kp_ori.tolist(), rotation_error(ref.R_des, R_WB).tolist(), [0.0, 0.0, 0.0],
            self.kd_ori.tolist(), ref.omega.tolist(), omega_in_world.tolist(),
            1.0, i_wd.tolist(),
        )  # fmt: skip
        w = np.array(force + torque)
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
        J_world: np.ndarray | None = None,
        gravity_joints: np.ndarray | None = None,
        shin_legs: np.ndarray | None = None,
        shin_jacobians: np.ndarray | None = None,
    ) -> tuple[np.ndarray, str] | tuple[np.ndarray, str, np.ndarray]:
        """GRFs (4, 3) [N] for the legs flagged in ``stance`` (4,) bool; ``load_scale`` (4,) in [0, 1] scales
        each leg's largest normal force (load/unload ramps); normals (4, 3) unit terrain normals per foot.

        With ``J_world`` (4, 3, 3) [d foot_W / d q_leg] and ``gravity_joints`` (12,) [Nm] (the g_j that
        :meth:`feedforward_torques` will add) and torque limits given at construction, the QP keeps each stance
        leg's ``|g_j - J^T f|`` within :attr:`feedforward_limits`.

        Section V-D: extra contact points on the shins (``shin_rel_com`` (k, 3) [m], ``shin_normals`` (k, 3))
        join the contact set and share the wrench; then the return value also holds their forces (k, 3). With
        their legs ``shin_legs`` (k,) and Jacobians ``shin_jacobians`` (k, 3, 3) [d p_shin_W / d q_leg], a
        shin's force counts in its leg's torque rows (the feed-forward adds ``-J_shin^T f_shin``), so the
        whole feed-forward stays within the limits.
        """
        k_shin = 0 if shin_rel_com is None else len(shin_rel_com)
        idx, all_feet, mu_v, f_min, f_max = self._contact_bounds(stance, load_scale, mu, k_shin)
        n_feet = idx.size
        if n_feet == 0 and k_shin == 0:
            return np.zeros((4, 3)), "no_contacts"
        if all_feet:  # no gather needed
            points, nrm = feet_rel_com, normals
        else:
            points, nrm = feet_rel_com[idx], normals[idx]
        if k_shin:
            points = np.concatenate((points, shin_rel_com))
            nrm = np.concatenate((nrm, shin_normals))
        torque = {}
        if J_world is not None and self.feedforward_limits is not None and n_feet:
            g = np.zeros((4, 3)) if gravity_joints is None else gravity_joints.reshape(4, 3)
            if all_feet:
                torque = {"jacobians": J_world, "gravity_torques": g, "torque_max": self.feedforward_limits}
            else:
                torque = {
                    "jacobians": J_world[idx],
                    "gravity_torques": g[idx],
                    "torque_max": self.feedforward_limits[idx],
                }
            if shin_jacobians is not None and k_shin:
                # a shin on a leg in the contact set acts on that leg's joints: its force joins the leg's rows
                row_of = {leg: j for j, leg in enumerate(idx.tolist())}
                legs_of_shins = np.asarray(shin_legs).tolist()
                pairs = [(row_of[leg], n_feet + s) for s, leg in enumerate(legs_of_shins) if leg in row_of]
                if pairs:
                    sel = [s - n_feet for _, s in pairs]
                    torque["coupled_legs"] = [r for r, _ in pairs]
                    torque["coupled_contacts"] = [c for _, c in pairs]
                    torque["coupled_jacobians"] = np.asarray(shin_jacobians, dtype=float)[sel]
        sol = self.qp.solve(wrench_des, points, nrm, mu_v, f_min, f_max, self.weights, self.params.qp_alpha, **torque)
        self.relaxed_torque_rows = sol.relaxed_torque_rows
        if all_feet:
            grf = sol.forces[:4].copy()
        else:
            grf = np.zeros((4, 3))
            grf[idx] = sol.forces[:n_feet]
        if shin_rel_com is not None:
            return grf, sol.status, np.array(sol.forces[n_feet:])
        return grf, sol.status

    def _contact_bounds(
        self, stance: np.ndarray, load_scale: np.ndarray, mu: np.ndarray | float | None, k_shin: int
    ) -> tuple[np.ndarray, bool, np.ndarray, np.ndarray, np.ndarray]:
        """Stance feet (indices, and whether they are all four) and per-contact mu (the friction cone's
        coefficient, as GrfQp takes it), f_min, f_max [N] of the QP (stance feet, then the k_shin shins); mu etc.
        are None without contacts.

        Cached: stance, load scales and mu change only at gait events and during load/unload ramps.
        """
        stance_l = np.asarray(stance).tolist()
        load_l = np.asarray(load_scale).tolist()
        mu_key = None if mu is None else np.asarray(mu).tolist()
        p = self.params
        key = (stance_l, load_l, mu_key, k_shin, p)
        if key == self._bounds_key:  # compares the values
            return self._bounds
        legs = [i for i, in_stance in enumerate(stance_l) if in_stance]
        idx = np.array(legs, dtype=np.intp)
        if not legs and not k_shin:
            self._bounds = (idx, False, None, None, None)
        else:
            # Plain floats for the <= 4 legs (cheaper than numpy); NaN propagates as in np.clip and np.minimum.
            f_max, f_min = [], []
            for i in legs:
                f_max_i = p.f_max_n * min(max(load_l[i], 0.0), 1.0)
                if f_max_i < 1.0:  # a leg with less than 1 N allowed is unloaded (out of the QP)
                    f_max_i = 0.0
                f_max.append(f_max_i)
                f_min.append(_nan_min(p.f_min_n, 0.5 * f_max_i))  # never f_min == f_max: a degenerate equality
            if mu is None:
                mu_v = [p.friction_mu] * len(legs)
            else:
                mu_4 = mu_key if np.shape(mu) == (4,) else np.broadcast_to(mu, (4,)).tolist()
                mu_v = [mu_4[i] for i in legs]
            if k_shin:
                mu_v += [p.friction_mu] * k_shin
                f_min += [0.0] * k_shin  # a shin may carry nothing
                f_max += [p.shin_f_max_n] * k_shin
            rows = _frozen(np.array((mu_v, f_min, f_max), dtype=float))  # its rows: read-only views
            self._bounds = (idx, legs == [0, 1, 2, 3], rows[0], rows[1], rows[2])
        self._bounds_key = key
        return self._bounds

    @staticmethod
    def feedforward_torques(J_world: np.ndarray, grf: np.ndarray, gravity_joints: np.ndarray) -> np.ndarray:
        """tau_ff = g_j - J_i^T f_i per leg: J_world (4, 3, 3) [d foot_W / d q_leg], grf (4, 3), g_j (12,)."""
        return gravity_joints - np.matmul(np.asarray(grf)[:, None, :], J_world).reshape(12)  # f_i^T J_i


def _frozen(a: np.ndarray) -> np.ndarray:
    """``a`` made read-only (cached arrays must not be changed by whoever receives them)."""
    a.flags.writeable = False
    return a


def _pd3(
    kp: list[float],
    x_des: list[float],
    x: list[float],
    kd: list[float],
    v_des: list[float],
    v: list[float],
    scale: float,
    ff: list[float],
) -> list[float]:
    """``Kp (x_des - x) + Kd (v_des - v) + scale ff`` per component of 3-vectors (lists)."""
    return [
        kp[0] * (x_des[0] - x[0]) + kd[0] * (v_des[0] - v[0]) + scale * ff[0],
        kp[1] * (x_des[1] - x[1]) + kd[1] * (v_des[1] - v[1]) + scale * ff[1],
        kp[2] * (x_des[2] - x[2]) + kd[2] * (v_des[2] - v[2]) + scale * ff[2],
    ]


def _nan_min(a: float, b: float) -> float:
    """``min(a, b)`` that returns NaN when either is NaN (as ``np.minimum``)."""
    return a if a <= b or a != a else b
