"""Body motion (Section III, Figs. 4 and 6): support-triangle CoM target, yaw from the ipsilateral feet,
eqs. (1)-(2) on known planes, Euler-rate kinematics against finite differences, and the quintic plan
(boundary conditions, yaw unwrapping, rescheduling)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadcrawl.estimation.terrain_plane import vertical_fit
from quadcrawl.estimation.terrain_smart import SmartTerrainEstimator
from quadcrawl.mathx.polygon import stability_margin
from quadcrawl.mathx.quintic import Quintic
from quadcrawl.mathx.rotations import matrix_to_rpy, rpy_to_matrix_zyx
from quadcrawl.planning.body_motion import (
    GRAVITY,
    BodyMotion,
    com_target_on_slope,
    diagonal_legs,
    euler_rates_to_omega,
    euler_to_omega_dot,
    friction_limited_acceleration,
    friction_limited_duration,
    robot_height,
    support_triangle_target,
    yaw_from_ipsilateral_feet,
)

LF, RF, LH, RH = 0, 1, 2, 3
OPPOSITE = {LF: RH, RH: LF, RF: LH, LH: RF}
HALF_L, HALF_W = 0.37, 0.33  # [m] half length and half width of a HyQ-like rectangle of feet
RECT = np.array([[HALF_L, HALF_W], [HALF_L, -HALF_W], [-HALF_L, HALF_W], [-HALF_L, -HALF_W]])  # LF RF LH RH


def _rot2(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s], [s, c]])


# -- diagonal legs ---------------------------------------------------------------------------------------
@pytest.mark.parametrize(("swing", "expected"), [(RH, (RF, LH)), (LF, (RF, LH)), (RF, (LF, RH)), (LH, (LF, RH))])
def test_diagonal_legs(swing: int, expected: tuple[int, int]) -> None:
    assert diagonal_legs(swing) == expected
    assert swing not in expected and OPPOSITE[swing] not in expected


# -- support triangle target (Fig. 6 right) ---------------------------------------------------------------
@pytest.mark.parametrize("yaw", [0.0, 0.4, -2.0])
@pytest.mark.parametrize("swing", [LF, RF, LH, RH])
def test_support_triangle_target_geometry(swing: int, yaw: float) -> None:
    offset = np.array([1.3, -0.7])
    feet = RECT @ _rot2(yaw).T + offset
    d = 0.05  # [m]
    p = support_triangle_target(feet, swing, d)
    a, b = diagonal_legs(swing)
    mid = 0.5 * (feet[a] + feet[b])
    # at distance d from the middle of the diagonal, perpendicular to it
    assert np.linalg.norm(p - mid) == pytest.approx(d, abs=1e-12)
    assert (p - mid) @ (feet[b] - feet[a]) == pytest.approx(0.0, abs=1e-12)
    # on the side of the third foot (the swing leg's opposite), away from the swing foot
    third = feet[OPPOSITE[swing]]
    assert (p - mid) @ (third - mid) > 0.0
    assert (p - mid) @ (feet[swing] - mid) < 0.0
    # inside the support triangle with margin d (the diagonal is the nearest edge for a small d)
    stance = feet[[i for i in range(4) if i != swing]]
    assert stability_margin(p, stance) == pytest.approx(d, abs=1e-9)


@pytest.mark.parametrize("swing", [LF, RF, LH, RH])
def test_support_triangle_target_inside_for_larger_margins(swing: int) -> None:
    stance = RECT[[i for i in range(4) if i != swing]]
    for d in (0.0, 0.02, 0.08, 0.12):
        m = stability_margin(support_triangle_target(RECT, swing, d), stance)
        assert m >= d * 0.5 - 1e-12  # positive margin inside the triangle
        if d > 0:
            assert m > 0.0


def test_support_triangle_target_irregular_feet() -> None:
    """On a non-rectangular quadrilateral the target still lies on the third foot's side of the diagonal."""
    rng = np.random.default_rng(3)
    for _ in range(50):
        feet = RECT + rng.uniform(-0.06, 0.06, size=(4, 2))
        for swing in range(4):
            a, b = diagonal_legs(swing)
            p = support_triangle_target(feet, swing, 0.03)
            stance = feet[[i for i in range(4) if i != swing]]
            assert stability_margin(p, stance) > 0.0
            mid = 0.5 * (feet[a] + feet[b])
            assert np.linalg.norm(p - mid) == pytest.approx(0.03, abs=1e-12)


# -- yaw from the ipsilateral feet (Fig. 4 right) ----------------------------------------------------------
@pytest.mark.parametrize("yaw", [0.0, 0.3, -0.9, 2.5, -3.0])
def test_yaw_from_ipsilateral_feet(yaw: float) -> None:
    feet = np.zeros((4, 3))
    feet[:, :2] = RECT @ _rot2(yaw).T + np.array([2.0, -1.0])
    feet[:, 2] = [0.01, -0.02, 0.03, 0.0]  # heights do not matter
    assert yaw_from_ipsilateral_feet(feet) == pytest.approx(yaw, abs=1e-12)


@pytest.mark.parametrize("quadrant", [0, 1, 2, 3])
@pytest.mark.parametrize("yaw", [0.0, 0.3, -0.9, 2.5, -3.0])
def test_yaw_from_ipsilateral_feet_in_every_quadrant_of_travel(yaw: float, quadrant: int) -> None:
    """The rule seen facing the way of travel gives the trunk's own yaw back for a rectangle of feet, wrapped."""
    feet = np.zeros((4, 3))
    feet[:, :2] = RECT @ _rot2(yaw).T + np.array([2.0, -1.0])
    got = yaw_from_ipsilateral_feet(feet, quadrant)
    assert math.remainder(got - yaw, 2 * math.pi) == pytest.approx(0.0, abs=1e-12)
    assert -math.pi <= got < math.pi


def test_yaw_from_ipsilateral_feet_sideways_ignores_one_pair_having_stepped() -> None:
    """Walking left, the front pair has stepped 0.2 m left and the hind pair not yet: the robot's hind-to-front
    lines tilt by atan(0.2 / 0.74) (the forward rule's answer), the lines across the travel do not."""
    feet = np.zeros((4, 3))
    feet[:, :2] = RECT
    feet[[LF, RF], 1] += 0.2
    length = float(feet[LF, 0] - feet[LH, 0])
    assert yaw_from_ipsilateral_feet(feet, 0) == pytest.approx(math.atan2(0.2, length), abs=1e-12)
    assert yaw_from_ipsilateral_feet(feet, 1) == pytest.approx(0.0, abs=1e-12)
    assert yaw_from_ipsilateral_feet(feet, 3) == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("yaw", [0.0, -0.785, 2.0])
def test_yaw_from_ipsilateral_feet_taken_from_their_origins_ignores_the_com_path(yaw: float) -> None:
    """A diagonal crawl: each foot planned at the same place of a rectangle turned by ``yaw`` about the CoM of
    its own lift-off, the CoM having moved 0.06 m along and 0.06 m across the heading between lift-offs (in
    the order RH, RF, LH, LF). The lines through the feet themselves tilt by the CoM's path across them; taken
    from their origins the rule gives ``yaw`` back, in every quadrant."""
    step = _rot2(yaw) @ np.array([0.06, 0.06])
    origins = np.zeros((4, 2))
    for n, leg in enumerate((RH, RF, LH, LF)):
        origins[leg] = np.array([1.0, -2.0]) + n * step
    feet = np.zeros((4, 3))
    feet[:, :2] = RECT @ _rot2(yaw).T + origins
    assert abs(math.remainder(yaw_from_ipsilateral_feet(feet) - yaw, 2 * math.pi)) > math.radians(3.0)
    for quadrant in range(4):
        got = yaw_from_ipsilateral_feet(feet, quadrant, origins)
        assert math.remainder(got - yaw, 2 * math.pi) == pytest.approx(0.0, abs=1e-12)


def test_yaw_from_ipsilateral_feet_from_their_origins_still_sees_a_foot_moved() -> None:
    """A forward crawl's feet, each planned at its place of the rectangle from the CoM of its own lift-off (0.08 m
    apart along X, in the order RH, RF, LH, LF), with LF set 0.1 m left of its planned place: taken from their
    origins, the rule answers as the paper's does for that foot moved off a plain rectangle; through the feet
    themselves, the CoM's path lengthens the lines and the answer differs."""
    origins = np.array([[0.5, 0.2]] * 4)
    for n, leg in enumerate((RH, RF, LH, LF)):
        origins[leg, 0] += 0.08 * n
    feet = np.zeros((4, 3))
    feet[:, :2] = RECT + origins
    feet[LF, 1] += 0.1
    moved = np.zeros((4, 3))
    moved[:, :2] = RECT
    moved[LF, 1] += 0.1
    expected = math.atan2(0.1, 4 * HALF_L)
    assert yaw_from_ipsilateral_feet(moved) == pytest.approx(expected, abs=1e-12)
    assert yaw_from_ipsilateral_feet(feet, 0, origins) == pytest.approx(expected, abs=1e-12)
    assert abs(yaw_from_ipsilateral_feet(feet) - expected) > 1e-3


def test_yaw_from_ipsilateral_feet_averages_the_two_sides() -> None:
    """Left line heading +a, right line heading -a (same length): the average line heads along X."""
    a = 0.2
    L = 0.74
    feet = np.zeros((4, 3))
    feet[LH, :2] = [0.0, 0.3]
    feet[LF, :2] = feet[LH, :2] + L * np.array([np.cos(a), np.sin(a)])
    feet[RH, :2] = [0.0, -0.3]
    feet[RF, :2] = feet[RH, :2] + L * np.array([np.cos(-a), np.sin(-a)])
    assert yaw_from_ipsilateral_feet(feet) == pytest.approx(0.0, abs=1e-12)


# -- eq. (1) robot height -----------------------------------------------------------------------------------
def test_robot_height_closed_form() -> None:
    n = np.array([0.2, -0.1, 1.0])
    n /= np.linalg.norm(n)
    com = np.array([0.3, 0.2, 0.9])
    h = 0.55
    # feet on the plane n.(x - (com - h n)) = 0, scattered over it
    t1 = np.cross(n, [1.0, 0.0, 0.0])
    t1 /= np.linalg.norm(t1)
    t2 = np.cross(n, t1)
    base = com - h * n
    feet = np.array([base + u * t1 + v * t2 for u, v in [(0.4, 0.3), (0.4, -0.3), (-0.4, 0.35), (-0.35, -0.3)]])
    assert robot_height(feet, com, n) == pytest.approx(h, abs=1e-12)
    # mean of the per-foot distances when the feet are not coplanar
    feet2 = feet + np.outer([0.01, -0.02, 0.03, 0.0], n)
    assert robot_height(feet2, com, n) == pytest.approx(h - 0.005, abs=1e-12)
    # flat ground: the CoM height above the feet's mean height
    flat = np.array([[0.4, 0.3, 0.02], [0.4, -0.3, 0.0], [-0.4, 0.3, 0.0], [-0.4, -0.3, -0.02]])
    assert robot_height(flat, np.array([0.0, 0.0, 0.6]), np.array([0.0, 0.0, 1.0])) == pytest.approx(0.6)


# -- eq. (2) CoM target on a slope ----------------------------------------------------------------------------
@pytest.mark.parametrize(("slope_x_deg", "slope_y_deg"), [(0.0, 0.0), (20.0, 0.0), (22.0, -8.0), (0.0, 15.0)])
def test_com_target_on_slope_is_height_above_the_plane(slope_x_deg: float, slope_y_deg: float) -> None:
    gx, gy = np.tan(np.radians(slope_x_deg)), np.tan(np.radians(slope_y_deg))
    z0 = 0.17

    def plane_z(x: float, y: float) -> float:
        return z0 + gx * x + gy * y

    pts = np.array([[x, y, plane_z(x, y)] for x, y in [(0.4, 0.3), (0.4, -0.3), (-0.4, 0.3), (-0.4, -0.3)]])
    fit = vertical_fit(pts)
    assert fit.rank_ok
    n_true = np.array([-gx, -gy, 1.0]) / np.linalg.norm([-gx, -gy, 1.0])
    np.testing.assert_allclose(fit.normal, n_true, atol=1e-12)
    h = 0.6
    xy = np.array([0.12, -0.05])
    c = com_target_on_slope(xy, fit, h)
    np.testing.assert_allclose(c[:2], xy, atol=0)  # straight above the projected target
    cos_alpha = n_true[2]
    # eq. (2): h / cos(alpha) vertically above the plane ...
    assert c[2] - plane_z(*xy) == pytest.approx(h / cos_alpha, abs=1e-12)
    # ... which is a perpendicular distance of h (the n-component of the vertical offset)
    assert (c - pts[0]) @ n_true == pytest.approx(h, abs=1e-12)


def _targets_over_a_cycle(plane, feet: np.ndarray, h: float = 0.52, d: float = 0.06) -> np.ndarray:
    """CoM targets (4, 3) of the four body motions of a crawl cycle (swing RH, RF, LH, LF) on ``plane``."""
    return np.array(
        [com_target_on_slope(support_triangle_target(feet[:, :2], leg, d), plane, h) for leg in (RH, RF, LH, LF)]
    )


def test_com_targets_with_one_foot_on_a_pallet_are_level_with_the_smart_plane() -> None:
    """Section VI-C: with LF on a pallet the plain fit's tilted plane moves the CoM up and down between the
    support triangles; the smart estimator's plane keeps every target at one height, the feet's mean + h_r."""
    pallet, h = 0.10, 0.52
    feet = np.column_stack([RECT, np.zeros(4)])
    feet[LF, 2] = pallet
    plain = _targets_over_a_cycle(vertical_fit(feet), feet, h)
    smart = _targets_over_a_cycle(SmartTerrainEstimator().update(feet), feet, h)
    np.testing.assert_allclose(smart[:, :2], plain[:, :2], atol=0)  # the same projected targets (Fig. 6)
    assert np.ptp(plain[:, 2]) > 0.01  # [m] the up-and-down of the plain fit (HyQ's run: 1.2 cm)
    assert np.ptp(smart[:, 2]) < 1e-3  # [m]
    # the level plane passes through the feet's mean: the one-off rise of h/4 that both estimators make
    np.testing.assert_allclose(smart[:, 2], pallet / 4 + h, atol=1e-3)
    assert np.mean(plain[:, 2]) == pytest.approx(pallet / 4 + h, abs=5e-3)  # + h (1/cos(alpha) - 1), eq. (2)


# -- Euler-rate kinematics ------------------------------------------------------------------------------------
def test_euler_rates_to_omega_against_finite_differences() -> None:
    rng = np.random.default_rng(7)
    h = 1e-6
    for _ in range(20):
        rpy = rng.uniform([-0.6, -0.6, -np.pi], [0.6, 0.6, np.pi])
        rpy_dot = rng.normal(size=3)
        R = rpy_to_matrix_zyx(*rpy)
        Rdot = (rpy_to_matrix_zyx(*(rpy + h * rpy_dot)) - rpy_to_matrix_zyx(*(rpy - h * rpy_dot))) / (2 * h)
        W = Rdot @ R.T  # omega_hat in the world frame
        omega_fd = np.array([W[2, 1], W[0, 2], W[1, 0]])
        np.testing.assert_allclose(W + W.T, 0.0, atol=1e-8)
        np.testing.assert_allclose(euler_rates_to_omega(rpy, rpy_dot), omega_fd, atol=1e-7)


def test_euler_to_omega_dot_is_the_derivative_of_omega() -> None:
    """d/dt omega(rpy(t), rpy_dot(t)) by central differences along rpy(t) = rpy + rd t + rdd t^2 / 2."""
    rng = np.random.default_rng(8)
    h = 1e-6
    for _ in range(20):
        rpy = rng.uniform([-0.6, -0.6, -np.pi], [0.6, 0.6, np.pi])
        rd, rdd = rng.normal(size=3), rng.normal(size=3)

        w_plus, w_minus = (euler_rates_to_omega(rpy + rd * t + 0.5 * rdd * t * t, rd + rdd * t) for t in (h, -h))
        fd = (w_plus - w_minus) / (2 * h)
        np.testing.assert_allclose(euler_to_omega_dot(rpy, rd, rdd), fd, atol=1e-6)


def test_euler_rates_to_omega_pure_yaw_rate() -> None:
    w = euler_rates_to_omega(np.array([0.3, -0.2, 1.0]), np.array([0.0, 0.0, 0.7]))
    np.testing.assert_allclose(w, [0.0, 0.0, 0.7], atol=1e-15)


# -- BodyMotion ---------------------------------------------------------------------------------------------
COM0 = np.array([0.1, -0.05, 0.62])
COM1 = np.array([0.18, 0.02, 0.60])
RPY0 = np.array([0.02, -0.03, 0.3])
RPY1 = np.array([-0.05, 0.1, 0.45])
T = 1.6  # [s]


def test_body_motion_plan_boundaries() -> None:
    bm = BodyMotion.plan(COM0, RPY0, COM1, RPY1, T)
    c, cd, cdd, R, w, wd = bm.reference(0.0)
    np.testing.assert_allclose(c, COM0, atol=1e-12)
    np.testing.assert_allclose(R, rpy_to_matrix_zyx(*RPY0), atol=1e-12)
    for v in (cd, cdd, w, wd):
        np.testing.assert_allclose(v, 0.0, atol=1e-12)
    c, cd, cdd, R, w, wd = bm.reference(T)
    np.testing.assert_allclose(c, COM1, atol=1e-12)
    np.testing.assert_allclose(matrix_to_rpy(R), RPY1, atol=1e-12)
    for v in (cd, cdd, w, wd):
        np.testing.assert_allclose(v, 0.0, atol=1e-10)
    # midway: a rest-to-rest quintic is half-way at T/2, with peak speed 15/8 * delta / T
    c, cd, *_ = bm.reference(T / 2)
    np.testing.assert_allclose(c, 0.5 * (COM0 + COM1), atol=1e-12)
    np.testing.assert_allclose(cd, 15.0 / 8.0 * (COM1 - COM0) / T, atol=1e-12)


def test_body_motion_velocity_is_derivative_of_position() -> None:
    bm = BodyMotion.plan(COM0, RPY0, COM1, RPY1, T)
    h = 1e-6
    for t in (0.2, 0.7, 1.1):
        c_p, c_m = bm.reference(t + h)[0], bm.reference(t - h)[0]
        np.testing.assert_allclose(bm.reference(t)[1], (c_p - c_m) / (2 * h), atol=1e-7)
        R, w = bm.reference(t)[3], bm.reference(t)[4]
        W = (bm.reference(t + h)[3] - bm.reference(t - h)[3]) / (2 * h) @ R.T
        np.testing.assert_allclose(w, [W[2, 1], W[0, 2], W[1, 0]], atol=1e-7)


@pytest.mark.parametrize(("yaw_now", "yaw_target"), [(3.1, -3.1), (-3.1, 3.1), (0.1, 2 * np.pi - 0.1)])
def test_body_motion_yaw_takes_the_short_way_round(yaw_now: float, yaw_target: float) -> None:
    short = (yaw_target - yaw_now + np.pi) % (2 * np.pi) - np.pi  # the signed short way
    assert abs(short) < 0.21
    bm = BodyMotion.plan(COM0, np.array([0.0, 0.0, yaw_now]), COM1, np.array([0.0, 0.0, yaw_target]), T)
    yaws = np.array([bm.rpy.eval(t)[0][2] for t in np.linspace(0, T, 41)])
    assert yaws[-1] - yaws[0] == pytest.approx(short, abs=1e-12)
    assert np.max(np.abs(yaws - yaw_now)) <= abs(short) + 1e-12  # never swings the long way
    R_end = bm.reference(T)[3]
    np.testing.assert_allclose(R_end, rpy_to_matrix_zyx(0.0, 0.0, yaw_target), atol=1e-12)


def test_body_motion_plan_does_not_modify_its_inputs() -> None:
    rpy1 = RPY1.copy()
    rpy1[2] = 3.0
    keep = rpy1.copy()
    BodyMotion.plan(COM0, np.array([0.0, 0.0, -3.0]), COM1, rpy1, T)
    np.testing.assert_array_equal(rpy1, keep)


@pytest.mark.parametrize(("t_now", "T_new"), [(0.3, 1.0), (0.5, 2.4), (0.8, 1.6)])
def test_body_motion_reschedule_passes_through_the_current_point(t_now: float, T_new: float) -> None:
    bm = BodyMotion.plan(COM0, RPY0, COM1, RPY1, T)
    c_before, _, _, R_before, *_ = bm.reference(t_now)
    rpy_before = bm.rpy.eval(t_now)[0]
    bm.reschedule(t_now, T_new)
    c_after, _, _, R_after, *_ = bm.reference(t_now)
    assert np.linalg.norm(c_after - c_before) < 1e-9
    assert np.linalg.norm(bm.rpy.eval(t_now)[0] - rpy_before) < 1e-9
    np.testing.assert_allclose(R_after, R_before, atol=1e-9)
    # the new end is the same target, reached at the new duration, at rest
    c, cd, _, R, w, _ = bm.reference(T_new)
    np.testing.assert_allclose(c, COM1, atol=1e-9)
    np.testing.assert_allclose(matrix_to_rpy(R), RPY1, atol=1e-9)
    np.testing.assert_allclose(cd, 0.0, atol=1e-9)
    np.testing.assert_allclose(w, 0.0, atol=1e-9)
    assert bm.com.duration == T_new and bm.rpy.duration == T_new


def test_body_motion_omega_dot_is_the_derivative_of_omega() -> None:
    bm = BodyMotion.plan(COM0, np.zeros(3), COM1, np.array([0.1, 0.3, 1.0]), 1.0)
    h = 1e-6
    for t in (0.2, 0.5, 0.8):
        fd = (bm.reference(t + h)[4] - bm.reference(t - h)[4]) / (2 * h)
        np.testing.assert_allclose(bm.reference(t)[5], fd, atol=1e-5)


# -- friction-limited timing of the body motion (ours) ------------------------------------------------------


def _inside_cone(force: np.ndarray, normal: np.ndarray, mu: float, tol: float = 1e-9) -> bool:
    fn = float(force @ normal)
    ft = force - fn * normal
    return fn >= -tol and float(np.linalg.norm(ft)) <= mu * fn + tol


def test_friction_limited_acceleration_closed_forms() -> None:
    g = GRAVITY
    assert friction_limited_acceleration(np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0]), 0.5) == pytest.approx(
        0.5 * g, rel=1e-12
    )
    for alpha_deg in (5.0, 15.0, 22.0, 30.0):
        a = np.radians(alpha_deg)
        normal = np.array([-np.sin(a), 0.0, np.cos(a)])  # a slope rising along +x
        fall_line = np.array([np.cos(a), 0.0, np.sin(a)])
        expected = max(g * (0.8 * np.cos(a) - np.sin(a)), 0.0)
        assert friction_limited_acceleration(fall_line, normal, 0.8) == pytest.approx(expected, rel=1e-9, abs=1e-12)
    # straight up: bounded by the normal force vanishing at lam = -g
    assert friction_limited_acceleration(np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, 1.0]), 0.8) == pytest.approx(g)
    # a slope steeper than the cone: nothing is safe
    steep = np.radians(45.0)
    assert (
        friction_limited_acceleration(np.array([1.0, 0.0, 0.0]), np.array([-np.sin(steep), 0.0, np.cos(steep)]), 0.8)
        == 0.0
    )


def test_friction_limited_duration_keeps_the_quintic_inside_the_cone() -> None:
    """Random moves, slopes and mu: the rest-to-rest quintic of the returned duration keeps m (g e_z + a(t))
    inside the cone at every sample, and 3 % faster it leaves it (the bound is tight) unless the nominal
    duration ruled."""
    rng = np.random.default_rng(7)
    tight = 0
    for _ in range(200):
        tilt = rng.uniform(0.0, np.radians(25.0))
        azimuth = rng.uniform(-np.pi, np.pi)
        normal = np.array([np.sin(tilt) * np.cos(azimuth), np.sin(tilt) * np.sin(azimuth), np.cos(tilt)])
        mu = rng.uniform(0.5, 1.0)
        move = rng.normal(0.0, 0.08, 3) * np.array([1.0, 1.0, 0.3])
        nominal = rng.uniform(0.3, 0.8)
        T = friction_limited_duration(move, normal, mu, nominal)
        assert T >= nominal
        for duration, expect_inside in ((T, True), (0.97 * T, False)):
            q = Quintic.rest_to_rest(np.zeros(3), move, duration)
            inside = all(
                _inside_cone(np.array([0.0, 0.0, GRAVITY]) + q.eval(t)[2], normal, mu, tol=1e-6)
                for t in np.linspace(0.0, duration, 401)
            )
            if expect_inside:
                assert inside, (move, normal, mu, T)
            elif T > nominal and T < 4.0 * nominal:
                assert not inside, (move, normal, mu, T)
                tight += 1
    assert tight > 20  # the random draws exercise the friction bound, not only the nominal duration
