"""Momentum-based disturbance observer (Section VIII, eqs. 32-36): the external wrench at the CoM.

The centroidal momentum h = [p_G, k_G] (linear momentum and angular momentum about the CoM, world axes) obeys

    h_dot = W_known + W_ext,   W_known = [m g + sum_i f_i ;  sum_i (x_fi - x_com) x f_i]        (32)

with f_i the ground reaction forces. The observer integrates the prediction from the known wrench and its own
estimate and reads the estimate off the discrepancy with the measured momentum (eqs. 33-34):

    h_hat(t) = h(0) + int_0^t (W_known + W_hat) dt,    W_hat = G (h - h_hat),   G = diag(G_lin, G_ang)

so that dW_hat/dt = G (W_ext - W_hat): a first-order filter of the true wrench with time constant 1/G per axis.

The spatial form (eqs. 35-36) writes the same balance in the trunk's axes at the CoM, where the rigid body's
I_bar v_dot + v x* I_bar v = W: the integrated prediction is that of I_bar v and the nonlinear term
v x* I_bar v = [omega x p_G ; omega x k_G] is compensated inside the integral (with I_bar v the measured
momentum h in trunk axes, which holds the legs' own motion as well; ``form = "spatial"``). Its estimate is a
first-order filter of the wrench *in trunk axes*: a wrench fixed in the world turns there while the trunk turns,
and the estimate lags it by about |omega| / G of its size (0.5 % at a crawl's 0.05 rad/s and G = 10; eq. (34)
filters in world axes and has no such lag). Otherwise, with equal gains on each axis, both forms give the same
estimate; with unequal gains the spatial form applies them along the trunk's axes, eq. (34) along the world's.

:class:`WrenchObserver` is the observer itself, on momenta and wrenches (no robot model: the synthetic
rigid-body tests drive it directly). :class:`DisturbanceObserver` feeds it from the controller's estimate at
each trunk tick: the measured momentum from Pinocchio's centroidal momentum (``computeCentroidalMomentum``,
A_G(q) v) at the measured configuration and twist, the known wrench from gravity and the estimated GRFs
(joint torques, or foot sensors where the robot has them).

Contact switches: the GRF of a leg enters W_known with a weight in [0, 1] that the caller gives (the
controller: see :func:`contact_weights`), never switched on or off at once, so the estimate has no jump at a
lift-off or a touchdown. A shin contact (Section V-D) is a contact force the joint torques cannot tell from the
foot's (three torques, two unknown forces): the torque-based foot force is then wrong by up to the shin's load
(measured on the 22 deg ramp: 190 N on a front foot whose shin touched the ramp), so while a shin touches, the
observer holds its estimate (:meth:`WrenchObserver.hold`) and resumes from it afterwards.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from quadcrawl.config import DisturbanceObserverParams
from quadcrawl.mathx.rotations import cross
from quadcrawl.robot.model import RobotModel

__all__ = ["DisturbanceObserver", "WrenchObserver", "contact_weights", "known_wrench"]


def known_wrench(
    mass: float,
    gravity: np.ndarray,
    com: np.ndarray,
    feet_pos: np.ndarray,
    grf: np.ndarray,
    weights: np.ndarray | None = None,
) -> np.ndarray:
    """W_known of eq. (32) (6,): [m g + sum w_i f_i ;  sum w_i (x_fi - x_com) x f_i] [N, N m], world axes.

    ``gravity`` (3,) [m/s^2], ``com`` (3,), ``feet_pos`` (n, 3) [m], ``grf`` (n, 3) [N] the forces on the
    feet, ``weights`` (n,) in [0, 1] per foot (None: all 1)."""
    # plain floats for the few feet (numpy's per-call cost dominates arrays this small); the sums run foot
    # after foot, as numpy's sum over the feet axis does
    forces = np.asarray(grf, dtype=float).tolist()
    if weights is not None:
        ws = np.asarray(weights, dtype=float).tolist()
        forces = [[w * x, w * y, w * z] for w, (x, y, z) in zip(ws, forces, strict=True)]
    cx, cy, cz = np.asarray(com, dtype=float).tolist()
    sfx = sfy = sfz = stx = sty = stz = 0.0
    for (px, py, pz), (fx, fy, fz) in zip(np.asarray(feet_pos, dtype=float).tolist(), forces, strict=True):
        rx, ry, rz = px - cx, py - cy, pz - cz
        sfx, sfy, sfz = sfx + fx, sfy + fy, sfz + fz
        stx, sty, stz = stx + (ry * fz - rz * fy), sty + (rz * fx - rx * fz), stz + (rx * fy - ry * fx)
    gx, gy, gz = np.asarray(gravity, dtype=float).tolist()
    return np.array([mass * gx + sfx, mass * gy + sfy, mass * gz + sfz, stx, sty, stz])


def contact_weights(grf: np.ndarray, swinging: np.ndarray, ramp_n: tuple[float, float]) -> np.ndarray:
    """Weights (4,) in [0, 1] of each leg's estimated GRF in W_known.

    A leg the planner has down (stance, load and unload phases alike) counts fully: its estimated force
    is a contact force, and the load / unload ramps bring it to zero and back smoothly. A swinging leg's
    torque-based "force" is mostly its own inertia (not a force on the robot); it counts only in proportion to
    its size, 0 below ``ramp_n[0]`` rising linearly to 1 at ``ramp_n[1]`` [N]: so a foot that touches down
    before the planner has noticed, or hits a riser (a force across the terrain normal), adds its force without
    a jump, and an airborne leg none."""
    lo, hi = ramp_n
    span = max(hi - lo, 1e-9)
    # Plain floats for the four legs. |f|^2 summed as (x^2 + z^2) + y^2, the order of numpy's einsum that this
    # replaces (the same weights, bit for bit); min/max keep a NaN force's NaN, as np.clip does.
    out = []
    forces = np.asarray(grf, dtype=float).tolist()
    for swings, (x, y, z) in zip(np.asarray(swinging, dtype=bool).tolist(), forces, strict=True):
        out.append(min(max((math.sqrt((x * x + z * z) + y * y) - lo) / span, 0.0), 1.0) if swings else 1.0)
    return np.array(out)


class WrenchObserver:
    """The observer of eqs. (33)-(34) (``form = "momentum"``) or (36) (``form = "spatial"``) on momenta.

    ``gain_lin``, ``gain_ang`` (3,) [1/s]: the diagonals of G_lin, G_ang. Call :meth:`update` once per tick with
    the measured momentum and the known wrench; :attr:`wrench` holds the estimate (6,) [N, N m], world axes.
    """

    def __init__(self, gain_lin, gain_ang, form: str = "momentum") -> None:
        if form not in ("momentum", "spatial"):
            raise ValueError(f"form must be 'momentum' or 'spatial', got {form!r}")
        self.gain = np.concatenate((np.broadcast_to(np.asarray(gain_lin, float), 3),
                                    np.broadcast_to(np.asarray(gain_ang, float), 3)))  # fmt: skip
        if not np.all(self.gain > 0.0):
            raise ValueError(f"gains must be > 0, got {self.gain.tolist()}")
        self.form = form
        self.reset()

    def reset(self) -> None:
        """Forget the prediction; the next :meth:`update` starts from the momentum it measures, estimate zero."""
        self.wrench = np.zeros(6)  # the estimate, world axes
        self._h_hat: np.ndarray | None = None  # the prediction (world axes, or trunk axes in the spatial form)
        self._w_hat = np.zeros(6)  # the estimate in the prediction's axes
        self._rate_prev: np.ndarray | None = None  # the known rate of the last tick, prediction's axes
        self._t: float | None = None
        self.held_ticks = 0  # ticks :meth:`hold` kept the estimate (diagnostic)

    def hold(self) -> np.ndarray:
        """Keep the estimate for this tick without integrating (the known wrench is not known now); the next
        :meth:`update` restarts the prediction where it continues the estimate without a jump."""
        self._rate_prev = None
        self.held_ticks += 1
        return self.wrench

    def update(
        self,
        t: float,
        h: np.ndarray,
        w_known: np.ndarray,
        R_WB: np.ndarray | None = None,
        omega: np.ndarray | None = None,
    ) -> np.ndarray:
        """The estimate (6,) [N, N m] (world axes, torque about the CoM) at time ``t`` [s] from the measured
        centroidal momentum ``h`` (6,) [kg m/s, kg m^2/s] and the known wrench ``w_known`` (6,) (world axes).

        The spatial form also needs the trunk orientation ``R_WB`` (3, 3) and angular velocity ``omega`` (3,)
        [rad/s] (world). The known rate is integrated by the trapezoid rule between ticks, the estimate held
        over the tick (eq. 33). Non-finite inputs hold the estimate; the prediction restarts where it continues
        the estimate without a jump."""
        spatial = self.form == "spatial"
        if spatial:
            if R_WB is None or omega is None:
                raise ValueError("the spatial form needs R_WB and omega")
            Rt = np.asarray(R_WB, dtype=float).T
            h_b = np.concatenate((Rt @ h[:3], Rt @ h[3:]))
            w_b = np.concatenate((Rt @ w_known[:3], Rt @ w_known[3:]))
            om_b = Rt @ np.asarray(omega, dtype=float)
            # eq. (36): d/dt (I v) = W_known + W_ext - v x* I v, the last term [w x p ; w x k] in trunk axes
            rate = w_b - np.concatenate((cross(om_b, h_b[:3]), cross(om_b, h_b[3:])))
            h_m = h_b
        else:
            rate = np.asarray(w_known, dtype=float)
            h_m = np.asarray(h, dtype=float)
        if not (np.isfinite(h_m).all() and np.isfinite(rate).all() and math.isfinite(t)):
            self._rate_prev = None  # restart the integration at the next good tick
            return self.wrench
        if self._h_hat is None or self._rate_prev is None or self._t is None or not t > self._t:
            # (re)start: the prediction that gives the current estimate at the measured momentum
            self._h_hat = h_m - self._w_hat / self.gain
        else:
            dt = t - self._t
            self._h_hat = self._h_hat + dt * (0.5 * (self._rate_prev + rate) + self._w_hat)  # eq. (33)
            self._w_hat = self.gain * (h_m - self._h_hat)  # eq. (34) / (36)
        self._rate_prev = rate
        self._t = t
        if spatial:
            R = Rt.T
            self.wrench = np.concatenate((R @ self._w_hat[:3], R @ self._w_hat[3:]))
        else:
            self.wrench = self._w_hat.copy()
        return self.wrench


class DisturbanceObserver:
    """The observer on the robot: measured centroidal momentum (Pinocchio) and known wrench from the GRFs.

    One instance per controller, updated at every trunk tick from what the sensors give (the measured
    configuration and twist, the estimated GRFs); its own ``pinocchio.Data``."""

    def __init__(self, robot: RobotModel, params: DisturbanceObserverParams) -> None:
        self.robot = robot
        self.params = params
        self.data = robot.model.createData()
        self.gravity = np.array(robot.model.gravity.linear)  # (3,) [m/s^2]
        self.core = WrenchObserver(params.gain_lin, params.gain_ang, params.form)
        self._q = robot.q_pin(np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]), np.zeros(12))
        self._v = np.zeros(robot.nv)

    def reset(self) -> None:
        """Forget the prediction (the next update starts again from zero)."""
        self.core.reset()

    @property
    def wrench(self) -> np.ndarray:
        """The last estimate (6,): force [N] and torque about the CoM [N m], world axes."""
        return self.core.wrench

    def momentum(self, base_quat_xyzw, joint_pos, base_linvel_in_base, base_angvel_in_base, joint_vel) -> np.ndarray:
        """The measured centroidal momentum h = A_G(q) v (6,): [m c_dot ; k_G] (world axes, about the CoM).

        The base is put at the origin: the momentum about the CoM does not depend on where the robot is."""
        rb, q, v = self.robot, self._q, self._v
        q[3:7] = base_quat_xyzw
        q[rb.q_sel] = joint_pos
        v[:3] = base_linvel_in_base
        v[3:6] = base_angvel_in_base
        v[rb.v_sel] = joint_vel
        return pin.computeCentroidalMomentum(rb.model, self.data, q, v).vector.copy()  # [linear ; angular]

    def update(
        self,
        t: float,
        h: np.ndarray,
        com: np.ndarray,
        feet_pos: np.ndarray,
        grf: np.ndarray,
        weights: np.ndarray | None,
        R_WB: np.ndarray,
        omega: np.ndarray,
    ) -> np.ndarray:
        """The estimate (6,) at time ``t`` [s] from the measured momentum ``h`` (:meth:`momentum`), the CoM
        (3,), the feet (4, 3) [m], their estimated GRFs (4, 3) [N] with ``weights`` (4,) (see
        :func:`contact_weights`), the trunk orientation (3, 3) and angular velocity (3,) (world)."""
        w_known = known_wrench(self.robot.mass, self.gravity, com, feet_pos, grf, weights)
        return self.core.update(t, h, w_known, R_WB, omega)

    def hold(self) -> np.ndarray:
        """The estimate kept for this tick (see :meth:`WrenchObserver.hold`)."""
        return self.core.hold()
