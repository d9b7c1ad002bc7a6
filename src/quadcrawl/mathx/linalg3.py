"""Small dense linear algebra for stacks of 3x3 matrices (the legs' Jacobians), on plain floats.

For the four 3x3 blocks of a quadruped, the adjugate formula in Python floats costs less than one batched
LAPACK call through numpy (whose per-call overhead dominates at this size) and gives the same result to
rounding.
"""

from __future__ import annotations

import numpy as np

__all__ = ["inv3", "solve3_transposed"]


def _cofactors(a: float, b: float, c: float, d: float, e: float, f: float, g: float, h: float, i: float):
    """Cofactor matrix (row by row) and determinant of [[a, b, c], [d, e, f], [g, h, i]]."""
    c00, c01, c02 = e * i - f * h, f * g - d * i, d * h - e * g
    cof = (
        (c00, c01, c02),
        (c * h - b * i, a * i - c * g, b * g - a * h),
        (b * f - c * e, c * d - a * f, a * e - b * d),
    )
    return cof, a * c00 + b * c01 + c * c02


def inv3(A: np.ndarray) -> np.ndarray:
    """Inverses (k, 3, 3) of a stack of 3x3 matrices ``A`` (k, 3, 3), by the adjugate: A^-1 = cof(A)^T / det.

    An exactly singular block gets its Moore-Penrose pseudo-inverse instead (no exception: the caller's
    Newton step then moves in the least-squares direction).
    """
    out: list[float] = []  # flat, row by row: numpy builds an array from a flat list much faster than nested
    for (a, b, c), (d, e, f), (g, h, i) in np.asarray(A, dtype=float).tolist():
        cof, det = _cofactors(a, b, c, d, e, f, g, h, i)
        if det == 0.0:
            out += np.linalg.pinv(np.array([[a, b, c], [d, e, f], [g, h, i]])).ravel().tolist()
            continue
        s = 1.0 / det
        (c00, c01, c02), (c10, c11, c12), (c20, c21, c22) = cof
        out += (c00 * s, c10 * s, c20 * s, c01 * s, c11 * s, c21 * s, c02 * s, c12 * s, c22 * s)
    return np.array(out).reshape(-1, 3, 3)


def solve3_transposed(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """x (k, 3) with A_i^T x_i = b_i for a stack of 3x3 matrices ``A`` (k, 3, 3) and ``b`` (k, 3).

    x_i = A_i^-T b_i = cof(A_i) b_i / det(A_i); an exactly singular block gets the least-squares (minimum-norm)
    answer pinv(A_i^T) b_i instead.
    """
    out: list[float] = []  # flat (see inv3)
    for row, (x, y, z) in zip(
        np.asarray(A, dtype=float).tolist(), np.asarray(b, dtype=float).reshape(-1, 3).tolist(), strict=True
    ):
        cof, det = _cofactors(*row[0], *row[1], *row[2])
        if det == 0.0:
            out += (np.linalg.pinv(np.array(row).T) @ np.array([x, y, z])).tolist()
            continue
        s = 1.0 / det
        out += [(r0 * x + r1 * y + r2 * z) * s for r0, r1, r2 in cof]
    return np.array(out).reshape(-1, 3)
