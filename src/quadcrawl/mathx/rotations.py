"""Rotations: quaternions (x, y, z, w, Pinocchio's order), matrices, Euler angles, skew matrices."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

__all__ = [
    "cross",
    "matrix_to_rpy",
    "wrap_angle",
    "yaw_of",
    "quat_xyzw_to_rpy",
    "quat_xyzw_to_matrix",
    "rotation_error",
    "rpy_matrix_from_sincos",
    "rpy_to_matrix_zyx",
    "skew",
]


def quat_xyzw_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrix (3, 3) of a unit quaternion (x, y, z, w)."""
    x, y, z, w = np.asarray(q, dtype=float).tolist()  # Python floats: cheaper arithmetic than numpy scalars
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def rpy_to_matrix_zyx(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll) (3, 3) from roll, pitch, yaw [rad]."""
    roll, pitch, yaw = float(roll), float(pitch), float(yaw)
    return rpy_matrix_from_sincos(
        math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch), math.cos(yaw), math.sin(yaw)
    )


def rpy_matrix_from_sincos(cr: float, sr: float, cp: float, sp: float, cy: float, sy: float) -> np.ndarray:
    """:func:`rpy_to_matrix_zyx` from the cosines and sines of roll, pitch and yaw (for callers that have them)."""
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def matrix_to_rpy(R: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw [rad] (3,) with R = Rz(yaw) Ry(pitch) Rx(roll); pitch in [-pi/2, pi/2]."""
    (r00, _, _), (r10, _, _), (r20, r21, r22) = np.asarray(R, dtype=float).tolist()
    pitch = math.asin(min(max(-r20, -1.0), 1.0))
    return np.array([math.atan2(r21, r22), pitch, math.atan2(r10, r00)])


def wrap_angle(a: float) -> float:
    """``a`` [rad] wrapped to [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def yaw_of(R: np.ndarray) -> float:
    """[rad] the heading of a frame's x axis projected on the ground: ``matrix_to_rpy(R)[2]``, alone."""
    return math.atan2(float(R[1, 0]), float(R[0, 0]))


def quat_xyzw_to_rpy(q: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw [rad] (3,) of a unit quaternion (x, y, z, w): ``matrix_to_rpy(quat_xyzw_to_matrix(q))``
    with the same arithmetic on the five matrix entries it reads, without building the matrix."""
    x, y, z, w = np.asarray(q, dtype=float).tolist()
    r00 = 1 - 2 * (y * y + z * z)
    r10 = 2 * (x * y + z * w)
    r20 = 2 * (x * z - y * w)
    r21 = 2 * (y * z + x * w)
    r22 = 1 - 2 * (x * x + y * y)
    pitch = math.asin(min(max(-r20, -1.0), 1.0))
    return np.array([math.atan2(r21, r22), pitch, math.atan2(r10, r00)])


def skew(v: np.ndarray) -> np.ndarray:
    """Skew-symmetric matrix (3, 3) with skew(v) @ w == cross(v, w)."""
    x, y, z = np.asarray(v, dtype=float).tolist()
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def rotation_error(R_des: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Orientation error (3,) [rad] in the world frame: the rotation vector log(R_des R^T).

    Pinocchio's log3 is used: it stays accurate near a half turn, where the arccos of the trace does not.
    """
    return pin.log3(R_des @ R.T)


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product of 3-vectors or stacks (..., 3); much cheaper than ``np.cross`` for small arrays."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    if a.ndim == 1 and b.ndim == 1:  # the common case: plain scalars beat array operations here
        a0, a1, a2 = a.tolist()
        b0, b1, b2 = b.tolist()
        return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])
    if a.ndim == 1 and b.ndim == 2:  # one vector against a stack: rows of b @ skew(a)^T
        return b.dot(skew(a).T)
    if a.ndim == 2 and b.ndim == 1:  # a stack against one vector: rows of a @ skew(b)
        return a.dot(skew(b))
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    out[..., 0] = a1 * b2 - a2 * b1
    out[..., 1] = a2 * b0 - a0 * b2
    out[..., 2] = a0 * b1 - a1 * b0
    return out
