"""Support polygons: convex hull of foot positions and the signed distance of a point to its edges."""

from __future__ import annotations

import numpy as np

__all__ = ["convex_hull", "stability_margin"]


def convex_hull(points: np.ndarray) -> np.ndarray:
    """Convex hull (m, 2) of 2D points (n, 2), counter-clockwise, without repeated or collinear points."""
    pts = sorted({(float(p[0]), float(p[1])) for p in np.asarray(points)[:, :2]})
    if len(pts) <= 2:
        return np.array(pts)

    def cross(o, a, b) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list = []
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


def stability_margin(point: np.ndarray, feet: np.ndarray) -> float:
    """Signed distance [m] of ``point`` (x, y) to the edges of the support polygon of ``feet`` (n, 2+):
    positive inside, negative outside. With fewer than three feet (no area) the result is -(distance to the
    segment or point), never positive."""
    p = np.asarray(point, dtype=float)[:2]
    pts = np.asarray(feet, dtype=float)[:, :2]
    if len(pts) == 3:  # a triangle is its own hull: orient it CCW (the common case of a crawl)
        a, b, c = pts
        area2 = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
        if abs(area2) > 1e-12:
            hull = pts if area2 > 0 else pts[::-1]
            return _margin_convex(p, hull)
    hull = convex_hull(pts)
    if len(hull) == 0:
        return -np.inf
    if len(hull) == 1:
        return -float(np.linalg.norm(p - hull[0]))
    if len(hull) == 2:
        a, b = hull
        t = np.clip(np.dot(p - a, b - a) / max(np.dot(b - a, b - a), 1e-12), 0.0, 1.0)
        return -float(np.linalg.norm(p - (a + t * (b - a))))
    return _margin_convex(p, hull)


def _margin_convex(p: np.ndarray, hull: np.ndarray) -> float:
    """Signed distance of p to the edges of a CCW convex polygon (m >= 3, 2)."""
    a = hull
    b = np.roll(hull, -1, axis=0)
    edge = b - a
    normal_in = np.stack([-edge[:, 1], edge[:, 0]], axis=1) / np.linalg.norm(edge, axis=1)[:, None]
    d = np.einsum("ij,ij->i", p - a, normal_in)  # signed distance to each edge's line, + inside (CCW)
    if np.all(d >= 0):
        return float(d.min())
    # outside: distance to the nearest edge segment
    t = np.clip(np.einsum("ij,ij->i", p - a, edge) / np.einsum("ij,ij->i", edge, edge), 0.0, 1.0)
    return -float(np.min(np.linalg.norm(p - (a + t[:, None] * edge), axis=1)))
