"""Clearance optimisation (Section IV-C, eq. 16, Fig. 11): the swing's apex and step height from the map.

The map is sliced along the segment from the lift-off foot to the corrected foothold (eq. 14), N points:

1. s_k = x_tg k / N + x_f (1 - k / N), k = 1..N;
2. h_k = H(E_xy s_k);
3. delta_k = P+(h_k - e_z^T s_k) (how far the terrain rises above the segment; negatives set to zero);
4. delta_k_perp = || [0 0 delta_k]^T - ([0 0 delta_k] b) b ||, b the segment's unit direction: the asperity
   measured perpendicular to the segment (to the swing plane's X axis);
5. [s_DeltaL_z, k_max] = max_k delta_k_perp: the step height is the largest perpendicular asperity and the
   apex is put at k_max / N of the way.

Ours (the paper gives no numbers): a safety margin is added to the step height, which is floored at the
gait's nominal step height (an unmapped obstacle, a stone kicked since the scan, still finds the usual
clearance) and capped; the apex's place k_max / N is a share of the *distance*, and the swing's XY quintic
covers distance non-linearly in time, so the apex *time* ratio chi is the time at which the quintic has
covered that share (:func:`apex_time_ratio`), clipped to [chi_min, 1 - chi_min]. Unknown (NaN) map cells
count as no asperity; a slice with too few known cells leaves the blind step height.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from quadcrawl.planning.vision import HeightQuery

__all__ = [
    "Clearance",
    "apex_time_ratio",
    "clearance_profile",
    "optimise_clearance",
    "quintic_share",
    "swing_profile_share",
]


APEX_CANDIDATES = tuple(np.linspace(0.3, 0.7, 9))  # apex time ratios chi the clearance search tries (ours)


def quintic_share(tau: float) -> float:
    """The share of the way s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5 a rest-to-rest quintic has covered at
    the normalised time tau in [0, 1]."""
    return tau * tau * tau * (10.0 + tau * (-15.0 + 6.0 * tau))


def apex_time_ratio(distance_share: float, chi_min: float = 0.3) -> float:
    """The time ratio chi in [chi_min, 1 - chi_min] at which the swing's XY quintic has covered
    ``distance_share`` of the step (the inverse of :func:`quintic_share`, by bisection)."""
    target = min(max(float(distance_share), 0.0), 1.0)
    lo, hi = 0.0, 1.0
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if quintic_share(mid) < target:
            lo = mid
        else:
            hi = mid
    return min(max(0.5 * (lo + hi), chi_min), 1.0 - chi_min)


def clearance_profile(
    foot: np.ndarray, target: np.ndarray, height_map: HeightQuery, n: int, dilation_m: float = 0.0
) -> np.ndarray:
    """Steps 1-4 of eq. (16): delta_k_perp (n,) [m], k = 1..n, the terrain's rise above the segment from
    the lift-off ``foot`` (3,) to the ``target`` (3,) [m] (world), perpendicular to it; NaN where the map
    has no height. Ours, ``dilation_m`` > 0: h_k is the highest of the map at s_k and ``dilation_m`` before
    and after it along the step (a riser's face is met by the foot's front, and by a foot that lags its
    reference, before the reference itself reaches it)."""
    f = np.asarray(foot, dtype=float)
    g = np.asarray(target, dtype=float)
    k = np.arange(1, n + 1, dtype=float) / n
    s = g[None, :] * k[:, None] + f[None, :] * (1.0 - k[:, None])  # step 1
    h = np.asarray(height_map.heights_at(s[:, :2]), dtype=float)  # step 2
    d = g - f
    d_xy = float(np.hypot(d[0], d[1]))
    if dilation_m > 0.0 and d_xy > 1e-9:
        u = d[:2] / d_xy
        for sign in (-1.0, 1.0):
            other = np.asarray(height_map.heights_at(s[:, :2] + sign * dilation_m * u[None, :]), dtype=float)
            h = np.where(np.isnan(other), h, np.fmax(h, other))
    delta = np.maximum(h - s[:, 2], 0.0)  # step 3 (NaN stays NaN)
    length = float(np.linalg.norm(d))
    b_z = d[2] / length if length > 1e-12 else 0.0
    # step 4: || delta e_z - (delta b_z) b || = delta sqrt(1 - b_z^2) for a unit b
    return delta * math.sqrt(max(1.0 - b_z * b_z, 0.0))


@dataclass(frozen=True)
class Clearance:
    """The outcome of eq. (16): ``asperity_m`` the largest delta_k_perp [m] (0 on a clear segment), ``k_max``
    its index (1..N; 0 when nothing rises above the segment), ``step_height_m`` [m] the swing apex (with the
    margin, floor and cap), ``apex_ratio`` chi (time), ``valid`` whether the map gave enough of the slice."""

    asperity_m: float
    k_max: int
    step_height_m: float
    apex_ratio: float
    valid: bool


def optimise_clearance(
    foot: np.ndarray,
    target: np.ndarray,
    height_map: HeightQuery,
    n: int,
    margin_m: float,
    step_height_min_m: float,
    step_height_max_m: float,
    apex_ratio_default: float,
    min_known: float = 0.5,
    min_asperity_m: float = 0.01,
    dilation_m: float = 0.0,
) -> Clearance:
    """Step 5 of eq. (16) and the swing's apex: the step height max_k delta_k_perp + ``margin_m``, within
    [``step_height_min_m``, ``step_height_max_m``], and the apex at k_max / N of the way (``apex_ratio_default``
    where nothing rises more than ``min_asperity_m`` above the segment: a map's own roughness, a scan's noise,
    moves no apex). Fewer than ``min_known`` of the N cells known: not ``valid``, the nominal height and apex."""
    delta = clearance_profile(foot, target, height_map, n, dilation_m)
    known = np.isfinite(delta)
    if known.sum() < min_known * n:
        return Clearance(0.0, 0, step_height_min_m, apex_ratio_default, False)
    filled = np.where(known, delta, 0.0)
    i = int(np.argmax(filled))
    asperity = float(filled[i])
    if asperity <= min_asperity_m:
        return Clearance(asperity, 0, step_height_min_m, apex_ratio_default, True)
    k_max = i + 1
    chi_eq16 = apex_time_ratio(k_max / n)
    # Eq. (16)'s step height is the largest asperity; with the apex at its place the swing passes it by the
    # margin. Ours: where chi was clipped, or another asperity lies where the swing's profile is already lower
    # (a share g_k < 1 of the apex), the height is raised until the profile passes every asperity by the margin
    # scaled by g_k (the full margin under the apex, less towards the footholds, which the feet touch):
    # height(chi) = max_k delta_k_perp / g_k(chi) + margin, which is eq. (16)'s max_k delta_k_perp + margin where
    # the largest asperity binds. Samples where the profile is under a tenth of the apex are the footholds' own.
    # The apex goes where that height is least: eq. (16)'s place whenever the largest asperity binds (no other
    # place can do better than it), elsewhere a place among APEX_CANDIDATES. A brick just past the apex of a
    # descent asked 0.22 m (the cap) at eq. (16)'s place and 0.13 m with the apex moved over it (template-vision).
    taus = np.array([apex_time_ratio((k + 1) / n, chi_min=0.0) for k in range(n)])
    rising = filled > 0.0

    def needed(chi: float) -> float:
        g = np.array([swing_profile_share(tau, chi) for tau in taus[rising]])
        ok = g >= 0.1
        if not ok.any():
            return asperity + margin_m
        return max(asperity, float(np.max(filled[rising][ok] / g[ok]))) + margin_m

    chi, height = chi_eq16, needed(chi_eq16)
    for cand in APEX_CANDIDATES:
        h = needed(cand)
        if h < height - 1e-3:  # a millimetre's gain does not move the apex from eq. (16)'s place
            chi, height = cand, h
    height = min(max(height, step_height_min_m), step_height_max_m)
    return Clearance(asperity, k_max, height, chi, True)


def swing_profile_share(tau: float, chi: float) -> float:
    """The share of the apex height the swing's Z profile (two rest-to-rest quintics through the apex at chi,
    :func:`~quadcrawl.mathx.quintic.swing_z_two_pieces`, ending at the segment) has at the normalised time tau."""
    if tau <= chi:
        return quintic_share(tau / chi)
    return 1.0 - quintic_share((tau - chi) / (1.0 - chi))
