"""Terrain plane through the stance feet (Section VI-A/B, eqs. 24-28) and the terrain frame (Section II).

All vectors are in the world frame W. The terrain frame T has its Z axis along the plane normal n_t and
its X axis along the projection of the base X axis on the plane (Section II); its roll/pitch (eq. 26)
are the ZYX angles a trunk orientation needs for its Z axis to be n_t.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from quadcrawl.errors import ConfigError

__all__ = ["PlaneFit", "affine_fit", "make_plane", "terrain_frame", "terrain_roll_pitch", "vertical_fit"]

_E_Z = np.array([0.0, 0.0, 1.0])
RANK_RTOL = 1e-6  # singular-value ratio below which the feet count as aligned (rank deficient)


@dataclass(frozen=True)
class PlaneFit:
    """A fitted terrain plane {x : normal . (x - point) = 0}.

    normal (3,) unit, pointing up (n_z >= 0); point (3,) [m] on the plane (the feet's mean); roll, pitch
    [rad] the terrain angles phi_t, theta_t of eq. (26) (world heading, yaw 0); residual [m] the fit's
    error norm (e_LS for the vertical fit, orthogonal distances for the affine fit); rank_ok False when the
    feet did not determine a plane and the fallback normal was used.
    """

    normal: np.ndarray
    point: np.ndarray
    roll: float
    pitch: float
    residual: float
    rank_ok: bool

    def height_at(self, x: float, y: float) -> float:
        """z [m] of the plane at (x, y) [m]: the solution of normal . (p - point) = 0."""
        (nx, ny, nz), (px, py, pz) = self.normal.tolist(), self.point.tolist()
        return pz - (nx * (x - px) + ny * (y - py)) / nz

    def rise_along(self, dx: float, dy: float) -> float:
        """dz [m] of a step (dx, dy) [m] along the plane: the step stays in the plane (normal . d = 0)."""
        nx, ny, nz = self.normal.tolist()
        return -(nx * dx + ny * dy) / nz


def terrain_roll_pitch(normal: np.ndarray, yaw: float = 0.0) -> tuple[float, float]:
    """Terrain roll phi_t and pitch theta_t [rad] of a normal (3,) (eq. 26), ZYX convention.

    Eq. (26): theta_t = atan(n_x / n_z), phi_t = atan(-n_y sin(theta_t) / n_x); the second is written here
    in its equivalent form atan2(-n_y, sqrt(n_x^2 + n_z^2)), which has no 0/0 at n_x = 0. With these angles
    Rz(yaw) Ry(theta_t) Rx(phi_t) e_z = n. The paper uses world coordinates (yaw 0); for a non-zero yaw
    (ours) the normal is first expressed in the yawed (horizontal) frame.
    """
    n = np.asarray(normal, dtype=float)
    n = n / np.linalg.norm(n)
    c, s = np.cos(yaw), np.sin(yaw)
    nx, ny, nz = c * n[0] + s * n[1], -s * n[0] + c * n[1], n[2]
    pitch = float(np.arctan2(nx, nz))  # eq. (26) theta_t
    roll = float(np.arctan2(-ny, np.hypot(nx, nz)))  # eq. (26) phi_t
    return roll, pitch


def terrain_frame(normal: np.ndarray, base_x_in_world: np.ndarray) -> np.ndarray:
    """R_WT (3, 3), columns the terrain frame's axes in W (Section II).

    Z = n_t (normalised), X = the projection of the base X axis (3,) on the plane, Y = Z x X. If the base
    X axis is (nearly) normal to the plane, the world X axis, then the world Y axis, is projected instead.
    """
    z = np.asarray(normal, dtype=float)
    norm = np.linalg.norm(z)
    if not np.isfinite(norm) or norm < 1e-12:
        raise ConfigError(f"terrain_frame.normal: {z.tolist()} must be a non-zero finite vector")
    z = z / norm
    for candidate in (np.asarray(base_x_in_world, dtype=float), np.array([1.0, 0, 0]), np.array([0, 1.0, 0])):
        x = candidate - (candidate @ z) * z
        nx = np.linalg.norm(x)
        if nx > 1e-9:
            break
    x = x / nx
    y = np.cross(z, x)
    return np.column_stack([x, y, z])


def _unit_up(n: np.ndarray) -> np.ndarray:
    n = n / np.linalg.norm(n)
    return -n if n[2] < 0.0 else n


def _fallback(fallback_normal: np.ndarray | None) -> np.ndarray:
    if fallback_normal is None:
        return _E_Z.copy()
    n = np.asarray(fallback_normal, dtype=float)
    norm = np.linalg.norm(n)
    if n.shape != (3,) or not np.isfinite(norm) or norm < 1e-12:
        raise ConfigError(f"terrain_plane.fallback_normal: {n.tolist()} must be a non-zero finite (3,) vector")
    return _unit_up(n)


def _as_feet(feet: np.ndarray) -> np.ndarray:
    P = np.asarray(feet, dtype=float)
    if P.size == 0:
        return np.zeros((0, 3))
    if P.ndim != 2 or P.shape[1] != 3:
        raise ValueError(f"feet: shape {P.shape} must be (n, 3)")
    return P


def _full_rank(centred: np.ndarray, k: int, rank_rtol: float) -> bool:
    """True when the centred samples (n, m) have k singular values above rank_rtol * the largest."""
    if centred.shape[0] <= k:  # n points span at most n - 1 dimensions around their mean
        return False
    s = np.linalg.svd(centred, compute_uv=False)
    return bool(s[0] > 0.0 and s[k - 1] > rank_rtol * s[0])


def make_plane(normal: np.ndarray, point: np.ndarray, residual: float, rank_ok: bool) -> PlaneFit:
    """A :class:`PlaneFit` with read-only copies of the unit ``normal`` (3,) and ``point`` (3,) [m], its roll
    and pitch by eq. (26)."""
    normal = np.array(normal, dtype=float)
    point = np.array(point, dtype=float)
    normal.setflags(write=False)
    point.setflags(write=False)
    roll, pitch = terrain_roll_pitch(normal)
    return PlaneFit(normal, point, roll, pitch, float(residual), rank_ok)


def vertical_fit(
    feet_pos_in_world: np.ndarray,
    fallback_normal: np.ndarray | None = None,
    rank_rtol: float = RANK_RTOL,
) -> PlaneFit:
    """Plane minimising the vertical distances to the stance feet (n, 3) [m] (Section VI-A).

    The plane a x + b y + z + d = 0 (c = 1): x = [a b d] = A^# b with A = [x_i y_i 1], b = -z_i
    (eqs. 24-25), n_t = [a b 1] / ||[a b 1]|| and roll/pitch by eq. (26). residual is the paper's
    e_LS = ||A x - b||_2 (Section VI-C, the gate of the eq. 29 correction), computed with the pseudo-inverse
    in every case. The feet's mean lies on the fitted plane (the intercept column makes the residuals sum
    to zero) and is the returned point.

    When A is rank deficient (fewer than 3 feet, or feet aligned in the XY projection) the plane is not
    determined: the fallback normal (default e_z) through the feet's mean is returned with rank_ok False.
    With no feet at all the point is the origin.
    """
    P = _as_feet(feet_pos_in_world)
    point = P.mean(axis=0) if len(P) else np.zeros(3)
    if len(P) == 0:
        return make_plane(_fallback(fallback_normal), point, 0.0, False)
    A = np.column_stack([P[:, 0], P[:, 1], np.ones(len(P))])  # eq. (25)
    b = -P[:, 2]
    x = np.linalg.pinv(A) @ b  # eq. (24)
    e_ls = float(np.linalg.norm(A @ x - b))  # Section VI-C
    if not _full_rank(P[:, :2] - point[:2], 2, rank_rtol):
        return make_plane(_fallback(fallback_normal), point, e_ls, False)
    n = np.array([x[0], x[1], 1.0])
    return make_plane(n / np.linalg.norm(n), point, e_ls, True)  # eq. (26)


def affine_fit(
    feet_pos_in_world: np.ndarray,
    fallback_normal: np.ndarray | None = None,
    rank_rtol: float = RANK_RTOL,
) -> PlaneFit:
    """Plane minimising the orthogonal distances to the stance feet (n, 3) [m] (Section VI-B).

    R = the feet minus their mean x_bar (eq. 27); n_t = the eigenvector of R^T R with the smallest
    eigenvalue (eq. 28), obtained here as the last right-singular vector of R (same vector, better
    conditioned), oriented up; roll/pitch by eq. (26). residual is ||R n_t||_2, the norm of the orthogonal
    distances (zero when the feet are coplanar).

    When R^T R has rank < 2 (fewer than 3 feet, or the feet aligned in 3-D) the normal is not determined:
    the fallback normal (default e_z) through x_bar is returned with rank_ok False.
    """
    P = _as_feet(feet_pos_in_world)
    if len(P) == 0:
        return make_plane(_fallback(fallback_normal), np.zeros(3), 0.0, False)
    x_bar = P.mean(axis=0)  # eq. (27)
    R = P - x_bar
    if not _full_rank(R, 2, rank_rtol):
        n = _fallback(fallback_normal)
        return make_plane(n, x_bar, np.linalg.norm(R @ n), False)
    _, _, Vt = np.linalg.svd(R)
    n = _unit_up(Vt[-1])  # eq. (28)
    return make_plane(n, x_bar, np.linalg.norm(R @ n), True)
