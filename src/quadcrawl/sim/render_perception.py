"""What the planner sees, drawn in the video: the height map's cells around the robot's feet (where it steps),
as small square tiles at the heights of the map the perception system delivered (degraded and delayed),
coloured by their error against the terrain as scanned now: green within 1 cm, through yellow, to red at 5 cm
or more; unknown (NaN) cells are not drawn. A user watching a stumble can tell a map error (red tiles off the
ground, or none) from a control error (green tiles on the ground, the foot elsewhere).

:func:`draw_height_map` adds the tiles to a ``mujoco.MjvScene`` after ``update_scene``; the video recorder calls
it for every frame (:mod:`quadcrawl.sim.render`). A world without a height map (blind) draws nothing.
"""

from __future__ import annotations

import mujoco
import numpy as np

__all__ = ["DRAW_RADIUS_M", "draw_height_map", "error_colours"]

# [m] cells drawn within this distance of a foot: about 700 tiles at 4 cm. Every tile is a geom, and geoms
# dominate a software-rendered frame: measured at 640x480 (llvmpipe), 105 ms without tiles, 240-310 ms with
# 1900 opaque tiles (1 m around the trunk), 460 ms with them semi-transparent.
DRAW_RADIUS_M = 0.3
TILE_FRACTION = 0.6  # tile side / cell side: the terrain shows between the tiles
TILE_THICKNESS_M = 0.004  # [m]
TILE_LIFT_M = 0.003  # [m] the tile's centre above the cell's height (visible over the terrain)
ERROR_GOOD_M = 0.01  # [m] green up to this error
ERROR_BAD_M = 0.05  # [m] red from this error on
TILE_ALPHA = 1.0  # opaque: transparent geoms cost the renderer about twice as much
_IDENTITY = np.eye(3).ravel()


def error_colours(error_m: np.ndarray) -> np.ndarray:
    """RGBA (N, 4) for map errors (N,) [m]: green at |e| <= 1 cm, yellow half-way, red at >= 5 cm; grey for
    NaN (no truth to compare with)."""
    e = np.abs(np.asarray(error_m, dtype=float))
    s = np.clip((e - ERROR_GOOD_M) / (ERROR_BAD_M - ERROR_GOOD_M), 0.0, 1.0)
    rgba = np.empty((len(e), 4))
    rgba[:, 0] = np.clip(2.0 * s, 0.0, 1.0)
    rgba[:, 1] = np.clip(2.0 * (1.0 - s), 0.0, 1.0) * 0.9
    rgba[:, 2] = 0.1
    rgba[:, 3] = TILE_ALPHA
    rgba[np.isnan(e)] = (0.6, 0.6, 0.6, TILE_ALPHA)
    return rgba


def draw_height_map(scene: mujoco.MjvScene, world, radius_m: float = DRAW_RADIUS_M) -> int:
    """Add the delivered map's cells within ``radius_m`` of a foot to ``scene`` as tiles (as many as the
    scene has room for); returns how many were added."""
    perception = getattr(world, "perception", None)
    if perception is None or perception.delivered is None:
        return 0
    hm = perception.delivered
    xs, ys = hm.cell_centres()
    X, Y = np.meshgrid(xs, ys)
    near = np.zeros(X.shape, dtype=bool)
    r2 = radius_m * radius_m
    for fx, fy, _ in world.feet_pos_in_world().tolist():
        near |= (X - fx) ** 2 + (Y - fy) ** 2 <= r2
    near &= np.isfinite(hm.heights)
    x, y, z = X[near], Y[near], hm.heights[near]
    truth = perception.true_map
    if truth is not None:
        err = z - truth.heights_at(np.column_stack([x, y]))
    else:
        err = np.full(z.shape, np.nan)
    rgba = error_colours(err).astype(np.float32)
    room = scene.maxgeom - scene.ngeom
    n = min(len(z), room)
    half = 0.5 * hm.resolution * TILE_FRACTION
    size = np.array([half, half, 0.5 * TILE_THICKNESS_M])
    k0 = scene.ngeom
    box = mujoco.mjtGeom.mjGEOM_BOX
    for i, (xi, yi, zi) in enumerate(zip(x[:n].tolist(), y[:n].tolist(), z[:n].tolist(), strict=True)):
        mujoco.mjv_initGeom(scene.geoms[k0 + i], box, size, np.array([xi, yi, zi + TILE_LIFT_M]), _IDENTITY, rgba[i])
    scene.ngeom = k0 + n
    return n
