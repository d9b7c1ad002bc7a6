"""ZMP shift of an external wrench (Section VIII-A, Fig. 17, eqs. 38-40).

In a static crawl the ZMP is the CoM's projection, unless an external wrench acts: then the moments about the
ZMP balance as

    (x_com - x_zmp) x (m g + f_ext) + tau_ext = 0        (tangential components; eq. 38)

(the GRFs' resultant passes through the ZMP by definition, footnote 27). With Delta = x_com - x_zmp, g the
gravity vector (0, 0, -g), F = m g + f_ext and h = x_com_z - x_zmp_z, the x and y components give (eq. 39)

    Delta_x = (f_ext_x h + tau_ext_y) / (f_ext_z - m g)
    Delta_y = (f_ext_y h - tau_ext_x) / (f_ext_z - m g)

(the paper prints f_ext_x - m g in both denominators: the vertical component is meant, F_z), and the body
motion's CoM target becomes x_tg + Delta (eq. 40): the *ZMP*, not the CoM's projection, then lands on the
target in the support triangle, at the margin d from its diagonal. tau_ext is about the CoM.

Ours: where the external force lifts the robot (f_ext_z >= m g) no ZMP exists and there is no shift; the shift
is clamped to a largest length so that a wrong estimate cannot throw the CoM out of the support. The wrench it
is computed from is the estimate low-passed with a time constant of about a body motion (:class:`ZmpShift`):
the target is set once for the whole body motion, so a push of a few tenths of a second must not lean the trunk
for the second after it has ended (measured: a 150 N sideways push of 0.3 s during a front swing left the CoM
outside the support polygon once the push had stopped), while a pull that lasts is followed.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["GRAVITY", "ZmpShift", "shifted_com_target", "zmp_from_com", "zmp_shift"]

GRAVITY = 9.81  # [m/s^2]


def zmp_shift(wrench: np.ndarray, mass: float, height: float, g: float = GRAVITY) -> np.ndarray:
    """Delta x_com (2,) [m] of eq. (39): the horizontal vector from the ZMP to the CoM under the external
    ``wrench`` (6,) [N, N m] (world axes, torque about the CoM), for a robot of ``mass`` [kg] whose CoM is
    ``height`` [m] above the ZMP. Zero where the vertical force does not press the robot down (f_z >= m g)."""
    fx, fy, fz, tx, ty, _ = (float(v) for v in np.asarray(wrench, dtype=float).reshape(6))
    den = fz - mass * g  # F_z = (m g + f_ext)_z
    if not den < 0.0 or not all(math.isfinite(v) for v in (fx, fy, tx, ty)):
        return np.zeros(2)
    return np.array([(fx * height + ty) / den, (fy * height - tx) / den])


def shifted_com_target(
    com_target: np.ndarray, wrench: np.ndarray | None, mass: float, zmp_z: float, max_shift_m: float
) -> np.ndarray:
    """Eq. (40): the CoM target (3,) [m] moved horizontally by the ZMP shift of ``wrench`` (None: unchanged),
    the ZMP on the ground at height ``zmp_z`` [m] under it; the shift's length at most ``max_shift_m`` [m]."""
    out = np.array(com_target, dtype=float)
    if wrench is None:
        return out
    delta = zmp_shift(wrench, mass, float(out[2]) - zmp_z)
    length = float(np.hypot(delta[0], delta[1]))
    if length > max_shift_m:
        delta *= max_shift_m / length
    out[:2] += delta
    return out


def zmp_from_com(com: np.ndarray, wrench: np.ndarray, mass: float, zmp_z: float) -> np.ndarray:
    """The static ZMP (3,) [m] of a CoM at ``com`` (3,) under ``wrench`` (6,): x_com - Delta on the ground at
    height ``zmp_z`` [m] (eq. 38 solved for x_zmp)."""
    c = np.asarray(com, dtype=float)
    d = zmp_shift(wrench, mass, float(c[2]) - zmp_z)
    return np.array([c[0] - d[0], c[1] - d[1], zmp_z])


class ZmpShift:
    """The ZMP shift of the crawl (eq. 40) from a low-passed estimate: :meth:`update` every trunk tick with the
    estimate, :meth:`target` at a body motion's start. ``filter_s`` [s]: the low-pass's time constant (0: the
    estimate itself); ``max_shift_m``: the clamp of :func:`shifted_com_target`."""

    def __init__(self, mass: float, filter_s: float, max_shift_m: float) -> None:
        self.mass, self.filter_s, self.max_shift_m = mass, filter_s, max_shift_m
        self.reset()

    def reset(self) -> None:
        """No estimate seen yet."""
        self.wrench: np.ndarray | None = None  # the low-passed estimate (6,)

    def update(self, dt: float, wrench: np.ndarray | None) -> None:
        """Follow the estimate ``wrench`` (6,) (None: none) over ``dt`` [s]; non-finite estimates are skipped."""
        if wrench is None or not np.all(np.isfinite(wrench)):
            return
        if self.wrench is None or self.filter_s <= 0.0:
            self.wrench = np.array(wrench, dtype=float)
        else:
            self.wrench += (1.0 - math.exp(-max(dt, 0.0) / self.filter_s)) * (np.asarray(wrench) - self.wrench)

    def target(self, com_target: np.ndarray, zmp_z: float) -> np.ndarray:
        """Eq. (40) with the low-passed wrench: the CoM target (3,) moved by its ZMP shift."""
        return shifted_com_target(com_target, self.wrench, self.mass, zmp_z, self.max_shift_m)
