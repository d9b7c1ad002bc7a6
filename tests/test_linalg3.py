"""3x3 stack inverses against numpy's LAPACK, singular blocks included, and the transposed solve of the GRF
estimate (estimation.contact.estimate_grf solves J_i^T f_i = g_i - tau_i per leg with solve3_transposed)."""

from __future__ import annotations

import numpy as np

from quadcrawl.estimation.contact import estimate_grf
from quadcrawl.mathx.linalg3 import inv3


def _solve_transposed(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """x (4, 3) with A_i^T x_i = b_i, through estimate_grf (zero torques, b as the gravity torques)."""
    return estimate_grf(A, np.zeros(12), b.reshape(12))


def test_inverse_and_transposed_solve_match_lapack() -> None:
    rng = np.random.default_rng(7)
    A = rng.normal(size=(48, 3, 3))
    b = rng.normal(size=(48, 3))
    np.testing.assert_allclose(inv3(A), np.linalg.inv(A), rtol=1e-9, atol=1e-9)
    for k in range(0, 48, 4):
        np.testing.assert_allclose(
            _solve_transposed(A[k : k + 4], b[k : k + 4]),
            np.linalg.solve(A[k : k + 4].transpose(0, 2, 1), b[k : k + 4, :, None])[..., 0],
            rtol=1e-9,
            atol=1e-9,
        )


def test_singular_blocks_get_least_squares_answers() -> None:
    A = np.array([[[1.0, 2.0, 3.0], [2.0, 4.0, 6.0], [0.0, 0.0, 1.0]], [[2.0, 0.0, 0.0], [0, 3.0, 0], [0, 0, 4.0]]])
    b = np.array([[1.0, 2.0, 3.0], [2.0, 3.0, 4.0]])
    np.testing.assert_allclose(inv3(A)[0], np.linalg.pinv(A[0]), atol=1e-12)
    np.testing.assert_allclose(inv3(A)[1], np.diag([0.5, 1 / 3, 0.25]), atol=1e-15)
    x = _solve_transposed(np.concatenate([A, A]), np.concatenate([b, b]))
    np.testing.assert_allclose(x[0], np.linalg.lstsq(A[0].T, b[0], rcond=None)[0], atol=1e-12)
    np.testing.assert_allclose(x[1], [1.0, 1.0, 1.0], atol=1e-15)
