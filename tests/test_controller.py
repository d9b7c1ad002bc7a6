"""Trunk controller (desired wrench, GRF distribution, feed-forward torques), GRF estimation from joint
torques, rotations, support-polygon margins and ControllerParams, against closed forms."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from quadcrawl.config import SIM_DT, ControllerParams
from quadcrawl.control.grf_qp import contact_frame
from quadcrawl.control.trunk import GRAVITY, TrunkController
from quadcrawl.errors import ConfigError, QuadcrawlError
from quadcrawl.estimation.contact import contact_flags, estimate_grf
from quadcrawl.interface import TrunkReference
from quadcrawl.mathx.polygon import stability_margin
from quadcrawl.mathx.rotations import (
    matrix_to_rpy,
    quat_xyzw_to_matrix,
    rotation_error,
    rpy_to_matrix_zyx,
    skew,
)

MASS = 86.774  # [kg] HyQ
INERTIA = np.diag([4.0, 10.0, 12.0])  # [kg m^2] a plausible centroidal inertia
# HyQ's default stance, feet relative to the CoM [m] (world = base aligned)
FEET_REL_COM = np.array(
    [[0.371, 0.329, -0.60], [0.371, -0.329, -0.60], [-0.371, 0.329, -0.60], [-0.371, -0.329, -0.60]]
)
UP = np.tile([0.0, 0.0, 1.0], (4, 1))


def reference(com=(0.0, 0.0, 0.6), R=None) -> TrunkReference:
    return TrunkReference(
        com_pos=np.array(com, dtype=float),
        com_vel=np.zeros(3),
        com_acc=np.zeros(3),
        R_des=np.eye(3) if R is None else R,
        omega=np.zeros(3),
        omega_dot=np.zeros(3),
    )


def rot_z(angle: float) -> np.ndarray:
    return pin.exp3(np.array([0.0, 0.0, angle]))


@pytest.fixture(scope="module")
def trunk() -> TrunkController:
    params = ControllerParams(kp_com=(1000.0, 2000.0, 3000.0), kd_com=(100.0, 200.0, 300.0))
    return TrunkController(params, MASS, INERTIA)


# -- desired wrench -------------------------------------------------------------------------------------
def test_wrench_at_the_reference_is_gravity_compensation(trunk) -> None:
    ref = reference()
    w = trunk.desired_wrench(ref, ref.com_pos.copy(), np.zeros(3), np.eye(3), np.zeros(3))
    np.testing.assert_allclose(w, [0.0, 0.0, MASS * GRAVITY, 0.0, 0.0, 0.0], atol=1e-12)
    assert GRAVITY == pytest.approx(9.81)


def test_wrench_com_error_gives_kp_force(trunk) -> None:
    ref = reference()
    e = np.array([0.01, -0.02, 0.005])
    w = trunk.desired_wrench(ref, ref.com_pos - e, np.zeros(3), np.eye(3), np.zeros(3))
    np.testing.assert_allclose(w[:3], np.array([1000.0, 2000.0, 3000.0]) * e + [0, 0, MASS * GRAVITY])
    np.testing.assert_allclose(w[3:], 0.0, atol=1e-12)


def test_wrench_velocity_error_acceleration_and_external_wrench(trunk) -> None:
    ref = reference()
    ref.com_vel = np.array([0.1, 0.0, 0.0])
    ref.com_acc = np.array([0.0, 0.5, 0.0])
    ref.omega_dot = np.array([0.0, 0.0, 2.0])
    vel = np.array([0.0, 0.0, -0.2])
    w_ext = np.array([10.0, 0.0, 0.0, 0.0, 1.0, 0.0])
    w = trunk.desired_wrench(ref, ref.com_pos.copy(), vel, np.eye(3), np.zeros(3), external_wrench=w_ext)
    expected_f = np.array([100.0 * 0.1, MASS * 0.5, 300.0 * 0.2 + MASS * GRAVITY]) - w_ext[:3]
    np.testing.assert_allclose(w[:3], expected_f, atol=1e-9)
    np.testing.assert_allclose(w[3:], INERTIA @ [0, 0, 2.0] - w_ext[3:], atol=1e-9)


def test_wrench_orientation_error_about_z(trunk) -> None:
    angle = 0.05  # [rad]
    ref = reference(R=rot_z(angle))
    w = trunk.desired_wrench(ref, ref.com_pos.copy(), np.zeros(3), np.eye(3), np.zeros(3))
    np.testing.assert_allclose(w[3:], [0.0, 0.0, 1000.0 * angle], atol=1e-9)
    # the error is relative: the trunk yawed by the same angle is at the reference
    w = trunk.desired_wrench(ref, ref.com_pos.copy(), np.zeros(3), rot_z(angle), np.zeros(3))
    np.testing.assert_allclose(w[3:], 0.0, atol=1e-9)
    # angular velocity error gives Kd_ori
    w = trunk.desired_wrench(ref, ref.com_pos.copy(), np.zeros(3), rot_z(angle), np.array([0.0, 0.1, 0.0]))
    np.testing.assert_allclose(w[3:], [0.0, -100.0 * 0.1, 0.0], atol=1e-9)


# -- GRF distribution -----------------------------------------------------------------------------------
def check_constraints(grf: np.ndarray, normals: np.ndarray, mu: float, f_min, f_max, tol=1e-6) -> None:
    for i in range(grf.shape[0]):
        frame = contact_frame(normals[i])
        t1, t2, n = frame[:, 0], frame[:, 1], frame[:, 2]
        fn = n @ grf[i]
        assert f_min[i] - tol <= fn <= f_max[i] + tol, (i, fn)
        assert abs(t1 @ grf[i]) <= mu * fn + tol, (i, grf[i])
        assert abs(t2 @ grf[i]) <= mu * fn + tol, (i, grf[i])


def test_distribute_weight_over_four_feet(trunk) -> None:
    w = np.array([0.0, 0.0, MASS * GRAVITY, 0.0, 0.0, 0.0])
    grf, status = trunk.distribute(w, FEET_REL_COM, np.ones(4, bool), UP, np.ones(4))
    assert status == "optimal"
    p = trunk.params
    np.testing.assert_allclose(grf.sum(axis=0), w[:3], atol=1e-2 * MASS * GRAVITY)
    torque = np.sum(np.cross(FEET_REL_COM, grf), axis=0)
    np.testing.assert_allclose(torque, 0.0, atol=1.0)
    check_constraints(grf, UP, p.friction_mu, np.full(4, p.f_min_n), np.full(4, p.f_max_n))
    # symmetric stance, symmetric load
    np.testing.assert_allclose(grf[:, 2], MASS * GRAVITY / 4, rtol=1e-3)


def test_distribute_with_lateral_force_and_tilted_normals(trunk) -> None:
    """A sideways force beyond what friction allows is clipped at the pyramid; constraints always hold."""
    normals = np.array([[0.1, 0.0, 1.0], [0.0, 0.2, 1.0], [-0.1, 0.1, 1.0], [0.0, 0.0, 1.0]])
    normals /= np.linalg.norm(normals, axis=1)[:, None]
    w = np.array([600.0, -300.0, MASS * GRAVITY, 5.0, -10.0, 20.0])
    grf, status = trunk.distribute(w, FEET_REL_COM, np.ones(4, bool), normals, np.ones(4), mu=0.5)
    assert status == "optimal"
    check_constraints(grf, normals, 0.5, np.full(4, 10.0), np.full(4, 1500.0))
    assert np.all(np.isfinite(grf))


def test_distributed_forces_lie_inside_the_circular_friction_cone(trunk) -> None:
    """The QP's pyramid is the one inscribed in the cone |f_t| <= mu f_n: with wrenches that push the
    feet to their friction limit in every horizontal direction, no force leaves the (circular) cone, and
    the diagonal ones reach it (the pyramid is not needlessly small)."""
    mu = 0.6
    reached = 0.0
    for angle in np.linspace(0.0, 2 * np.pi, 16, endpoint=False):
        f_xy = 2000.0 * np.array([np.cos(angle), np.sin(angle)])  # far beyond what friction holds
        w = np.array([f_xy[0], f_xy[1], MASS * GRAVITY, 0.0, 0.0, 0.0])
        grf, status = trunk.distribute(w, FEET_REL_COM, np.ones(4, bool), UP, np.ones(4), mu=mu)
        assert status == "optimal"
        ratio = np.linalg.norm(grf[:, :2], axis=1) / grf[:, 2]
        assert np.all(ratio <= mu + 1e-6), (angle, ratio)
        reached = max(reached, float(ratio.max()))
    assert reached > 0.99 * mu


def test_leg_with_load_scale_zero_gets_no_force(trunk) -> None:
    com_shift = np.array([0.08, 0.08, 0.0])  # CoM inside the triangle of LF, RF, LH
    feet = FEET_REL_COM - com_shift
    w = np.array([0.0, 0.0, MASS * GRAVITY, 0.0, 0.0, 0.0])
    scale = np.array([1.0, 1.0, 1.0, 0.0])
    grf, status = trunk.distribute(w, feet, np.ones(4, bool), UP, scale)
    assert status == "optimal"
    np.testing.assert_array_equal(grf[3], 0.0)
    np.testing.assert_allclose(grf.sum(axis=0), w[:3], atol=1e-2 * MASS * GRAVITY)
    check_constraints(grf[:3], UP[:3], 0.8, np.full(3, 10.0), np.full(3, 1500.0))
    # a half-loaded leg is bounded by half of f_max
    grf, _ = trunk.distribute(
        np.array([0, 0, 5000.0, 0, 0, 0]), FEET_REL_COM, np.ones(4, bool), UP, np.array([1.0, 1.0, 1.0, 0.1])
    )
    assert grf[3, 2] <= 0.1 * 1500.0 + 1e-6


def test_swing_leg_gets_no_force(trunk) -> None:
    stance = np.array([True, True, False, True])
    grf, _ = trunk.distribute(np.array([0, 0, MASS * GRAVITY, 0, 0, 0]), FEET_REL_COM, stance, UP, np.ones(4))
    np.testing.assert_array_equal(grf[2], 0.0)
    grf, status = trunk.distribute(np.zeros(6), FEET_REL_COM, np.zeros(4, bool), UP, np.ones(4))
    assert status == "no_contacts"
    np.testing.assert_array_equal(grf, 0.0)


def test_feedforward_torques_closed_form() -> None:
    rng = np.random.default_rng(0)
    J = rng.normal(size=(4, 3, 3))
    f = rng.normal(size=(4, 3)) * 100
    g = rng.normal(size=12) * 10
    tau = TrunkController.feedforward_torques(J, f, g)
    expected = np.concatenate([g[3 * i : 3 * i + 3] - J[i].T @ f[i] for i in range(4)])
    np.testing.assert_allclose(tau, expected, atol=1e-10)


# -- GRF estimation and contact flags ------------------------------------------------------------------
def test_estimate_grf_inverts_the_static_relation() -> None:
    rng = np.random.default_rng(1)
    for _ in range(20):
        J = rng.normal(size=(4, 3, 3)) + 2 * np.eye(3)
        f = rng.normal(size=(4, 3)) * 200
        g = rng.normal(size=12) * 10
        tau = TrunkController.feedforward_torques(J, f, g)  # tau = g - J^T f
        np.testing.assert_allclose(estimate_grf(J, tau, g), f, atol=1e-8)


def test_contact_flags_threshold() -> None:
    grf = np.array([[0.0, 0.0, 49.9], [0.0, 0.0, 50.1], [100.0, 0.0, 0.0], [0.0, 0.0, -200.0]])
    np.testing.assert_array_equal(contact_flags(grf, UP, 50.0), [False, True, False, False])
    side = np.tile([1.0, 0.0, 0.0], (4, 1))  # along a wall normal the third force counts
    np.testing.assert_array_equal(contact_flags(grf, side, 50.0), [False, False, True, False])


# -- rotations --------------------------------------------------------------------------------------------
def _elementary(axis: int, a: float) -> np.ndarray:
    v = np.zeros(3)
    v[axis] = a
    return pin.exp3(v)


def test_rpy_round_trip_and_composition() -> None:
    rng = np.random.default_rng(2)
    for _ in range(100):
        r, p, y = rng.uniform(-np.pi, np.pi), rng.uniform(-1.5, 1.5), rng.uniform(-np.pi, np.pi)
        R = rpy_to_matrix_zyx(r, p, y)
        np.testing.assert_allclose(R, _elementary(2, y) @ _elementary(1, p) @ _elementary(0, r), atol=1e-12)
        np.testing.assert_allclose(matrix_to_rpy(R), [r, p, y], atol=1e-9)
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)


def test_quaternion_to_matrix_agrees_with_pinocchio() -> None:
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        R_pin = pin.Quaternion(q[3], q[0], q[1], q[2]).toRotationMatrix()  # (w, x, y, z) constructor
        np.testing.assert_allclose(quat_xyzw_to_matrix(q), R_pin, atol=1e-12)


def test_rotation_error_small_rotations() -> None:
    rng = np.random.default_rng(4)
    for _ in range(50):
        w = rng.normal(size=3)
        w *= rng.uniform(1e-4, 0.5) / np.linalg.norm(w)
        R = pin.exp3(rng.normal(size=3))
        np.testing.assert_allclose(rotation_error(pin.exp3(w) @ R, R), w, atol=1e-10)
    np.testing.assert_allclose(rotation_error(np.eye(3), np.eye(3)), 0.0, atol=1e-15)
    tiny = np.array([1e-8, -2e-8, 3e-8])
    np.testing.assert_allclose(rotation_error(pin.exp3(tiny), np.eye(3)), tiny, atol=1e-14)


def _rotation_distance(e: np.ndarray, R: np.ndarray) -> float:
    """Angle [rad] between the rotation exp(e) and R (sign-safe at pi, where e and -e are the same)."""
    return float(np.linalg.norm(pin.log3(pin.exp3(e).T @ R)))


def test_rotation_error_axis_aligned_half_turn() -> None:
    e = rotation_error(np.diag([-1.0, -1.0, 1.0]), np.eye(3))
    assert abs(e[2]) == pytest.approx(np.pi, abs=1e-12)
    np.testing.assert_allclose(e[:2], 0.0, atol=1e-12)


@pytest.mark.parametrize("gap", [1e-4, 1e-3, 0.1])
def test_rotation_error_close_to_pi(gap: float) -> None:
    """Angles pi - gap about random axes: the error vector is (pi - gap) * axis."""
    rng = np.random.default_rng(5)
    for _ in range(200):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        R = pin.exp3((np.pi - gap) * axis)
        e = rotation_error(R, np.eye(3))
        assert _rotation_distance(e, R) < 1e-6
        np.testing.assert_allclose(e, (np.pi - gap) * axis, atol=1e-6)


@pytest.mark.parametrize("gap", [0.0, 1e-9, 1e-7, 1e-6])
def test_rotation_error_at_and_within_1e6_of_pi(gap: float) -> None:
    """Regression: the arccos-of-the-trace version lost the rotation here (a half turn about
    (-0.262, -0.903, -0.341) gave a 1.1e-7 rad error vector instead of pi)."""
    rng = np.random.default_rng(5)
    worst = 0.0
    for _ in range(200):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        R = pin.exp3((np.pi - gap) * axis)
        worst = max(worst, _rotation_distance(rotation_error(R, np.eye(3)), R))
    assert worst < 1e-6, f"exp(rotation_error) is {worst:.3g} rad away from the rotation"


def test_skew_is_the_cross_product() -> None:
    rng = np.random.default_rng(6)
    for _ in range(20):
        v, w = rng.normal(size=3), rng.normal(size=3)
        np.testing.assert_allclose(skew(v) @ w, np.cross(v, w), atol=1e-12)
        np.testing.assert_allclose(skew(v), -skew(v).T, atol=0)


# -- stability margin ------------------------------------------------------------------------------------
SQUARE = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])


def test_margin_unit_square() -> None:
    assert stability_margin(np.array([0.5, 0.5]), SQUARE) == pytest.approx(0.5, abs=1e-12)
    assert stability_margin(np.array([0.2, 0.5]), SQUARE[[2, 0, 3, 1]]) == pytest.approx(0.2, abs=1e-12)
    assert stability_margin(np.array([2.0, 0.5]), SQUARE) == pytest.approx(-1.0, abs=1e-12)
    assert stability_margin(np.array([2.0, 2.0]), SQUARE) == pytest.approx(-np.sqrt(2.0), abs=1e-12)
    assert stability_margin(np.array([1.0, 0.5]), SQUARE) == pytest.approx(0.0, abs=1e-12)
    # 3D feet and a 3D point: only x, y count
    feet3 = np.column_stack([SQUARE, [0.1, -0.2, 0.3, 0.0]])
    assert stability_margin(np.array([0.5, 0.5, 7.0]), feet3) == pytest.approx(0.5, abs=1e-12)


def test_margin_triangle_closed_form() -> None:
    tri = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    r = (2.0 - np.sqrt(2.0)) / 2.0  # inradius of the right isosceles triangle with legs 1
    assert stability_margin(np.array([r, r]), tri) == pytest.approx(r, abs=1e-12)
    assert stability_margin(np.array([0.2, 0.1]), tri) == pytest.approx(0.1, abs=1e-12)
    p = np.array([0.45, 0.45])
    assert stability_margin(p, tri) == pytest.approx((1 - 0.9) / np.sqrt(2.0), abs=1e-12)
    assert stability_margin(np.array([1.0, 1.0]), tri) == pytest.approx(-np.sqrt(2.0) / 2, abs=1e-12)


def test_margin_collinear_feet_is_not_positive() -> None:
    line = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    assert stability_margin(np.array([1.0, 0.0]), line) <= 0.0
    assert stability_margin(np.array([0.5, 0.0]), line) <= 0.0
    assert stability_margin(np.array([1.0, 1.0]), line) == pytest.approx(-1.0, abs=1e-12)
    assert stability_margin(np.array([3.0, 0.0]), line) == pytest.approx(-1.0, abs=1e-12)


# -- ControllerParams ---------------------------------------------------------------------------------------
def test_params_defaults() -> None:
    p = ControllerParams()
    assert p.kp_joint == 400.0 and p.kd_joint == 6.0
    assert p.kp_com == (2000.0,) * 3 and p.kd_com == (200.0,) * 3
    assert p.kp_ori == (1000.0,) * 3 and p.kd_ori == (100.0,) * 3
    assert p.contact_threshold_n == 50.0
    assert p.trunk_rate_hz == 250.0 and p.decimation == 4
    assert SIM_DT == 0.001


def test_params_from_table_overrides_and_coercion() -> None:
    p = ControllerParams.from_table({"kp_joint": 300, "kp_com": 1500, "kd_ori": [1, 2, 3], "trunk_rate_hz": 500})
    assert p.kp_joint == 300.0 and isinstance(p.kp_joint, float)
    assert p.kp_com == (1500.0, 1500.0, 1500.0)
    assert p.kd_ori == (1.0, 2.0, 3.0)
    assert p.decimation == 2
    assert p.kd_joint == 6.0  # untouched
    assert ControllerParams.from_table(None) == ControllerParams()
    assert ControllerParams.from_table({}) == ControllerParams()
    assert ControllerParams.from_table({"leg_gravity_compensation": False}).leg_gravity_compensation is False


@pytest.mark.parametrize(
    ("table", "field"),
    [
        ({"kp_jiont": 1.0}, "kp_jiont"),
        ({"kp_joint": "high"}, "kp_joint"),
        ({"kp_joint": True}, "kp_joint"),
        ({"kp_joint": -1.0}, "kp_joint"),
        ({"kd_joint": -0.1}, "kd_joint"),
        ({"kp_com": [1.0, -2.0, 3.0]}, "kp_com"),
        ({"kp_com": [1.0, 2.0]}, "kp_com"),
        ({"trunk_rate_hz": 300.0}, "trunk_rate_hz"),
        ({"trunk_rate_hz": 2000.0}, "trunk_rate_hz"),
        ({"leg_gravity_compensation": 1}, "leg_gravity_compensation"),
        ({"qp_solver": "cvxpy"}, "qp_solver"),
        ({"f_min_n": 2000.0}, "f_min_n"),
    ],
)
def test_params_bad_values_name_the_field(table, field) -> None:
    with pytest.raises(ConfigError, match=rf"controller\.{field}\b"):
        ControllerParams.from_table(table)
    assert issubclass(ConfigError, QuadcrawlError)


def test_params_are_frozen() -> None:
    with pytest.raises(dataclasses.FrozenInstanceError):
        ControllerParams().kp_joint = 1.0  # type: ignore[misc]
