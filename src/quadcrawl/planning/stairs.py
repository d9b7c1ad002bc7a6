"""Stair locomotion mode (Section VII-B), on top of vision-based stepping: the stair detector, the
resequencing of the gait, and conservative stepping, as pure functions of a height map.

- **Detection** (ours: the paper triggers the mode "by the user or by a dedicated stair detection algorithm"
  [46] and gives none): the map is sliced along the heading on a few parallel lines; each line's profile is
  cut into *level runs* (no jump between neighbouring samples, flat within a tolerance, longer than a
  shortest tread); two consecutive runs whose heights differ by a riser's height, with at most a riser's
  width between them, make a *riser*; a line shows stairs when it has at least two risers of the same sign,
  of similar heights (the treads between them are the level runs). Stairs are detected when most lines show
  them. A ramp has no level runs at different heights, stones no level runs as long as a tread, a single
  step one riser only.
- **Resequencing** (VII-B 1): "the *next* foot target is checked at each touchdown: if this is on a different
  height than the foot on the opposite side, we perform a rescheduling of the gait sequence". Read here
  (:func:`resequence_leg`): after the touchdown of a leg, the other leg of its pair (front or hind) swings
  next when it stands on a different height and its own next foothold is on the height of the leg that just
  landed: both front feet (or both hind feet) then stand on the same step.
- **Conservative stepping** (VII-B 2, :func:`conservative_foothold`): the terrain's flatness is checked along
  the direction of motion around the foothold, and a foothold near a step's edge is moved along the swing
  plane (along the step's horizontal direction) to the nearest place where it is flat for ``edge_margin_m``
  on both sides.
- **Clearance against the step's edge** (VII-B 3) is eq. (16) itself (:mod:`quadcrawl.planning.clearance`).
- **Room to lift over a riser** (ours, :func:`riser_lift_point`): the point a foot standing before a higher
  riser must reach to pass its nose, for the body motion before its swing to keep it within the leg's joints.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from quadcrawl.planning.vision import HeightQuery, map_height

__all__ = [
    "LevelRun",
    "Riser",
    "StairDetection",
    "conservative_foothold",
    "detect_stairs",
    "level_runs",
    "profile_risers",
    "resequence_leg",
    "riser_lift_point",
    "step_back_foothold",
]


@dataclass(frozen=True)
class LevelRun:
    """A level stretch of a profile: samples ``start``..``stop`` (exclusive), its mean ``height`` [m]."""

    start: int
    stop: int
    height: float


@dataclass(frozen=True)
class Riser:
    """A riser of a profile: at ``position_m`` [m] along the line (the middle of the gap between the two
    level runs), ``rise_m`` [m] (signed: > 0 up along the line)."""

    position_m: float
    rise_m: float


def level_runs(
    heights: np.ndarray, spacing_m: float, jump_m: float, flat_m: float, min_length_m: float
) -> list[LevelRun]:
    """The level runs of a profile ``heights`` (n,) [m] sampled every ``spacing_m`` [m]: maximal stretches of
    known samples with no step between neighbours larger than ``jump_m``, whose spread (max - min) stays
    within ``flat_m`` (a stretch that drifts more, a ramp, is cut where it leaves it), and at least
    ``min_length_m`` long."""
    h = np.asarray(heights, dtype=float)
    runs: list[LevelRun] = []
    start = 0
    n = h.size
    min_samples = max(int(math.ceil(min_length_m / spacing_m)), 2)
    while start < n:
        if not math.isfinite(h[start]):
            start += 1
            continue
        lo = hi = h[start]
        stop = start + 1
        while stop < n and math.isfinite(h[stop]) and abs(h[stop] - h[stop - 1]) <= jump_m:
            lo, hi = min(lo, h[stop]), max(hi, h[stop])
            if hi - lo > flat_m:
                break
            stop += 1
        if stop - start >= min_samples:
            runs.append(LevelRun(start, stop, float(np.mean(h[start:stop]))))
        start = stop
    return runs


def profile_risers(
    heights: np.ndarray,
    spacing_m: float,
    *,
    jump_m: float,
    flat_m: float,
    min_tread_m: float,
    min_rise_m: float,
    max_rise_m: float,
    max_riser_width_m: float,
) -> list[Riser]:
    """The risers of a profile ``heights`` (n,) [m] sampled every ``spacing_m`` [m] (see :func:`level_runs`):
    consecutive level runs at most ``max_riser_width_m`` apart whose heights differ by ``min_rise_m`` to
    ``max_rise_m``."""
    runs = level_runs(heights, spacing_m, jump_m, flat_m, min_tread_m)
    out = []
    for a, b in zip(runs, runs[1:], strict=False):
        gap = (b.start - (a.stop - 1)) * spacing_m
        rise = b.height - a.height
        if gap <= max_riser_width_m and min_rise_m <= abs(rise) <= max_rise_m:
            out.append(Riser(0.5 * ((a.stop - 1) + b.start) * spacing_m, rise))
    return out


def _is_flight(risers: list[Riser], rise_tol_m: float, max_tread_m: float) -> bool:
    """Whether ``risers`` hold two consecutive risers of the same sign and similar height, at most
    ``max_tread_m`` apart."""
    for a, b in zip(risers, risers[1:], strict=False):
        same_sign = a.rise_m * b.rise_m > 0.0
        if same_sign and abs(a.rise_m - b.rise_m) <= rise_tol_m and b.position_m - a.position_m <= max_tread_m:
            return True
    return False


@dataclass(frozen=True)
class StairDetection:
    """The detector's outcome: ``found``; ``lines`` how many of the slices showed a flight; ``risers`` those of
    the middle slice (positions from the slice's start [m], signed rises [m]); ``any_riser`` whether any
    slice showed a riser at all (the mode's hysteresis)."""

    found: bool
    lines: int
    risers: tuple[Riser, ...]
    any_riser: bool


def detect_stairs(
    height_map: HeightQuery,
    centre_xy: np.ndarray,
    heading_rad: float,
    *,
    behind_m: float = 0.6,
    ahead_m: float = 1.6,
    spacing_m: float = 0.02,
    lateral_m: tuple[float, ...] = (-0.15, 0.0, 0.15),
    jump_m: float = 0.03,
    flat_m: float = 0.03,
    min_tread_m: float = 0.2,
    max_tread_m: float = 1.0,
    min_rise_m: float = 0.06,
    max_rise_m: float = 0.25,
    max_riser_width_m: float = 0.12,
    rise_tol_m: float = 0.04,
    min_lines: int = 2,
) -> StairDetection:
    """Stairs around ``centre_xy`` (2,) [m] along the heading ``heading_rad``: the map sliced on lines parallel
    to the heading (``lateral_m`` [m] beside the centre) from ``behind_m`` behind to ``ahead_m`` ahead, every
    ``spacing_m``; a line shows a flight when it has two consecutive risers of the same sign, of heights
    within ``rise_tol_m`` of each other, at most ``max_tread_m`` apart (see :func:`profile_risers` for the
    rest); found when at least ``min_lines`` lines do."""
    c = np.asarray(centre_xy, dtype=float)
    u = np.array([math.cos(heading_rad), math.sin(heading_rad)])
    v = np.array([-u[1], u[0]])
    s = np.arange(-behind_m, ahead_m + 1e-9, spacing_m)
    lines = 0
    any_riser = False
    middle: tuple[Riser, ...] = ()
    for i, off in enumerate(lateral_m):
        pts = c[None, :] + s[:, None] * u[None, :] + off * v[None, :]
        h = np.asarray(height_map.heights_at(pts), dtype=float)
        risers = profile_risers(
            h,
            spacing_m,
            jump_m=jump_m,
            flat_m=flat_m,
            min_tread_m=min_tread_m,
            min_rise_m=min_rise_m,
            max_rise_m=max_rise_m,
            max_riser_width_m=max_riser_width_m,
        )
        any_riser = any_riser or bool(risers)
        if i == len(lateral_m) // 2:
            middle = tuple(Riser(r.position_m - behind_m, r.rise_m) for r in risers)
        if _is_flight(risers, rise_tol_m, max_tread_m):
            lines += 1
    return StairDetection(lines >= min_lines, lines, middle, any_riser)


def resequence_leg(
    leg: int, feet_z: np.ndarray, next_target_z: float, tol_m: float, sideways: bool = False
) -> int | None:
    """Gait resequencing (Section VII-B 1) at the touchdown of ``leg`` (quadcrawl's leg order LF, RF, LH, RH):
    the other leg of its pair across the direction of travel (LF <-> RF, LH <-> RH; ``sideways``, for travel to
    the left or right: LF <-> LH, RF <-> RH) if it must swing next, else None.

    ``feet_z`` (4,) [m] the feet's heights (``leg``'s at its touchdown), ``next_target_z`` [m] the height of the
    other leg's next foothold (from the map; NaN: unknown). The other leg swings next when it stands more than
    ``tol_m`` off ``leg``'s height and its next foothold is within ``tol_m`` of it: that swing brings the pair
    onto the same step (a foothold on yet another step, or an unknown one, changes nothing)."""
    other = leg ^ (2 if sideways else 1)
    z = np.asarray(feet_z, dtype=float)
    if not math.isfinite(next_target_z) or abs(z[other] - z[leg]) <= tol_m:
        return None
    return other if abs(next_target_z - z[leg]) <= tol_m else None


LEVEL_SLOPE_MAX = math.tan(math.radians(30.0))  # a plane steeper than this is no foothold's "level" (ours)


def _flat_at(
    height_map: HeightQuery, xy: np.ndarray, direction: np.ndarray, half_width_m: float, spacing_m: float, flat_m: float
) -> float:
    """The map's height at ``xy`` (2,) if the terrain is known and level within ``flat_m`` [m] for
    ``half_width_m`` [m] before and after it along ``direction`` (2,) (unit), else NaN.

    Level means planar along the direction (ours): the heights' spread about their least-squares line, whose
    slope is at most LEVEL_SLOPE_MAX. A tread is level as before; so is a ramp, on which a spread about the
    horizontal (2 tan(10 deg) x 10 cm = 3.5 cm on a 10 deg ramp with 10 cm margins) found no level foothold at all
    and left footholds next to bricks; an edge stays a jump the line cannot follow."""
    s = np.arange(-half_width_m, half_width_m + 1e-9, spacing_m)
    h = np.asarray(height_map.heights_at(xy[None, :] + s[:, None] * direction[None, :]), dtype=float)
    if not np.all(np.isfinite(h)):
        return math.nan
    sc = s - s.mean()
    slope = float(sc @ (h - h.mean()) / (sc @ sc)) if len(s) > 1 else 0.0
    r = h - slope * sc
    if abs(slope) > LEVEL_SLOPE_MAX or float(r.max() - r.min()) > flat_m:
        return math.nan
    return map_height(height_map, xy[0], xy[1])


def _unit_xy(d: np.ndarray, tol: float) -> np.ndarray | None:
    """The horizontal unit vector (2,) along ``d`` (its xy), None when it is shorter than ``tol``."""
    d = np.asarray(d, dtype=float)[:2]
    length = float(np.hypot(d[0], d[1]))
    return None if length < tol else d / length


def conservative_foothold(
    foot: np.ndarray,
    target: np.ndarray,
    height_map: HeightQuery,
    *,
    edge_margin_m: float,
    max_shift_m: float,
    flat_m: float,
    spacing_m: float = 0.01,
) -> tuple[np.ndarray, float]:
    """Conservative stepping (Section VII-B 2): the foothold ``target`` (3,) [m] moved along the horizontal
    direction of the step from the lift-off ``foot`` (3,) [m] (the swing plane's trace) by the smallest shift
    (at most ``max_shift_m``, either way) that puts it where the map is level within ``flat_m`` for
    ``edge_margin_m`` on both sides along that direction; its Z from the map there (eq. 14).

    Returns (foothold (3,), shift [m] along the direction, > 0 forward); the target unchanged (shift 0) when
    it is already away from any edge, when the step has no horizontal direction, or when no shift finds level
    ground (the map is then no help: the blind or eq. 14 foothold stays)."""
    tg = np.array(target, dtype=float)
    u = _unit_xy(tg[:2] - np.asarray(foot, dtype=float)[:2], 1e-6)
    if u is None:
        return tg, 0.0
    steps = int(round(max_shift_m / spacing_m))
    for k in range(steps + 1):
        for shift in (k * spacing_m, -k * spacing_m) if k else (0.0,):
            xy = tg[:2] + shift * u
            z = _flat_at(height_map, xy, u, edge_margin_m, spacing_m, flat_m)
            if math.isfinite(z):
                if shift == 0.0:
                    return tg, 0.0
                return np.array([xy[0], xy[1], z]), shift
    return tg, 0.0


def step_back_foothold(
    foot: np.ndarray,
    direction: np.ndarray,
    height_map: HeightQuery,
    *,
    edge_margin_m: float,
    max_shift_m: float,
    flat_m: float,
    spacing_m: float = 0.01,
) -> np.ndarray | None:
    """Ours (the paper has none; README, stepping back on a descent): where a swing foot ``foot`` (3,) [m]
    that cannot get past the nose of the step it is leaving comes down instead: the nearest place *behind* it,
    along -``direction`` (2,) (the step's horizontal direction), at most ``max_shift_m`` back, level within
    ``flat_m`` for ``edge_margin_m`` on both sides (:func:`conservative_foothold`'s test, backwards only:
    forward lies the nose). Returns the place on the map's surface (3,) [m] (its z the map's height), or None
    when there is none (an unknown map there, no level ground within reach)."""
    u = _unit_xy(direction, 1e-9)
    if u is None:
        return None
    f = np.asarray(foot, dtype=float)[:2]
    for k in range(int(round(max_shift_m / spacing_m)) + 1):
        xy = f - k * spacing_m * u
        z = _flat_at(height_map, xy, u, edge_margin_m, spacing_m, flat_m)
        if math.isfinite(z):
            return np.array([xy[0], xy[1], z])
    return None


def riser_lift_point(
    foot: np.ndarray,
    direction: np.ndarray,
    height_map: HeightQuery,
    *,
    foot_radius_m: float,
    look_ahead_m: float,
    flat_m: float,
    margin_m: float,
    samples: int = 31,
) -> np.ndarray | None:
    """Ours (README, room to lift over a riser): the point (3,) [m] a foot ``foot`` (3,) [m] (its centre) standing
    before a higher riser must reach to pass that riser's nose: ``foot_radius_m`` short of the riser along the
    horizontal ``direction`` (2,) and ``margin_m`` above the nose with its lowest point. The riser is the first
    place within ``look_ahead_m`` along ``direction`` where the map stands more than ``flat_m`` above the foot's
    lowest point, its nose the highest known height within ``foot_radius_m`` beyond it (``samples`` points of the
    map's slice). None when there is none (level or falling ground ahead, an unknown map there)."""
    u = _unit_xy(direction, 1e-9)
    if u is None or look_ahead_m <= 0.0:
        return None
    f = np.asarray(foot, dtype=float)
    s = np.linspace(0.0, look_ahead_m, int(samples))
    xy = f[:2] + s[:, None] * u
    h = np.asarray(height_map.heights_at(xy), dtype=float)  # NaN where unknown
    ground = float(f[2]) - foot_radius_m
    above = h > ground + flat_m  # NaN (unknown) is never above
    if not bool(above.any()):
        return None
    i = int(np.argmax(above))
    nose_cells = (s >= s[i]) & (s <= s[i] + foot_radius_m)
    nose = float(np.nanmax(np.where(nose_cells, h, np.nan)))
    back = max(float(s[i]) - foot_radius_m, 0.0)  # the foot's centre one radius short of the riser's face
    p = f[:2] + back * u
    return np.array([p[0], p[1], nose + foot_radius_m + margin_m])
