"""Terrain plane fits (eqs. 24-28), the terrain angles (eq. 26) and the terrain frame (Section II)."""

from __future__ import annotations

import numpy as np
import pytest

from quadcrawl.errors import ConfigError
from quadcrawl.estimation.terrain_plane import (
    affine_fit,
    terrain_frame,
    terrain_roll_pitch,
    vertical_fit,
)
from quadcrawl.mathx.rotations import rpy_to_matrix_zyx

FITS = [vertical_fit, affine_fit]
# HyQ-like stance rectangle, corners ordered LF, RF, RH, LH (around the polygon)
XY = np.array([[0.37, 0.3], [0.37, -0.3], [-0.37, -0.3], [-0.37, 0.3]])


def feet_on_plane(a: float, b: float, c: float, xy: np.ndarray = XY) -> np.ndarray:
    """Feet (n, 3) on z = a x + b y + c."""
    return np.column_stack([xy, a * xy[:, 0] + b * xy[:, 1] + c])


def angle_between(n1: np.ndarray, n2: np.ndarray) -> float:
    return float(np.arccos(np.clip(n1 @ n2 / np.linalg.norm(n1) / np.linalg.norm(n2), -1.0, 1.0)))


@pytest.mark.parametrize("fit", FITS)
def test_known_plane_is_recovered_exactly_with_four_feet(fit):
    a, b, c = 0.1, -0.2, -0.55
    res = fit(feet_on_plane(a, b, c))
    n_true = np.array([-a, -b, 1.0]) / np.linalg.norm([-a, -b, 1.0])  # z - a x - b y - c = 0
    assert res.rank_ok
    np.testing.assert_allclose(res.normal, n_true, atol=1e-12)
    assert res.residual == pytest.approx(0.0, abs=1e-12)
    assert res.point[2] == pytest.approx(a * res.point[0] + b * res.point[1] + c, abs=1e-12)


@pytest.mark.parametrize("fit", FITS)
def test_noisy_plane_within_tolerance(fit):
    rng = np.random.default_rng(42)
    a, b, c = -0.15, 0.05, -0.6
    xy = XY + rng.normal(scale=0.02, size=XY.shape)
    feet = feet_on_plane(a, b, c, xy) + rng.normal(scale=0.005, size=(4, 3))
    res = fit(feet)
    assert res.rank_ok
    assert angle_between(res.normal, np.array([-a, -b, 1.0])) < 0.03  # [rad], 5 mm noise on a 0.7 m stance
    assert res.residual > 0.0


def test_the_two_fits_agree_on_coplanar_feet_and_differ_slightly_off_plane():
    feet = feet_on_plane(0.3, 0.1, 0.0)
    np.testing.assert_allclose(vertical_fit(feet).normal, affine_fit(feet).normal, atol=1e-12)
    feet[0, 2] += 0.08
    n_v, n_a = vertical_fit(feet).normal, affine_fit(feet).normal
    assert 0.0 < angle_between(n_v, n_a) < 0.05


def test_e_ls_zero_on_a_plane_and_equal_to_closed_form_off_it():
    feet = feet_on_plane(0.1, 0.1, -0.5)
    assert vertical_fit(feet).residual == pytest.approx(0.0, abs=1e-12)
    h = 0.06
    feet[2, 2] += h
    # for a rectangle the LS residual is the projection of b on u = (1, -1, 1, -1): e_LS = h / 2
    assert vertical_fit(feet).residual == pytest.approx(h / 2, abs=1e-12)


@pytest.mark.parametrize("fit", FITS)
def test_normal_is_unit_and_points_up(fit):
    rng = np.random.default_rng(7)
    for _ in range(20):
        feet = np.column_stack([XY + rng.normal(scale=0.05, size=XY.shape), rng.normal(scale=0.1, size=4)])
        n = fit(feet).normal
        assert np.linalg.norm(n) == pytest.approx(1.0, abs=1e-12)
        assert n[2] > 0.0


@pytest.mark.parametrize("fit", FITS)
def test_roll_pitch_of_a_known_tilted_plane(fit):
    roll, pitch = 0.12, -0.25
    R = rpy_to_matrix_zyx(roll, pitch, 0.0)
    feet = (R @ np.column_stack([XY, np.zeros(4)]).T).T + np.array([0.1, 0.0, -0.5])
    res = fit(feet)
    assert res.roll == pytest.approx(roll, abs=1e-12)
    assert res.pitch == pytest.approx(pitch, abs=1e-12)


def test_uphill_ramp_gives_nose_up_negative_pitch():
    alpha = np.deg2rad(20.0)
    res = affine_fit(feet_on_plane(np.tan(alpha), 0.0, 0.0))
    assert res.pitch == pytest.approx(-alpha, abs=1e-12)  # ZYX: positive pitch is nose down
    assert res.roll == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("yaw", [0.0, 0.7, -2.5])
def test_roll_pitch_rebuild_the_normal(yaw):
    n = np.array([0.2, -0.3, 0.9])
    n /= np.linalg.norm(n)
    roll, pitch = terrain_roll_pitch(n, yaw)
    np.testing.assert_allclose(rpy_to_matrix_zyx(roll, pitch, yaw) @ [0, 0, 1], n, atol=1e-12)


def test_eq26_printed_form_agrees_where_it_is_defined():
    n = np.array([0.2, -0.3, 0.9]) / np.linalg.norm([0.2, -0.3, 0.9])
    roll, pitch = terrain_roll_pitch(n)
    theta = np.arctan(n[0] / n[2])
    phi = np.arctan(-n[1] * np.sin(theta) / n[0])
    assert pitch == pytest.approx(theta, abs=1e-12)
    assert roll == pytest.approx(phi, abs=1e-12)


@pytest.mark.parametrize("fit", FITS)
@pytest.mark.parametrize(
    "feet",
    [
        np.array([[0.0, 0.0, 0.0], [0.3, 0.1, 0.02], [0.6, 0.2, 0.04]]),  # three aligned
        np.array([[0.37, 0.3, -0.5], [-0.37, -0.3, -0.45]]),  # two feet
        np.array([[0.37, 0.3, -0.5]]),  # one foot
        np.zeros((0, 3)),  # none
    ],
)
def test_rank_deficient_feet_fall_back_without_raising(fit, feet):
    res = fit(feet)
    assert not res.rank_ok
    np.testing.assert_allclose(res.normal, [0.0, 0.0, 1.0])
    if len(feet):
        np.testing.assert_allclose(res.point, feet.mean(axis=0))
    fb = np.array([0.1, 0.0, -1.0])  # pointing down: returned oriented up
    res = fit(feet, fallback_normal=fb)
    assert not res.rank_ok
    np.testing.assert_allclose(res.normal, -fb / np.linalg.norm(fb))


def test_vertical_plane_is_rank_deficient_for_the_vertical_fit_only():
    feet = np.array([[0.0, 0.0, 0.0], [0.5, 0.0, 0.0], [0.0, 0.0, 0.4], [0.5, 0.0, 0.3]])  # all at y = 0
    assert not vertical_fit(feet).rank_ok
    res = affine_fit(feet)
    assert res.rank_ok
    np.testing.assert_allclose(np.abs(res.normal), [0.0, 1.0, 0.0], atol=1e-12)


def test_bad_fallback_and_bad_shape_raise():
    with pytest.raises(ConfigError):
        vertical_fit(np.zeros((2, 3)), fallback_normal=np.zeros(3))
    with pytest.raises(ValueError):
        affine_fit(np.zeros((4, 2)))


def test_terrain_frame_is_a_rotation_with_z_normal_and_x_the_projected_base_x():
    n = np.array([-0.2, 0.1, 1.0])
    n /= np.linalg.norm(n)
    base_x = np.array([np.cos(0.4), np.sin(0.4), 0.1])
    R = terrain_frame(n, base_x)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)
    np.testing.assert_allclose(R[:, 2], n, atol=1e-12)
    proj = base_x - (base_x @ n) * n
    np.testing.assert_allclose(R[:, 0], proj / np.linalg.norm(proj), atol=1e-12)


def test_terrain_frame_survives_a_base_x_along_the_normal():
    R = terrain_frame(np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, 1.0]))
    np.testing.assert_allclose(R, np.eye(3), atol=1e-12)
