"""Vision-based stepping (Section IV-B, eqs. 14-15), as pure functions of a height map.

The heuristic foothold of Section IV-A (:func:`~quadcrawl.planning.stepping.blind_foothold`) realises the
user's velocity; vision then corrects it:

- eq. (14): the foothold's Z from the map, ``z_tg = H(E_xy x_tg)`` (X, Y unchanged); a map cell that is
  unknown (NaN) or outside the map leaves the blind foothold as it was (:func:`vision_foothold`);
- eq. (15): a swing frame per foot whose X axis points from the lift-off foot to the corrected foothold and
  whose Z axis is normal to that segment (:func:`swing_frame`), so the swing's apex is taken perpendicular
  to the actual step rather than to the terrain plane;
- the terrain normal n_r from the map (a plane fit over a few cells) tilts that frame about its X axis:
  its component along X is removed (the sagittal part: "maximizing clearance has more priority") and the
  rest, n_rp, is the new Z axis (:func:`project_terrain_normal`).

The map is never trusted blindly: the planner keeps the haptic touchdown and the searching motion, so a map
that is off by some centimetres only moves the point at which the foot is expected.

Map objects are duck-typed: anything with ``height(x, y) -> float`` (NaN when unknown) and
``normal(x, y, radius_m) -> (3,)`` (NaN when fewer than 3 valid cells), as
:class:`quadcrawl.perception.heightmap.HeightMap`.
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np

__all__ = ["HeightQuery", "map_height", "project_terrain_normal", "swing_frame", "vision_foothold"]


class HeightQuery(Protocol):
    """The part of a height map the planner queries (``quadcrawl.perception.heightmap.HeightMap``)."""

    def height(self, x: float, y: float) -> float: ...

    def heights_at(self, xy: np.ndarray) -> np.ndarray: ...

    def normal(self, x: float, y: float, radius_m: float = 0.08) -> np.ndarray: ...


def map_height(height_map: HeightQuery, x: float, y: float) -> float:
    """H(x, y) [m] of eq. (14): the map's height at (x, y), NaN where the cell is unknown or off the map."""
    z = float(height_map.height(float(x), float(y)))
    return z if math.isfinite(z) else math.nan


def vision_foothold(
    target_blind: np.ndarray, height_map: HeightQuery, foot_radius: float = 0.0
) -> tuple[np.ndarray, bool]:
    """Eq. (14): the heuristic foothold ``target_blind`` (3,) [m] (world) with its Z replaced by the map's
    height at its (X, Y) (plus ``foot_radius`` [m]: the planner places the foot's centre, the map is the
    surface it stands on). Returns (foothold (3,), whether the map was used); where the map has no height
    there (a NaN cell, off the map) the blind foothold is returned unchanged (the blind rule for that
    foothold)."""
    tg = np.array(target_blind, dtype=float)
    z = map_height(height_map, tg[0], tg[1])
    if math.isnan(z):
        return tg, False
    tg[2] = z + foot_radius  # eq. (14)
    return tg, True


def _unit(v: np.ndarray) -> np.ndarray | None:
    n = float(np.linalg.norm(v))
    return None if not math.isfinite(n) or n < 1e-9 else v / n


def swing_frame(foot: np.ndarray, target: np.ndarray, R_WB: np.ndarray) -> np.ndarray | None:
    """Eq. (15): R_WS (3, 3), columns the swing frame's axes in the world, for a swing from the lift-off
    ``foot`` (3,) [m] to the corrected foothold ``target`` (3,) [m]; ``R_WB`` the base orientation.

    Eq. (15) as printed: a_z = (x_tg - x_f) x (R_WB e_y), a_y = a_z x e_x, a_x = a_y x a_z. For a step in
    the base's sagittal plane (no component along the base's Y axis) this is X along the step and Z normal
    to it, in that plane. Ours, for any step: X is the step's direction itself (the text: "its X axis is
    aligned with the segment") and Z the component of the base's Z axis normal to the step: the same frame
    for a sagittal step, and still defined for a step with a sideways part, where the printed cross product
    shrinks and tips over (a sideways step up would put the apex behind the foot). Y = Z x X. None when
    the step is too short to give a direction.
    """
    d = np.asarray(target, dtype=float) - np.asarray(foot, dtype=float)
    x = _unit(d)
    if x is None:
        return None
    up = np.asarray(R_WB, dtype=float)[:, 2]
    z = _unit(up - float(up @ x) * x)
    if z is None:  # a step along the base's Z axis: eq. (15)'s cross product with the base Y instead
        z = _unit(np.cross(d, np.asarray(R_WB, dtype=float)[:, 1]))
        if z is None:
            return None
    if z[2] < 0.0:
        z = -z
    y = np.cross(z, x)
    return np.column_stack([x, y, z])


def project_terrain_normal(R_WS: np.ndarray, n_r: np.ndarray, min_cos: float = 0.5) -> np.ndarray:
    """The swing frame ``R_WS`` (3, 3) of eq. (15) tilted to the map's terrain normal ``n_r`` (3,)
    (Section IV-B, after eq. 15): n_rp = n_r - (a_x^T n_r) a_x becomes the Z axis, X stays (n_rp is normal
    to it), Y = Z x X. The sagittal component of n_r is removed: clearance along the step has priority.

    Unchanged where n_r is unknown (NaN), or where n_rp would tilt the frame's Z axis by more than
    acos(``min_cos``) (60 deg: n_r is then a riser's face or a map artefact, not a surface to step on).
    """
    n = np.asarray(n_r, dtype=float)
    if n.shape != (3,) or not np.all(np.isfinite(n)):
        return R_WS
    if n[2] < 0.0:
        n = -n
    x, z_old = R_WS[:, 0], R_WS[:, 2]
    z = _unit(n - float(n @ x) * x)
    if z is None or float(z @ z_old) < min_cos:
        return R_WS
    return np.column_stack([x, np.cross(z, x), z])
