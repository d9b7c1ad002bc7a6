"""Rough-terrain correction of the terrain plane (Section VI-C/D, eqs. 29-31) and the geodesic mean (App. A)."""

from __future__ import annotations

import numpy as np
import pytest

from quadcrawl.errors import ConfigError
from quadcrawl.estimation.terrain_plane import vertical_fit
from quadcrawl.estimation.terrain_smart import (
    SmartTerrainEstimator,
    SmartTerrainParams,
    ccw_order,
    edge_pair_normals,
    geodesic_average,
    weight_function,
)

E_Z = np.array([0.0, 0.0, 1.0])
# HyQ-like stance 0.74 m x 0.66 m, feet in the paper's order LF, RF, LH, RH
LF, RF, LH, RH = 0, 1, 2, 3
STANCE_XY = np.array([[0.37, 0.33], [0.37, -0.33], [-0.37, 0.33], [-0.37, -0.33]])  # [m]
PALLET = 0.10  # [m] pallet height


def angle(a: np.ndarray, b: np.ndarray) -> float:
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    return float(np.arccos(np.clip(a @ b / np.linalg.norm(a) / np.linalg.norm(b), -1.0, 1.0)))


def random_unit(rng: np.random.Generator, k: int) -> np.ndarray:
    v = rng.normal(size=(k, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def stance(raised: list[int], height: float = PALLET) -> np.ndarray:
    """Feet (4, 3) [m] on flat ground at z = 0 with the feet `raised` on a pallet of the given height."""
    P = np.column_stack([STANCE_XY, np.zeros(4)])
    P[raised, 2] = height
    return P


# ---------------------------------------------------------------------------------------------- geodesic mean


def slerp_closed_form(a: np.ndarray, b: np.ndarray, t: float) -> np.ndarray:
    omega = np.arccos(np.clip(a @ b, -1.0, 1.0))
    return (np.sin((1.0 - t) * omega) * a + np.sin(t * omega) * b) / np.sin(omega)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_two_vectors_mean_is_the_slerp_point(seed: int) -> None:
    rng = np.random.default_rng(seed)
    a, b = random_unit(rng, 2)
    if a @ b < -0.9:  # keep well away from the antipodal (non-unique) case
        b = -b
    w1, w2 = rng.uniform(0.1, 2.0, size=2)
    mean = geodesic_average(np.stack([a, b]), np.array([w1, w2]))
    expected = slerp_closed_form(a, b, w2 / (w1 + w2))
    np.testing.assert_allclose(mean, expected, atol=1e-9)
    assert abs(np.linalg.norm(mean) - 1.0) < 1e-12


def test_equal_weights_are_order_independent() -> None:
    rng = np.random.default_rng(7)
    V = random_unit(rng, 5)
    V[V[:, 2] < 0] *= -1.0  # a hemisphere: unique mean
    w = np.ones(5)
    reference = geodesic_average(V, w)
    for _ in range(6):
        perm = rng.permutation(5)
        np.testing.assert_allclose(geodesic_average(V[perm], w), reference, atol=1e-9)


def test_unequal_weights_are_order_independent_and_stationary() -> None:
    rng = np.random.default_rng(11)
    V = random_unit(rng, 6)
    V[V[:, 2] < 0] *= -1.0
    w = rng.uniform(0.0, 3.0, size=6)
    mean = geodesic_average(V, w)
    perm = rng.permutation(6)
    np.testing.assert_allclose(geodesic_average(V[perm], w[perm]), mean, atol=1e-9)
    # Karcher optimality: the weighted sum of the log maps at the mean vanishes
    grad = np.zeros(3)
    for n, wk in zip(V, w, strict=True):
        c = np.clip(mean @ n, -1.0, 1.0)
        v = n - c * mean
        grad += wk * np.arccos(c) * v / np.linalg.norm(v)
    assert np.linalg.norm(grad) < 1e-8


def test_single_and_all_equal_vectors_return_themselves() -> None:
    rng = np.random.default_rng(3)
    n = random_unit(rng, 1)[0]
    np.testing.assert_allclose(geodesic_average(n[None, :], np.array([0.3])), n, atol=1e-15)
    V = np.tile(n, (4, 1))
    np.testing.assert_allclose(geodesic_average(V, np.array([1.0, 2.0, 0.5, 0.0])), n, atol=1e-12)


def test_zero_weight_vector_is_ignored() -> None:
    a = np.array([1.0, 0.0, 0.0])
    b = np.array([0.0, 1.0, 0.0])
    c = np.array([0.0, 0.0, 1.0])
    mean = geodesic_average(np.stack([c, a, b]), np.array([0.0, 1.0, 1.0]))
    np.testing.assert_allclose(mean, np.array([1.0, 1.0, 0.0]) / np.sqrt(2.0), atol=1e-12)


def test_geodesic_average_rejects_bad_weights() -> None:
    V = np.eye(3)
    with pytest.raises(ValueError, match="positive sum"):
        geodesic_average(V, np.zeros(3))
    with pytest.raises(ValueError, match=">= 0"):
        geodesic_average(V, np.array([1.0, -1.0, 1.0]))
    with pytest.raises(ValueError, match="shape"):
        geodesic_average(V, np.ones(2))


def test_antipodal_inputs_give_a_finite_unit_vector() -> None:
    a = np.array([0.0, 0.0, 1.0])
    mean = geodesic_average(np.stack([a, -a]), np.array([1.0, 1.0]))
    assert np.all(np.isfinite(mean))
    assert abs(np.linalg.norm(mean) - 1.0) < 1e-12
    assert abs(mean @ a) < 1e-9  # half way along a geodesic between the two: on the equator


# ---------------------------------------------------------------------------------------------- weights, eq. 31


@pytest.mark.parametrize("p", [1, 2, 3, 4])
@pytest.mark.parametrize("s", [0.0, 0.5, 10.0, 1e6])
def test_weight_function_bounded_and_monotone(s: float, p: int) -> None:
    x = np.linspace(-1.0, 1.0, 2001)
    W = weight_function(x, s, p)
    assert np.all(W > 0.0)
    assert np.all(W <= 1.0)
    assert weight_function(1.0, s, p) == 1.0
    assert np.all(np.diff(W) >= 0.0)
    if s > 0.0:
        assert np.all(np.diff(W) > 0.0)  # strictly increasing
        assert W[0] < 1.0


def test_weight_function_closed_form() -> None:
    assert weight_function(0.5, 4.0, 2) == pytest.approx(1.0 / (1.0 + 4.0 * 0.25), abs=1e-15)
    assert weight_function(0.5, 4.0, 3) == pytest.approx(1.0 / (1.0 + 4.0 * 0.125), abs=1e-15)
    with pytest.raises(ValueError):
        weight_function(0.5, -1.0, 2)


# ---------------------------------------------------------------------------------------------- normals, eq. 29


def test_edge_pair_normals_on_a_planar_quadrilateral() -> None:
    # an irregular convex quadrilateral on the plane z = 0.2 x - 0.1 y + 0.05
    xy = np.array([[0.4, 0.25], [-0.3, 0.35], [-0.35, -0.3], [0.3, -0.2]])
    P = np.column_stack([xy, 0.2 * xy[:, 0] - 0.1 * xy[:, 1] + 0.05])
    n_plane = np.array([-0.2, 0.1, 1.0]) / np.linalg.norm([-0.2, 0.1, 1.0])
    N = edge_pair_normals(P)
    assert N.shape == (4, 3)
    np.testing.assert_allclose(N, np.tile(n_plane, (4, 1)), atol=1e-12)


def test_edge_pair_normals_of_three_feet_are_the_triangle_normal() -> None:
    P = np.array([[0.3, 0.2, 0.0], [-0.3, 0.25, 0.1], [0.0, -0.3, 0.05]])
    n = np.cross(P[1] - P[0], P[2] - P[0])
    n = n / np.linalg.norm(n) * np.sign(n[2])
    np.testing.assert_allclose(edge_pair_normals(P), np.tile(n, (3, 1)), atol=1e-12)


def test_edge_pair_normals_with_one_raised_corner() -> None:
    L, h = 0.6, 0.08  # [m] square side, raised height of LF
    P = np.array([[L / 2, L / 2, h], [L / 2, -L / 2, 0.0], [-L / 2, L / 2, 0.0], [-L / 2, -L / 2, 0.0]])
    order = ccw_order(P)
    np.testing.assert_array_equal(order, [RH, RF, LF, LH])  # polar angles -135, -45, 45, 135 deg
    N = edge_pair_normals(P)
    g = h / L  # slope of a triangle through the raised corner

    def unit(v: list[float]) -> np.ndarray:
        return np.asarray(v) / np.linalg.norm(v)

    # row k: the triangle of the consecutive feet (k, k+1, k+2) in CCW order
    np.testing.assert_allclose(N[0], unit([0.0, -g, 1.0]), atol=1e-12)  # RH, RF, LF: z = g (y + L/2)
    np.testing.assert_allclose(N[1], unit([-g, -g, 1.0]), atol=1e-12)  # RF, LF, LH: z = g (x + y)
    np.testing.assert_allclose(N[2], unit([-g, 0.0, 1.0]), atol=1e-12)  # LF, LH, RH: z = g (x + L/2)
    np.testing.assert_allclose(N[3], E_Z, atol=1e-12)  # LH, RH, RF: flat, the triangle without LF


def test_ccw_order_is_independent_of_input_order() -> None:
    rng = np.random.default_rng(5)
    P = stance([LF], 0.07) + rng.normal(scale=0.01, size=(4, 3))
    reference_points = P[ccw_order(P)]
    reference_normals = edge_pair_normals(P)
    for _ in range(6):
        Q = P[rng.permutation(4)]
        np.testing.assert_array_equal(Q[ccw_order(Q)], reference_points)
        np.testing.assert_allclose(edge_pair_normals(Q), reference_normals, atol=1e-15)
    # counter-clockwise: the signed area of the ordered polygon is positive
    x, y = reference_points[:, 0], reference_points[:, 1]
    assert 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) > 0.0


def test_edge_pair_normals_rejects_too_few_feet() -> None:
    with pytest.raises(ValueError):
        edge_pair_normals(np.zeros((2, 3)))


# ---------------------------------------------------------------------------------------------- estimator


def test_params_are_checked() -> None:
    with pytest.raises(ConfigError, match="threshold"):
        SmartTerrainParams(threshold=-1.0)
    with pytest.raises(ConfigError, match="gain"):
        SmartTerrainParams(gain=float("nan"))
    with pytest.raises(ConfigError, match="p"):
        SmartTerrainParams(p=0)
    assert SmartTerrainParams().threshold == 0.002


def test_coplanar_feet_return_the_vertical_fit() -> None:
    xy = STANCE_XY + np.array([0.05, -0.02])
    P = np.column_stack([xy, 0.15 * xy[:, 0] + 0.05 * xy[:, 1] + 0.3])
    est = SmartTerrainEstimator()
    fit = est.update(P)
    ref = vertical_fit(P)
    assert fit.residual < 1e-12
    np.testing.assert_allclose(fit.normal, ref.normal, atol=1e-15)
    np.testing.assert_allclose(fit.point, ref.point, atol=1e-15)
    assert (fit.roll, fit.pitch) == (ref.roll, ref.pitch)
    assert est.last_weights is None
    np.testing.assert_allclose(est.normal, ref.normal, atol=1e-15)


def test_vertical_fit_residual_is_the_least_squares_error_norm() -> None:
    P = stance([LF])
    A = np.column_stack([P[:, 0], P[:, 1], np.ones(4)])
    x, *_ = np.linalg.lstsq(A, -P[:, 2], rcond=None)
    assert vertical_fit(P).residual == pytest.approx(np.linalg.norm(A @ x + P[:, 2]), abs=1e-12)


def test_one_foot_on_pallet_keeps_the_previous_normal() -> None:
    P = stance([LF])
    est = SmartTerrainEstimator()
    fit = est.update(P)
    plain = vertical_fit(P)
    e_ls = fit.residual
    print(f"one pallet foot, h = {PALLET} m: e_LS = {e_ls:.4f}")
    # on a rectangle the bilinear residual is h/2 (paper: 0.02)
    assert e_ls == pytest.approx(PALLET / 2, abs=1e-12)
    assert 0.01 <= e_ls <= 0.05 + 1e-9
    assert e_ls > est.params.threshold
    assert fit.rank_ok
    assert angle(fit.normal, E_Z) * 2.0 < angle(plain.normal, E_Z)
    assert angle(fit.normal, E_Z) < 1e-3  # [rad], plain fit: 0.10 rad
    np.testing.assert_allclose(fit.point, P.mean(axis=0), atol=1e-15)
    assert abs(fit.normal @ (P - fit.point).mean(axis=0)) < 1e-15
    # the triangle without the raised foot dominates
    assert est.last_weights is not None
    assert est.last_weights.max() == pytest.approx(1.0, abs=1e-12)
    assert np.sort(est.last_weights)[-2] < 0.01


def test_one_foot_on_a_pallet_of_the_papers_error() -> None:
    """A 4 cm pallet gives the paper's e_LS = 0.02 on this stance; the default gain still corrects."""
    P = stance([RH], 0.04)
    fit = SmartTerrainEstimator().update(P)
    plain = vertical_fit(P)
    assert fit.residual == pytest.approx(0.02, abs=1e-12)
    assert angle(fit.normal, E_Z) * 2.0 < angle(plain.normal, E_Z)


def test_two_lateral_feet_on_pallet_give_the_inclined_plane() -> None:
    P = stance([LF, LH])
    est = SmartTerrainEstimator()
    est.update(stance([LF]))  # previous touchdown: one foot on the pallet
    fit = est.update(P)
    print(f"two lateral feet, h = {PALLET} m: e_LS = {fit.residual:.2e}")
    assert fit.residual < est.params.threshold
    n_expected = np.array([0.0, -PALLET / 0.66, 1.0])
    n_expected /= np.linalg.norm(n_expected)
    np.testing.assert_allclose(fit.normal, n_expected, atol=1e-12)
    assert fit.roll == pytest.approx(np.arctan(PALLET / 0.66), abs=1e-12)  # rolled about +x, left side up
    assert est.last_weights is None


def test_diamond_support_keeps_the_previous_normal() -> None:
    P = stance([LF, RH])
    est = SmartTerrainEstimator()
    fit = est.update(P)
    print(f"diamond (LF, RH raised), h = {PALLET} m: e_LS = {fit.residual:.4f}")
    assert fit.residual == pytest.approx(PALLET, abs=1e-12)  # rectangle: h (paper: 0.031)
    assert est.last_weights is not None
    np.testing.assert_allclose(fit.normal, E_Z, atol=1e-9)


@pytest.mark.parametrize("roll_old", [0.03, 0.1])
def test_diamond_support_with_a_tilted_previous_normal(roll_old: float) -> None:
    """The plain fit of the diamond is horizontal; the correction stays nearer a tilted previous normal.

    (Not for every tilt: with 0.01 rad of previous roll the corrected normal is 0.011 rad from it, the
    plain fit 0.010 rad.)
    """
    P = stance([LF, RH], 0.04)
    n_old = np.array([0.0, -np.sin(roll_old), np.cos(roll_old)])
    est = SmartTerrainEstimator(normal=n_old)
    fit = est.update(P)
    plain = vertical_fit(P)
    assert angle(fit.normal, n_old) < angle(plain.normal, n_old)


def test_reset_and_sequence() -> None:
    est = SmartTerrainEstimator()
    est.update(stance([LF, LH]))
    assert angle(est.normal, E_Z) > 0.1
    est.reset()
    np.testing.assert_allclose(est.normal, E_Z)
    est.reset(-2.0 * E_Z)  # normalised and oriented up
    np.testing.assert_allclose(est.normal, E_Z)
    with pytest.raises(ConfigError):
        est.reset(np.zeros(3))


def test_aligned_feet_fall_back_to_the_previous_normal() -> None:
    n_old = np.array([0.1, 0.0, 1.0]) / np.linalg.norm([0.1, 0.0, 1.0])
    est = SmartTerrainEstimator(normal=n_old)
    P = np.array([[0.0, 0.0, 0.0], [0.3, 0.0, 0.1], [0.6, 0.0, 0.0]])
    fit = est.update(P)
    assert not fit.rank_ok
    np.testing.assert_allclose(fit.normal, n_old, atol=1e-15)
