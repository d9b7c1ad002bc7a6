"""The simulated perception system: a height map scanned from the MuJoCo world by ray casts, then degraded
and delayed, delivered to the controller as ``Sensors.height_map``.

Scanning (:class:`HeightMapScanner`): a square grid of ``resolution_m`` cells, ``size_m`` on a side, re-centred
on the robot's base at every scan (the centre snapped to the world lattice of cells, so successive scans share
their cells). Each cell's height is where a ray cast down through its centre meets the terrain first. The rays
are cast with ``mujoco.mj_multiRay`` (MuJoCo 3.x/4.x: many rays from one point, in C), from one point far above
the map (:data:`SOURCE_HEIGHT_M`), aimed at the cell centres: at that distance the rays are vertical to within
r / 10 km (a horizontal error under 0.5 mm for 2 m of height difference 2 m off centre), i.e. an orthographic
scan from above, a 2.5D elevation map. Only terrain geoms are seen (their geom groups,
:data:`~quadcrawl.sim.terrain.TERRAIN_GEOM_GROUP` and :data:`~quadcrawl.sim.terrain.MOVABLE_TERRAIN_GEOM_GROUP`):
the robot's own legs, and anything attached to it, are not terrain.

The fixed terrain never moves: its heights are cached on the world lattice and cast once per cell, when the
cell first enters the map (a robot at 0.1 m/s uncovers a column of cells every 0.4 s). The movable stones and
bricks are cast again at every scan, where they lie then, but only at the cells under their bounding circles;
a cell's height is the higher of the two hits. So a kicked stone is mapped where it rolled at the next scan.

Degradation and latency (:mod:`quadcrawl.perception.degradation`): noise, drift, offset, dropout on each scan,
then the delay buffer. The registration drift advances at each touchdown of a foot, counted from the world's
true contacts (:class:`TouchdownCounter`: a foot's contact force rising above a threshold after it had been
unloaded), not from the controller's touchdown events: the drift models a physical process of the robot
(slippage and impacts at foot strikes), the same whatever the controller believes, and a blind and a vision run
of the same scenario and seed drift alike as long as their feet do.
"""

from __future__ import annotations

import time

import mujoco
import numpy as np

from quadcrawl.perception.degradation import DegradationParams, MapDegradation, MapDelay
from quadcrawl.perception.heightmap import HeightMap, grid_origin
from quadcrawl.sim.terrain import MOVABLE_TERRAIN_GEOM_GROUP, TERRAIN_GEOM_GROUP

__all__ = ["RAY_FUNCTION", "SOURCE_HEIGHT_M", "HeightMapScanner", "PerceptionSim", "TouchdownCounter"]

SOURCE_HEIGHT_M = 1.0e4  # [m] the rays' common origin above the map centre: rays vertical to r / 1e4
RAY_FUNCTION = "mujoco.mj_multiRay"  # what casts the rays (one C call per batch)
TOUCHDOWN_ON_N = 50.0  # [N] a foot's contact force above this after being unloaded: a touchdown
TOUCHDOWN_OFF_N = 10.0  # [N] below this: the foot is unloaded (hysteresis against chatter)
_EPS_T = 1e-9  # [s]


def _group_mask(*groups: int) -> np.ndarray:
    mask = np.zeros(6, dtype=np.uint8)
    mask[list(groups)] = 1
    return mask


class HeightMapScanner:
    """Scans the terrain of ``model`` into :class:`HeightMap` values. ``scan_s`` [s] accumulates the time spent
    scanning and ``scans`` counts them; ``rays_cast`` counts the rays (fixed and movable)."""

    def __init__(self, model: mujoco.MjModel, resolution_m: float = 0.04, size_m: float = 3.0) -> None:
        self.model = model
        self.resolution = float(resolution_m)
        self.size_m = float(size_m)
        self._fixed_groups = _group_mask(TERRAIN_GEOM_GROUP)
        self._movable_groups = _group_mask(MOVABLE_TERRAIN_GEOM_GROUP)
        movable = np.flatnonzero(model.geom_group == MOVABLE_TERRAIN_GEOM_GROUP)
        self._movable_geoms = movable
        self._movable_rbound = model.geom_rbound[movable].copy()
        self.reset()

    def reset(self) -> None:
        """Forget the cached fixed terrain and the counters."""
        self._fixed: np.ndarray | None = None  # (n, n) fixed terrain heights of the last grid (NaN: none)
        self._fixed_ij: tuple[int, int] | None = None  # world lattice index of that grid's cell [0, 0]
        self.scan_s = 0.0
        self.scan_durations_s: list[float] = []  # [s] each scan's wall time
        self.scans = 0
        self.rays_cast = 0

    # -- rays ---------------------------------------------------------------------------------------------
    def _cast(self, data: mujoco.MjData, xy: np.ndarray, groups: np.ndarray, static: bool) -> np.ndarray:
        """Heights (k,) [m] where vertical rays down through ``xy`` (k, 2) first meet geoms of ``groups``
        (NaN: no hit). ``static``: whether geoms of the world body (fixed terrain) count."""
        k = len(xy)
        if k == 0:
            return np.zeros(0)
        centre = xy.mean(axis=0)
        pnt = np.array([centre[0], centre[1], SOURCE_HEIGHT_M])
        vec = np.empty((k, 3))
        vec[:, :2] = xy - centre
        vec[:, 2] = -SOURCE_HEIGHT_M  # aimed at (x, y, 0): the hit at height h lands within r h / 1e4 of (x, y)
        geomid = np.empty(k, dtype=np.int32)
        dist = np.empty(k)
        mujoco.mj_multiRay(
            self.model, data, pnt, vec.ravel(), groups, int(static), -1, geomid, dist, None, k, 2.0 * SOURCE_HEIGHT_M
        )
        self.rays_cast += k
        z = SOURCE_HEIGHT_M * (1.0 - dist)  # pnt_z + dist * vec_z (vec not normalised: dist in its units)
        z[geomid < 0] = np.nan
        return z

    def _fixed_heights(self, data: mujoco.MjData, ij0: tuple[int, int], n: int, xs: np.ndarray, ys: np.ndarray):
        """The fixed terrain's heights (n, n) on the grid whose cell [0, 0] is lattice cell ``ij0``: the cached
        ones where the last grid overlaps, cast for the rest."""
        out = np.full((n, n), np.nan)
        known = np.zeros((n, n), dtype=bool)
        if self._fixed is not None and self._fixed.shape == (n, n):
            di, dj = ij0[0] - self._fixed_ij[0], ij0[1] - self._fixed_ij[1]  # x shift, y shift in cells
            if abs(di) < n and abs(dj) < n:
                # new[iy, ix] = old[iy + dj, ix + di]
                ys_new = slice(max(0, -dj), min(n, n - dj))
                xs_new = slice(max(0, -di), min(n, n - di))
                ys_old = slice(max(0, dj), min(n, n + dj))
                xs_old = slice(max(0, di), min(n, n + di))
                out[ys_new, xs_new] = self._fixed[ys_old, xs_old]
                known[ys_new, xs_new] = True
        todo = np.flatnonzero(~known.ravel())
        if todo.size:
            iy, ix = np.divmod(todo, n)
            out.ravel()[todo] = self._cast(data, np.column_stack([xs[ix], ys[iy]]), self._fixed_groups, True)
        self._fixed, self._fixed_ij = out, ij0
        return out

    def _add_movable(self, data: mujoco.MjData, heights: np.ndarray, origin: np.ndarray) -> None:
        """Cast at the cells under the movable geoms' bounding circles; keep the higher hit per cell."""
        if not self._movable_geoms.size:
            return
        n = heights.shape[0]
        res = self.resolution
        centres = data.geom_xpos[self._movable_geoms, :2]
        lo = np.floor((centres - self._movable_rbound[:, None] - origin) / res + 0.5).astype(np.int64)
        hi = np.floor((centres + self._movable_rbound[:, None] - origin) / res + 0.5).astype(np.int64)
        lo = np.clip(lo, 0, n)
        hi = np.clip(hi + 1, 0, n)
        mask = np.zeros((n, n), dtype=bool)
        for (x0, y0), (x1, y1) in zip(lo.tolist(), hi.tolist(), strict=True):
            if x0 < x1 and y0 < y1:
                mask[y0:y1, x0:x1] = True
        cells = np.flatnonzero(mask.ravel())
        if not cells.size:
            return
        iy, ix = np.divmod(cells, n)
        xy = origin + res * np.column_stack([ix, iy])
        z = self._cast(data, xy, self._movable_groups, False)
        flat = heights.ravel()
        old = flat[cells]
        flat[cells] = np.where(np.isnan(old) | (z > old), np.where(np.isnan(z), old, z), old)

    # -- scans --------------------------------------------------------------------------------------------
    def scan(self, data: mujoco.MjData, centre_xy: np.ndarray, t: float) -> HeightMap:
        """The true height map around ``centre_xy`` (2,) [m] now (``data``'s geom poses), stamped ``t`` [s]."""
        t0 = time.perf_counter()
        res = self.resolution
        origin, n = grid_origin(centre_xy, self.size_m, res)
        ij0 = (int(round(origin[0] / res)), int(round(origin[1] / res)))
        origin = np.array(ij0, dtype=float) * res  # exactly on the lattice (the cache's cells)
        xs = origin[0] + res * np.arange(n)
        ys = origin[1] + res * np.arange(n)
        heights = self._fixed_heights(data, ij0, n, xs, ys).copy()
        self._add_movable(data, heights, origin)
        out = HeightMap(res, origin, heights, t)
        dt = time.perf_counter() - t0
        self.scan_s += dt
        self.scan_durations_s.append(dt)
        self.scans += 1
        return out


class TouchdownCounter:
    """Counts touchdowns from the true foot contact forces (4, 3) [N]: a foot whose force norm rises above
    :data:`TOUCHDOWN_ON_N` after having been below :data:`TOUCHDOWN_OFF_N`. Feet start loaded (the robot
    stands at the start): the first touchdown of a foot is after its first lift-off."""

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        self._loaded = [True] * 4
        self.count = 0

    def update(self, foot_force_in_world: np.ndarray) -> int:
        """New touchdowns in these forces."""
        new = 0
        for leg, (fx, fy, fz) in enumerate(np.asarray(foot_force_in_world).tolist()):
            f2 = fx * fx + fy * fy + fz * fz
            if self._loaded[leg]:
                if f2 < TOUCHDOWN_OFF_N * TOUCHDOWN_OFF_N:
                    self._loaded[leg] = False
            elif f2 > TOUCHDOWN_ON_N * TOUCHDOWN_ON_N:
                self._loaded[leg] = True
                new += 1
        self.count += new
        return new


class PerceptionSim:
    """The perception system of a scenario (its ``perception`` table): scans at ``rate_hz``, degrades and
    delays. Call :meth:`update` with the world's state at every full sensor reading; it returns the map the
    controller gets then (None before the first delivered scan). ``true_map`` is the last scan undegraded
    (for metrics and the video), ``delivered`` the last map returned. The map's cost: ``scan_durations_s``
    [s] each scan's wall time, degradation included, and ``cost_s`` [s] the wall time of every update (the
    touchdown counting and the delay buffer on the ticks between scans too)."""

    def __init__(self, model: mujoco.MjModel, perception, seed: np.random.SeedSequence | int = 0) -> None:
        p = perception
        self.rate_hz = float(p.rate_hz)
        self.scanner = HeightMapScanner(model, p.resolution_m, p.size_m)
        self.degradation = MapDegradation(
            DegradationParams(
                noise_std_m=p.noise_std_m,
                drift_m_per_step=p.drift_m_per_step,
                xy_drift_m_per_step=p.xy_drift_m_per_step,
                offset_m=p.offset_m,
                dropout=p.dropout,
                latency_s=p.latency_s,
            ),
            seed,
        )
        self.delay = MapDelay(p.latency_s)
        self.touchdowns = TouchdownCounter()
        self.reset()

    def reset(self) -> None:
        self.scanner.reset()
        self.degradation.reset()
        self.delay.reset()
        self.touchdowns.reset()
        self._next_scan_t = 0.0
        self.true_map: HeightMap | None = None
        self.delivered: HeightMap | None = None
        self.cost_s = 0.0
        self.scan_durations_s: list[float] = []

    def update(
        self, data: mujoco.MjData, t: float, base_xy: np.ndarray, foot_force_in_world: np.ndarray
    ) -> HeightMap | None:
        """The map delivered at time ``t`` [s]; scans when a scan is due (every 1 / rate_hz)."""
        t0 = time.perf_counter()
        new = self.touchdowns.update(foot_force_in_world)
        if new:
            self.degradation.on_touchdown(new)
        if t >= self._next_scan_t - _EPS_T:
            self.true_map = self.scanner.scan(data, base_xy, t)
            self.delay.push(self.degradation.apply(self.true_map))
            k = int(np.floor((t + _EPS_T) * self.rate_hz)) + 1  # the next multiple of the period
            self._next_scan_t = k / self.rate_hz
            self.scan_durations_s.append(time.perf_counter() - t0)
        self.delivered = self.delay.latest(t)
        self.cost_s += time.perf_counter() - t0
        return self.delivered
