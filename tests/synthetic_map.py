"""A small height map for planner tests, with the agreed HeightMap API (common.md: resolution, origin, heights
(ny, nx) NaN = unknown, t; height, heights_at, normal, slice), sampled from a function of (x, y). Imported by
the test modules, not a test itself; the real map is quadcrawl.perception.heightmap.HeightMap."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np


class GridMap:
    """Cells of ``resolution`` [m] centred on origin + (i, j) * resolution; heights from ``f(x, y)`` at the
    cell centres (vectorised), NaN cells where ``unknown(x, y)`` is true."""

    def __init__(
        self,
        f: Callable[[np.ndarray, np.ndarray], np.ndarray],
        x_range: tuple[float, float] = (-1.0, 3.0),
        y_range: tuple[float, float] = (-1.5, 1.5),
        resolution: float = 0.04,
        unknown: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
    ) -> None:
        self.resolution = resolution
        self.origin = np.array([x_range[0], y_range[0]])
        nx = int(round((x_range[1] - x_range[0]) / resolution)) + 1
        ny = int(round((y_range[1] - y_range[0]) / resolution)) + 1
        xs = self.origin[0] + resolution * np.arange(nx)
        ys = self.origin[1] + resolution * np.arange(ny)
        X, Y = np.meshgrid(xs, ys)
        h = np.asarray(f(X, Y), dtype=float) * np.ones_like(X)
        if unknown is not None:
            h = np.where(unknown(X, Y), np.nan, h)
        self.heights = h
        self.t = 0.0
        self._X, self._Y = X, Y

    def _index(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        ij = np.floor((np.asarray(xy, dtype=float) - self.origin) / self.resolution + 0.5).astype(int)
        ny, nx = self.heights.shape
        inside = (ij[..., 0] >= 0) & (ij[..., 0] < nx) & (ij[..., 1] >= 0) & (ij[..., 1] < ny)
        return np.clip(ij[..., 0], 0, nx - 1), np.clip(ij[..., 1], 0, ny - 1), inside

    def heights_at(self, xy: np.ndarray) -> np.ndarray:
        i, j, inside = self._index(np.atleast_2d(xy))
        return np.where(inside, self.heights[j, i], np.nan)

    def height(self, x: float, y: float) -> float:
        return float(self.heights_at(np.array([[x, y]]))[0])

    def slice(self, p0: np.ndarray, p1: np.ndarray, n: int) -> np.ndarray:
        s = np.linspace(0.0, 1.0, n)[:, None]
        return self.heights_at(np.asarray(p0, dtype=float) * (1 - s) + np.asarray(p1, dtype=float) * s)

    def normal(self, x: float, y: float, radius_m: float = 0.08) -> np.ndarray:
        near = (self._X - x) ** 2 + (self._Y - y) ** 2 <= radius_m**2
        ok = near & np.isfinite(self.heights)
        if ok.sum() < 3:
            return np.full(3, np.nan)
        A = np.column_stack([self._X[ok], self._Y[ok], np.ones(int(ok.sum()))])
        (a, b, _), *_ = np.linalg.lstsq(A, self.heights[ok], rcond=None)
        n = np.array([-a, -b, 1.0])
        return n / math.sqrt(float(n @ n))


def stairs_profile(x0: float, rise: float, tread: float, count: int, direction: int = 1):
    """f(x, y) of a flight of ``count`` steps from x0 along +x (direction -1: down), flat before and after."""

    def f(x, y):
        k = np.clip(np.floor((x - x0) / tread) + 1, 0, count)
        return direction * rise * k + 0.0 * y

    return f
