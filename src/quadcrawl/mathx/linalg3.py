"""Small dense linear algebra for stacks of 3x3 matrices (the legs' Jacobians), on plain floats.

For the four 3x3 blocks of a quadruped, the adjugate formula in Python floats costs less than one batched
LAPACK call through numpy (whose per-call overhead dominates at this size) and gives the same result to
rounding.
"""

from __future__ import annotations

import numpy as np

__all__ = ["inv3", "solve3_transposed"]


def inv3(A: np.ndarray) -> np.ndarray:
    """Inverses (k, 3, 3) of a stack of 3x3 matrices ``A`` (k, 3, 3), by the adjugate.

    An exactly singular block gets its Moore-Penrose pseudo-inverse instead (no exception: the caller's
    Newton step then moves in the least-squares direction).
    """
    out = []
    for (a, b, c), (d, e, f), (g, h, i) in np.asarray(A, dtype=float).tolist():
        c0, c1, c2 = e * i - f * h, f * g - d * i, d * h - e * g  # cofactors of the first row
        det = a * c0 + b * c1 + c * c2
        if det == 0.0:
            out.append(np.linalg.pinv(np.array([[a, b, c], [d, e, f], [g, h, i]])).tolist())
            continue
        s = 1.0 / det
        out.append(
            [
                [c0 * s, (c * h - b * i) * s, (b * f - c * e) * s],
                [c1 * s, (a * i - c * g) * s, (c * d - a * f) * s],
                [c2 * s, (b * g - a * h) * s, (a * e - b * d) * s],
            ]
        )
    return np.array(out).reshape(-1, 3, 3)


def solve3_transposed(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """x (k, 3) with A_i^T x_i = b_i for a stack of 3x3 matrices ``A`` (k, 3, 3) and ``b`` (k, 3).

    x_i = A_i^-T b_i = cof(A_i) b_i / det(A_i); an exactly singular block gets the least-squares (minimum-norm)
    answer pinv(A_i^T) b_i instead.
    """
    out = []
    for ((a, b_, c), (d, e, f), (g, h, i)), (x, y, z) in zip(
        np.asarray(A, dtype=float).tolist(), np.asarray(b, dtype=float).reshape(-1, 3).tolist(), strict=True
    ):
        c00, c01, c02 = e * i - f * h, f * g - d * i, d * h - e * g  # cofactors, row by row
        det = a * c00 + b_ * c01 + c * c02
        if det == 0.0:
            At = np.array([[a, d, g], [b_, e, h], [c, f, i]])
            out.append((np.linalg.pinv(At) @ np.array([x, y, z])).tolist())
            continue
        c10, c11, c12 = c * h - b_ * i, a * i - c * g, b_ * g - a * h
        c20, c21, c22 = b_ * f - c * e, c * d - a * f, a * e - b_ * d
        s = 1.0 / det
        out.append(
            [(c00 * x + c01 * y + c02 * z) * s, (c10 * x + c11 * y + c12 * z) * s, (c20 * x + c21 * y + c22 * z) * s]
        )
    return np.array(out).reshape(-1, 3)
