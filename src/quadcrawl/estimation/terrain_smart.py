"""Smart terrain estimation: correction of the terrain plane on rough terrain (Section VI-C/D, Appendix A).

When the stance feet are not coplanar (one foot on a pallet), the plain vertical fit (eqs. 24-26) tilts the
terrain plane towards the outlier foot and the crawl would follow it with an "up and down" trunk motion. The
correction of Section VI-C replaces the fitted normal by a weighted geodesic average of the normals of the
support triangles (eq. 29), weighting each by its angular closeness to the previous estimate n_t_old
(eqs. 30-31), so the triangles that agree with the previous plane dominate and the outlier foot is discounted.

All vectors are in the world frame W; positions in [m].
"""

from __future__ import annotations

import numpy as np

from quadcrawl.config import SmartTerrainParams
from quadcrawl.errors import ConfigError
from quadcrawl.estimation.terrain_plane import PlaneFit, make_plane, vertical_fit

__all__ = [
    "SmartTerrainEstimator",
    "SmartTerrainParams",
    "ccw_order",
    "edge_pair_normals",
    "geodesic_average",
    "weight_function",
]

_E_Z = np.array([0.0, 0.0, 1.0])
_DEGENERATE_NORM = 1e-12  # [m^2] |l_i x l_j| below which two edges are parallel (three feet aligned)
_ANTIPODAL_EPS = 1e-9  # [rad] distance from pi below which two unit vectors count as antipodal


# ----------------------------------------------------------------------------------------------------------
# Geodesic (spherical) weighted average, Appendix A
# ----------------------------------------------------------------------------------------------------------


def _any_perpendicular(u: np.ndarray) -> np.ndarray:
    """A deterministic unit vector perpendicular to the unit vector u (3,)."""
    axis = np.zeros(3)
    axis[int(np.argmin(np.abs(u)))] = 1.0  # the basis axis least aligned with u
    v = np.cross(u, axis)
    return v / np.linalg.norm(v)


def _log_map(mu: np.ndarray, n: np.ndarray) -> np.ndarray:
    """Tangent vector (3,) at mu of length angle(mu, n) pointing along the geodesic from mu to n.

    For n antipodal to mu the geodesic is not unique; the deterministic direction _any_perpendicular(mu)
    is used (length pi).
    """
    c = float(np.clip(mu @ n, -1.0, 1.0))
    theta = float(np.arccos(c))
    if theta < 1e-15:
        return np.zeros(3)
    if np.pi - theta < _ANTIPODAL_EPS:
        return np.pi * _any_perpendicular(mu)
    v = n - c * mu
    return theta * v / np.linalg.norm(v)


def _exp_map(mu: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Point (3,) reached from mu along the tangent vector v (3,) after the arc length ||v||."""
    t = float(np.linalg.norm(v))
    if t < 1e-15:
        return mu.copy()
    out = np.cos(t) * mu + np.sin(t) * (v / t)
    return out / np.linalg.norm(out)


def _slerp(a: np.ndarray, b: np.ndarray, fraction: float) -> np.ndarray:
    """Point at the given fraction of the geodesic from a to b (unit vectors (3,))."""
    return _exp_map(a, fraction * _log_map(a, b))


def geodesic_average(
    vectors: np.ndarray,
    weights: np.ndarray,
    tol: float = 1e-10,
    max_iter: int = 50,
) -> np.ndarray:
    """Weighted geodesic (Karcher/Frechet) mean (3,) of unit vectors (k, 3) on the sphere (Appendix A).

    The initial estimate is the paper's Algorithm 1: starting from the first vector, each next vector n_k is
    merged by moving along the geodesic from the running average towards n_k by the fraction
    w_k / sum_{p<=k} w_p (the "rotate n_k towards n_bar by the scaled angle" of line 6). For two vectors this
    is already the exact weighted mean (the slerp point at fraction w_2 / (w_1 + w_2)); for more, Algorithm 1
    depends on the order of the inputs, so the estimate is then refined by the fixed-point iteration of the
    Karcher mean: log-map the vectors into the tangent plane at the current mean, take the weighted average
    of the tangent vectors, exp-map it back, until the update's length [rad] is below tol (at most max_iter
    iterations). The result is the minimiser of sum_i w_i angle(mu, n_i)^2, independent of input order.

    vectors are normalised before use; weights (k,) must be finite and >= 0 with a positive sum (zero
    weights are allowed and ignore their vector). Raises ValueError otherwise.

    Antipodal inputs: the mean of vectors that are (within 1e-9 rad) antipodal to the current estimate is not
    unique; the log map then uses a fixed, deterministic direction perpendicular to the estimate, so the
    result is always a finite unit vector (for two antipodal vectors with equal weights: a unit vector
    perpendicular to both). The Karcher mean is unique only for inputs inside an open hemisphere; the
    support-triangle normals of the terrain estimator always are (all have n_z > 0).
    """
    V = np.asarray(vectors, dtype=float)
    w = np.asarray(weights, dtype=float)
    if V.ndim != 2 or V.shape[1] != 3 or len(V) == 0:
        raise ValueError(f"geodesic_average.vectors: shape {V.shape} must be (k, 3) with k >= 1")
    if w.shape != (len(V),):
        raise ValueError(f"geodesic_average.weights: shape {w.shape} must be ({len(V)},)")
    if not np.all(np.isfinite(V)) or not np.all(np.isfinite(w)):
        raise ValueError("geodesic_average: vectors and weights must be finite")
    if np.any(w < 0.0):
        raise ValueError(f"geodesic_average.weights: {w.tolist()} must all be >= 0")
    total = float(w.sum())
    if total <= 0.0:
        raise ValueError(f"geodesic_average.weights: {w.tolist()} must have a positive sum")
    norms = np.linalg.norm(V, axis=1)
    if np.any(norms < 1e-12):
        raise ValueError("geodesic_average.vectors: every vector must be non-zero")
    V = V / norms[:, None]

    # Algorithm 1 (incremental slerp) as the initial estimate
    mu: np.ndarray | None = None
    acc = 0.0
    for n_k, w_k in zip(V, w, strict=True):
        if w_k <= 0.0:
            continue
        if mu is None:
            mu, acc = n_k.copy(), float(w_k)
            continue
        acc += float(w_k)
        mu = _slerp(mu, n_k, float(w_k) / acc)
    assert mu is not None  # total > 0

    # Karcher-mean refinement (fixed-point iteration in the tangent plane)
    for _ in range(max_iter):
        step = sum(w_k * _log_map(mu, n_k) for n_k, w_k in zip(V, w, strict=True) if w_k > 0.0) / total
        mu = _exp_map(mu, step)
        if np.linalg.norm(step) < tol:
            break
    return mu


# ----------------------------------------------------------------------------------------------------------
# Weights (eqs. 30-31) and support-triangle normals (eq. 29)
# ----------------------------------------------------------------------------------------------------------


def weight_function(cos_alpha: np.ndarray | float, s: float, p: int = 2) -> np.ndarray | float:
    """W(x) = 1 / (1 + s |x - 1|^p) of eq. (31), for x = cos(alpha) in [-1, 1] and s >= 0.

    The paper writes (x - 1)^p; with its p = 2 that equals |x - 1|^p. For odd p, (x - 1)^p would be
    negative for x < 1 and W could leave (0, 1] (or divide by zero), so |x - 1|^p is used for every p:
    W is then in (0, 1], W(1) = 1, and W is non-decreasing in x on [-1, 1] (strictly for s > 0).
    Returns an array of the shape of cos_alpha (a float for a scalar input).
    """
    if not np.isfinite(s) or s < 0.0:
        raise ValueError(f"weight_function.s: {s} must be finite and >= 0")
    if p <= 0:
        raise ValueError(f"weight_function.p: {p} must be > 0")
    x = np.asarray(cos_alpha, dtype=float)
    W = 1.0 / (1.0 + s * np.abs(x - 1.0) ** p)  # eq. (31)
    return float(W) if W.ndim == 0 else W


def ccw_order(feet_pos_in_world: np.ndarray) -> np.ndarray:
    """Indices (n,) sorting the feet (n, 3) counter-clockwise in the XY plane about their XY centroid.

    The sequence starts at the foot of smallest polar angle in (-pi, pi], so it does not depend on the order
    in which the feet are given.
    """
    P = np.asarray(feet_pos_in_world, dtype=float)
    if P.ndim != 2 or P.shape[1] != 3:
        raise ValueError(f"feet: shape {P.shape} must be (n, 3)")
    d = P[:, :2] - P[:, :2].mean(axis=0)
    angles = np.arctan2(d[:, 1], d[:, 0])
    return np.lexsort((np.hypot(d[:, 0], d[:, 1]), angles))  # ties (unlikely) broken by distance


def _edge_pair_normals(P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit, upward normals (n, 3) of eq. (29) of the CCW-ordered feet P, and a validity mask (n,)."""
    n = len(P)
    edges = np.roll(P, -1, axis=0) - P  # l_i = p_{i+1} - p_i
    N = np.cross(edges, np.roll(edges, -1, axis=0))  # eq. (29): n_{i,i+1} = l_i x l_{i+1}
    norms = np.linalg.norm(N, axis=1)
    valid = norms > _DEGENERATE_NORM
    out = np.full((n, 3), np.nan)
    out[valid] = N[valid] / norms[valid, None]
    out[valid & (out[:, 2] < 0.0)] *= -1.0
    return out, valid


def edge_pair_normals(feet_pos_in_world: np.ndarray) -> np.ndarray:
    """Normals n_ij (n, 3) of the support triangles of the stance feet (n, 3) [m] (eq. 29).

    The feet are ordered counter-clockwise in the XY plane (ccw_order), the edges are l_i = p_{i+1} - p_i
    (cyclic), and n_{i,i+1} = l_i x l_{i+1} for each pair of consecutive edges, normalised and oriented up
    (n_z > 0). Row k is the normal of the triangle of the three consecutive feet (p_k, p_{k+1}, p_{k+2}) in
    CCW order. Four feet give the four support triangles; three feet give three copies of the triangle's
    normal. Raises ValueError for fewer than 3 feet or when two consecutive edges are parallel (three
    consecutive feet aligned), where the triangle has no normal.
    """
    P = np.asarray(feet_pos_in_world, dtype=float)
    if P.ndim != 2 or P.shape[1] != 3 or len(P) < 3:
        raise ValueError(f"edge_pair_normals.feet: shape {P.shape} must be (n, 3) with n >= 3")
    N, valid = _edge_pair_normals(P[ccw_order(P)])
    if not np.all(valid):
        raise ValueError(f"edge_pair_normals: consecutive edges {np.flatnonzero(~valid).tolist()} are parallel")
    return N


# ----------------------------------------------------------------------------------------------------------
# The estimator (Section VI-C)
# ----------------------------------------------------------------------------------------------------------


def _unit_up(normal: np.ndarray, what: str) -> np.ndarray:
    n = np.asarray(normal, dtype=float)
    norm = float(np.linalg.norm(n)) if n.shape == (3,) else 0.0
    if n.shape != (3,) or not np.isfinite(norm) or norm < 1e-12:
        raise ConfigError(f"{what}: {n.tolist()} must be a non-zero finite (3,) vector")
    n = n / norm
    return -n if n[2] < 0.0 else n


class SmartTerrainEstimator:
    """Terrain plane with the rough-terrain correction of Section VI-C, updated at each touchdown.

    State: the previous terrain normal n_t_old (3,) (initially +z or the normal given to reset()).
    update(feet) fits the vertical plane (eqs. 24-26); if its e_LS <= threshold the fit is returned,
    otherwise the normal is replaced by the geodesic average (Appendix A) of the support-triangle normals
    (eq. 29) weighted by W(n_t_old . n_ij) with s = gain * e_LS (eqs. 30-31), and the plane passes through
    the feet's mean. The returned normal becomes n_t_old.

    The plane's point. The correction of eqs. (29)-(31) changes only the normal; the offset stays the
    vertical fit's, whose plane passes through the feet's mean. With one foot on a pallet of height h (a
    rectangular stance) the corrected plane is thus level, h/4 above the other three feet: the CoM targets of
    eq. (2) keep one height wherever the CoM goes in the support triangles (no up-and-down, Section VI-C),
    after a one-off rise of h/4, which the plain fit makes as well (on average the feet did rise). A plane
    through the weighted centroids of the support triangles (i.e. through the three flat feet) would save
    that rise, but it is no part of the paper's correction and bends the pallet leg by the whole h; in the
    pallet crossing it did not reduce the up-and-down. Note that the plane does not pass through a raised
    foot: a blind foothold placed *on* the plane (rather than a step along it from the lift-off foot, eq. 13)
    lies 3h/4 under the pallet's top and drives the foot into the pallet at every step there, a jolt of the
    trunk that the correction cannot remove (the planner's business, not the estimator's).
    """

    def __init__(self, params: SmartTerrainParams | None = None, normal: np.ndarray | None = None) -> None:
        self.params = params if params is not None else SmartTerrainParams()
        self._n_old = _E_Z.copy()
        self.last_weights: np.ndarray | None = None  # w_k of the last corrected update (diagnostics)
        self.reset(normal)

    @property
    def normal(self) -> np.ndarray:
        """The current (previous-touchdown) terrain normal n_t_old (3,), a copy."""
        return self._n_old.copy()

    def reset(self, normal: np.ndarray | None = None) -> None:
        """Forget the history: n_t_old = normal (normalised, oriented up), default +z."""
        self._n_old = _E_Z.copy() if normal is None else _unit_up(normal, "SmartTerrainEstimator.normal")
        self.last_weights = None

    def update(self, feet_pos_in_world: np.ndarray) -> PlaneFit:
        """Terrain plane (PlaneFit) through the stance feet (n, 3) [m], corrected when they are not coplanar.

        residual is the vertical fit's e_LS in both cases. If the feet do not determine a plane (fewer than
        3, or aligned in XY) the vertical fit's fallback, n_t_old, is returned with rank_ok False.
        """
        fit = vertical_fit(feet_pos_in_world, fallback_normal=self._n_old)  # eqs. (24)-(26)
        self.last_weights = None
        e_ls = fit.residual  # Section VI-C: e_LS = ||A x - b||_2
        if not fit.rank_ok or e_ls <= self.params.threshold:
            self._n_old = np.array(fit.normal, dtype=float)
            return fit
        P = np.asarray(feet_pos_in_world, dtype=float)
        normals, valid = _edge_pair_normals(P[ccw_order(P)])  # eq. (29)
        normals = normals[valid]
        if len(normals) == 0:  # every triple of consecutive feet aligned: nothing to correct with
            self._n_old = np.array(fit.normal, dtype=float)
            return fit
        cos_alpha = normals @ self._n_old  # eq. (30)
        s = self.params.gain * e_ls  # s proportional to e_LS (Section VI-D)
        w = np.asarray(weight_function(cos_alpha, s, self.params.p), dtype=float)  # eq. (31)
        n_t = geodesic_average(normals, w)  # Appendix A
        n_t = -n_t if n_t[2] < 0.0 else n_t
        self.last_weights = w
        self._n_old = n_t.copy()
        return make_plane(n_t, fit.point, e_ls, True)
