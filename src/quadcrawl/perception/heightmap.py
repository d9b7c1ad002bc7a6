"""The 2.5D height map the planner queries: H(x, y) of eq. (14), the terrain normal n_r (IV-B), slices (eq. 16).

A regular grid of square cells in the world's horizontal plane (the map is expressed in a fixed world frame,
footnote 13), one height per cell, NaN where the perception system has no measurement. Every query handles
NaN: a point in an unknown cell, or outside the grid, reads NaN; the normal is fitted over the valid cells
only and is a NaN vector when fewer than three (or only collinear ones) remain.

Cell ``[iy, ix]`` has its centre at ``origin + (ix, iy) * resolution``; a point belongs to the cell whose
centre is nearest (each cell covers ``resolution`` x ``resolution`` around its centre).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

__all__ = ["HeightMap", "grid_origin"]


def grid_origin(centre_xy: np.ndarray, size_m: float, resolution: float) -> tuple[np.ndarray, int]:
    """Origin (2,) [m] and cell count per side of a ``size_m`` square grid re-centred at ``centre_xy``.

    The centre snaps to the world lattice of cell size ``resolution`` so that the cells of successive scans
    coincide (a robot that moves by less than a cell sees the same cells, without resampling jitter): the cell
    centres lie on multiples of ``resolution``, and cell ``n // 2`` of each axis holds the snapped centre.
    """
    n = int(round(size_m / resolution))
    snapped = np.round(np.asarray(centre_xy, dtype=float)[:2] / resolution) * resolution
    return snapped - (n // 2) * resolution, n


@dataclass(frozen=True, eq=False)
class HeightMap:
    """One scan of the terrain's elevation (compared by identity: a map is one scan, its arrays read-only).

    Attributes:
        resolution: cell side [m].
        origin: (2,) world (x, y) [m] of cell [0, 0]'s centre.
        heights: (ny, nx) terrain height [m] per cell, world z; NaN = unknown. Read-only.
        t: scan time [s] (the time of the measurement, not of its delivery: a delayed map keeps its age).
    """

    resolution: float
    origin: np.ndarray
    heights: np.ndarray
    t: float = 0.0

    def __post_init__(self) -> None:
        if not (np.isfinite(self.resolution) and self.resolution > 0.0):
            raise ValueError(f"HeightMap.resolution: {self.resolution!r} must be a positive number [m]")
        origin = np.array(self.origin, dtype=float).reshape(2)
        heights = np.array(self.heights, dtype=float)
        if heights.ndim != 2:
            raise ValueError(f"HeightMap.heights: shape {heights.shape} must be (ny, nx)")
        origin.flags.writeable = False
        heights.flags.writeable = False
        object.__setattr__(self, "resolution", float(self.resolution))
        object.__setattr__(self, "origin", origin)
        object.__setattr__(self, "heights", heights)
        object.__setattr__(self, "t", float(self.t))

    # ---- construction -------------------------------------------------------------------------------------
    @classmethod
    def from_function(
        cls,
        height_fn: Callable[[np.ndarray, np.ndarray], np.ndarray],
        centre_xy: np.ndarray,
        size_m: float = 3.0,
        resolution: float = 0.04,
        t: float = 0.0,
    ) -> HeightMap:
        """A map sampled from ``height_fn(x, y)`` (vectorised over arrays) at the cell centres (for tests and
        synthetic worlds)."""
        origin, n = grid_origin(centre_xy, size_m, resolution)
        xs = origin[0] + resolution * np.arange(n)
        ys = origin[1] + resolution * np.arange(n)
        X, Y = np.meshgrid(xs, ys)  # (ny, nx)
        return cls(resolution, origin, np.asarray(height_fn(X, Y), dtype=float) * np.ones_like(X), t)

    def with_heights(self, heights: np.ndarray, t: float | None = None) -> HeightMap:
        """The same grid with other heights (and optionally another time)."""
        return HeightMap(self.resolution, self.origin, heights, self.t if t is None else t)

    def filled(self, flat_m: float, min_neighbours: int = 5) -> HeightMap:
        """The map with its isolated unknown cells filled (ours): a NaN cell with at least ``min_neighbours``
        of its 8 neighbours known, all within ``flat_m`` [m] of each other (level ground around it), takes
        their median. A cell by a riser (neighbours at two levels) or inside a larger gap stays unknown. The
        same map when nothing is filled."""
        h = self.heights
        missing = np.isnan(h)
        if not missing.any():
            return self
        ny, nx = h.shape
        pad = np.full((ny + 2, nx + 2), np.nan)
        pad[1:-1, 1:-1] = h
        iy, ix = np.nonzero(missing)
        nb = np.stack(
            [pad[iy + 1 + dy, ix + 1 + dx] for dy in (-1, 0, 1) for dx in (-1, 0, 1) if dy or dx], axis=1
        )  # (k, 8)
        known = np.isfinite(nb)
        count = known.sum(axis=1)
        ok = count >= min_neighbours
        if not ok.any():
            return self
        nb, iy, ix = nb[ok], iy[ok], ix[ok]
        level = (np.nanmax(nb, axis=1) - np.nanmin(nb, axis=1)) <= flat_m
        if not level.any():
            return self
        out = np.array(h)
        out[iy[level], ix[level]] = np.nanmedian(nb[level], axis=1)
        return self.with_heights(out)

    def median_filtered(self, radius_cells: int = 1) -> HeightMap:
        """The map with every cell the median of the known cells of its (2 r + 1) x (2 r + 1) neighbourhood, r =
        ``radius_cells`` (itself included; NaN where none is known). White noise of standard deviation sigma
        comes out at about 0.42 sigma with r = 1 (the median of 9) and 0.25 sigma with r = 2 (of 25), and a
        straight step's edge stays where it is (a cell beside it has most of its neighbourhood on its own
        level); a feature up to r cells wide is taken away."""
        r = int(radius_cells)
        h = self.heights
        if r <= 0:
            return self
        ny, nx = h.shape
        n = 2 * r + 1
        pad = np.full((ny + 2 * r, nx + 2 * r), np.nan)
        pad[r:-r, r:-r] = h
        stack = np.sort(np.stack([pad[dy : dy + ny, dx : dx + nx] for dy in range(n) for dx in range(n)]), axis=0)
        return self.with_heights(_sorted_median(stack))

    def median_at(self, xy: np.ndarray, radius_cells: int = 1) -> np.ndarray:
        """(N,) [m] at the points ``xy`` (N, 2): :meth:`median_filtered`'s value of their cells (NaN off the grid
        or where no cell of the neighbourhood is known), without filtering the whole map."""
        r = int(radius_cells)
        ix, iy, inside = self.cell_index(xy)
        out = np.full(ix.shape, np.nan)
        ny, nx = self.shape
        for k in np.nonzero(inside)[0]:
            block = self.heights[max(iy[k] - r, 0) : min(iy[k] + r + 1, ny), max(ix[k] - r, 0) : min(ix[k] + r + 1, nx)]
            known = block[np.isfinite(block)]
            if known.size:
                out[k] = float(np.median(known))
        return out

    # ---- geometry -----------------------------------------------------------------------------------------
    @property
    def shape(self) -> tuple[int, int]:
        """(ny, nx)."""
        return self.heights.shape  # type: ignore[return-value]

    def cell_centres(self) -> tuple[np.ndarray, np.ndarray]:
        """World x (nx,) and y (ny,) [m] of the cell centres."""
        ny, nx = self.shape
        return (
            self.origin[0] + self.resolution * np.arange(nx),
            self.origin[1] + self.resolution * np.arange(ny),
        )

    def cell_index(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(ix, iy, inside) for points ``xy`` (N, 2): the cell containing each point and whether it is on the grid."""
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        f = np.nan_to_num((xy - self.origin) / self.resolution, nan=-1.0, posinf=-1.0, neginf=-1.0)
        ix = np.floor(f[:, 0] + 0.5).astype(np.int64)
        iy = np.floor(f[:, 1] + 0.5).astype(np.int64)
        ny, nx = self.shape
        inside = (ix >= 0) & (ix < nx) & (iy >= 0) & (iy < ny) & np.all(np.isfinite(xy), axis=1)
        return ix, iy, inside

    # ---- queries ------------------------------------------------------------------------------------------
    def heights_at(self, xy: np.ndarray) -> np.ndarray:
        """Heights (N,) [m] of the cells containing the points ``xy`` (N, 2); NaN if unknown or off the grid."""
        ix, iy, inside = self.cell_index(xy)
        out = np.full(ix.shape, np.nan)
        out[inside] = self.heights[iy[inside], ix[inside]]
        return out

    def height(self, x: float, y: float) -> float:
        """H(x, y) of eq. (14) [m]: the height of the cell containing (x, y); NaN if unknown or off the grid."""
        return float(self.heights_at(np.array([[x, y]]))[0])

    def valid_fraction(self) -> float:
        """Fraction of the cells with a height."""
        return float(np.mean(np.isfinite(self.heights)))

    def normal(self, x: float, y: float, radius_m: float = 0.08) -> np.ndarray:
        """Unit normal n_r (3,) of the terrain at (x, y) (IV-B): the least-squares plane z = a x + b y + c over
        the valid cells whose centres lie within ``radius_m``, normal (-a, -b, 1) / |.| (pointing up).

        A NaN vector when fewer than three valid cells lie within the radius or they are collinear.
        """
        r = max(float(radius_m), 0.0)
        ix, iy, _ = self.cell_index(np.array([[x, y]]))
        k = int(np.ceil(r / self.resolution)) + 1
        ny, nx = self.shape
        x0, x1 = max(int(ix[0]) - k, 0), min(int(ix[0]) + k + 1, nx)
        y0, y1 = max(int(iy[0]) - k, 0), min(int(iy[0]) + k + 1, ny)
        nan = np.full(3, np.nan)
        if x0 >= x1 or y0 >= y1 or not (np.isfinite(x) and np.isfinite(y)):
            return nan
        xs, ys = self.cell_centres()
        X, Y = np.meshgrid(xs[x0:x1] - x, ys[y0:y1] - y)  # relative coordinates: a well-conditioned fit
        Z = self.heights[y0:y1, x0:x1]
        use = np.isfinite(Z) & (X * X + Y * Y <= r * r + 1e-12)
        if np.count_nonzero(use) < 3:
            return nan
        A = np.column_stack([X[use], Y[use], np.ones(np.count_nonzero(use))])
        coef, _, rank, _ = np.linalg.lstsq(A, Z[use], rcond=None)
        if rank < 3:
            return nan
        n = np.array([-coef[0], -coef[1], 1.0])
        return n / np.linalg.norm(n)

    def slice(self, p0: np.ndarray, p1: np.ndarray, n: int) -> np.ndarray:
        """Heights (n,) [m] at ``n`` points evenly spaced from ``p0`` to ``p1`` (xy, both included; eq. 16's
        h_k = H(E_xy s_k)). NaN where unknown."""
        p0 = np.asarray(p0, dtype=float)[:2]
        p1 = np.asarray(p1, dtype=float)[:2]
        s = np.linspace(0.0, 1.0, int(n))[:, None]
        return self.heights_at(p0 + s * (p1 - p0))


def _sorted_median(stack: np.ndarray) -> np.ndarray:
    """The median over axis 0 of ``stack`` (k, ...) sorted along it (NaN sorts last) of its known values; NaN
    where none is known (np.nanmedian's result, several times faster)."""
    known = np.isfinite(stack).sum(axis=0)
    lo = np.take_along_axis(stack, np.maximum((known - 1) // 2, 0)[None], 0)[0]
    hi = np.take_along_axis(stack, np.minimum(known // 2, stack.shape[0] - 1)[None], 0)[0]
    return np.where(known > 0, 0.5 * (lo + hi), np.nan)
