"""Tests of the ground-reaction-force QP (quadcrawl.control.grf_qp)."""

from __future__ import annotations

import importlib.util
import logging
import sys

import numpy as np
import pytest

from quadcrawl.control.grf_qp import (
    GrfQp,
    contact_frame,
    contact_frames,
    friction_constraints,
    wrench_matrix,
)
from quadcrawl.errors import ConfigError

MASS = 85.0  # [kg] HyQ
G = 9.81  # [m/s^2]
FEET_REL_COM = np.array(
    [[0.37, 0.33, -0.55], [0.37, -0.33, -0.55], [-0.37, 0.33, -0.55], [-0.37, -0.33, -0.55]]
)  # [m] LF, RF, LH, RH
Z = np.array([0.0, 0.0, 1.0])
WEIGHT_WRENCH = np.array([0.0, 0.0, MASS * G, 0.0, 0.0, 0.0])  # [N; N m]
WEIGHTS = np.array([1.0, 1.0, 1.0, 10.0, 10.0, 10.0])
ALPHA = 1e-3
RESIDUAL_TOL = 1e-6  # [N]

OPTIONAL_SOLVERS = [
    pytest.param(
        name,
        marks=pytest.mark.skipif(importlib.util.find_spec(name) is None, reason=f"{name} not installed"),
    )
    for name in ("daqp", "proxsuite")
]
ALL_SOLVERS = ["quadprog", *OPTIONAL_SOLVERS]


def _cost(A, f, w_d, s, alpha):
    e = A @ f - w_d
    return e @ (s * e) + alpha * f @ f


def _random_instance(rng, k=4, lateral=30.0):
    r = FEET_REL_COM[:k] + rng.uniform(-0.04, 0.04, size=(k, 3))
    tilt = rng.normal(scale=0.1, size=(k, 3))
    tilt[:, 2] = 1.0
    normals = tilt / np.linalg.norm(tilt, axis=1, keepdims=True)
    w_d = WEIGHT_WRENCH + np.concatenate(
        (rng.normal(scale=lateral, size=2), rng.normal(scale=50.0, size=1), rng.normal(scale=10.0, size=3))
    )
    return r, normals, w_d


# --- contact_frame ---------------------------------------------------------------------------------


EDGE_NORMALS = [
    [0.0, 0.0, 1.0],
    [0.0, 0.0, -1.0],
    [1.0, 0.0, 0.0],
    [-1.0, 0.0, 0.0],
    [0.0, 1.0, 0.0],
    [0.0, -1.0, 0.0],
    [1e-12, -1e-12, -1.0],
    [0.6, 0.0, -0.8],
]


@pytest.mark.parametrize("n", EDGE_NORMALS)
def test_contact_frame_edge_normals(n):
    R = contact_frame(n)
    n_unit = np.asarray(n) / np.linalg.norm(n)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(R[:, 2], n_unit, atol=1e-12)
    np.testing.assert_allclose(np.cross(R[:, 0], R[:, 1]), n_unit, atol=1e-12)


def test_contact_frame_negative_zero_z():
    R = contact_frame([1.0, 0.0, -0.0])
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)


def test_contact_frames_random_orthonormal_right_handed():
    rng = np.random.default_rng(0)
    n = rng.normal(size=(1000, 3)) * rng.uniform(0.1, 10.0, size=(1000, 1))  # not unit on purpose
    R = contact_frames(n)
    n_unit = n / np.linalg.norm(n, axis=1, keepdims=True)
    np.testing.assert_allclose(np.einsum("kji,kjl->kil", R, R), np.broadcast_to(np.eye(3), R.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-12)
    np.testing.assert_allclose(R[:, :, 2], n_unit, atol=1e-12)


def test_contact_frame_rejects_zero_normal():
    with pytest.raises(ValueError):
        contact_frame([0.0, 0.0, 0.0])


# --- wrench_matrix and constraints -------------------------------------------------------------------


@pytest.mark.parametrize("k", [1, 3, 4, 8])
def test_wrench_matrix_closed_form(k):
    rng = np.random.default_rng(k)
    r = rng.normal(size=(k, 3))
    f = rng.normal(scale=100.0, size=(k, 3))
    A = wrench_matrix(r)
    assert A.shape == (6, 3 * k)
    expected = np.concatenate((f.sum(axis=0), np.cross(r, f).sum(axis=0)))
    np.testing.assert_allclose(A @ f.ravel(), expected, rtol=1e-12, atol=1e-9)


def test_friction_constraints_membership():
    """Forces inside the pyramid satisfy C f >= b; forces outside violate at least one row."""
    rng = np.random.default_rng(1)
    k, mu = 4, 0.6
    normals = rng.normal(size=(k, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    C, b = friction_constraints(normals, mu, 5.0, 500.0)
    assert C.shape == (6 * k, 3 * k) and b.shape == (6 * k,)
    R = contact_frames(normals)
    for _ in range(200):
        fn = rng.uniform(5.0, 500.0, size=k)
        tang = rng.uniform(-mu, mu, size=(k, 2)) * fn[:, None]
        local = np.column_stack((tang, fn))
        f_in = np.einsum("kij,kj->ki", R, local).ravel()
        assert np.all(C @ f_in - b >= -1e-9)
        bad = local.copy()
        bad[0, rng.integers(2)] = 1.05 * mu * fn[0] * rng.choice([-1.0, 1.0])  # outside the pyramid
        f_out = np.einsum("kij,kj->ki", R, bad).ravel()
        assert np.any(C @ f_out - b < 0.0)
    too_much = np.einsum("kij,kj->ki", R, np.tile([0.0, 0.0, 600.0], (k, 1))).ravel()
    assert np.any(C @ too_much - b < 0.0)


# --- QP solutions --------------------------------------------------------------------------------------


@pytest.mark.parametrize("solver", ALL_SOLVERS)
def test_weight_only_four_feet(solver):
    qp = GrfQp(solver)
    sol = qp.solve(WEIGHT_WRENCH, FEET_REL_COM, Z, 0.8, 5.0, 2000.0, WEIGHTS, ALPHA)
    assert sol.status == "optimal" and sol.ok
    C, b = friction_constraints(np.tile(Z, (4, 1)), 0.8, 5.0, 2000.0)
    assert np.all(C @ sol.forces.ravel() - b >= -RESIDUAL_TOL)
    # The regularisation pulls the wrench below W_d by about alpha * |f| / S: a few alpha * mg.
    assert np.linalg.norm(sol.wrench_error) <= 10.0 * ALPHA * MASS * G
    np.testing.assert_allclose(sol.forces[:, 2], MASS * G / 4, rtol=1e-3)  # symmetric stance
    np.testing.assert_allclose(sol.wrench, wrench_matrix(FEET_REL_COM) @ sol.forces.ravel(), atol=1e-9)
    np.testing.assert_allclose(sol.wrench_error, sol.wrench - WEIGHT_WRENCH, atol=1e-12)


@pytest.mark.parametrize("solver", ALL_SOLVERS)
@pytest.mark.parametrize("k", [1, 2, 3, 4, 8])
def test_random_instances_feasible_and_optimal(solver, k):
    """Constraint residuals hold, and no feasible random perturbation lowers the cost (optimality)."""
    rng = np.random.default_rng(100 + k)
    qp = GrfQp(solver)
    for _ in range(20):
        if k <= 4:
            r, normals, w_d = _random_instance(rng, k)
        else:
            r = rng.normal(scale=0.4, size=(k, 3))
            normals = np.tile(Z, (k, 1))
            w_d = WEIGHT_WRENCH
        mu = rng.uniform(0.4, 1.0, size=k)
        f_min = rng.uniform(0.0, 10.0, size=k)
        f_max = rng.uniform(200.0, 1000.0, size=k)
        sol = qp.solve(w_d, r, normals, mu, f_min, f_max, WEIGHTS, ALPHA)
        assert sol.status == "optimal"
        C, b = friction_constraints(normals, mu, f_min, f_max)
        f = sol.forces.ravel()
        assert np.min(C @ f - b) >= -RESIDUAL_TOL
        A = wrench_matrix(r)
        cost = _cost(A, f, w_d, WEIGHTS, ALPHA)
        assert sol.cost == pytest.approx(cost, rel=1e-9, abs=1e-9)
        n_better = 0
        for _ in range(200):
            g = f + rng.normal(scale=rng.choice([1e-3, 1e-1, 10.0]), size=f.size)
            if np.min(C @ g - b) >= 0.0 and _cost(A, g, w_d, WEIGHTS, ALPHA) < cost - 1e-7 * (1 + cost):
                n_better += 1
        assert n_better == 0


@pytest.mark.parametrize("solver", OPTIONAL_SOLVERS)
def test_solvers_agree_with_quadprog(solver):
    rng = np.random.default_rng(7)
    ref, other = GrfQp("quadprog"), GrfQp(solver)
    for i in range(100):
        k = 3 + i % 2
        r, normals, w_d = _random_instance(rng, k, lateral=200.0)  # some instances hit the friction cone
        a = ref.solve(w_d, r, normals, 0.8, 5.0, 1500.0, WEIGHTS, ALPHA)
        b = other.solve(w_d, r, normals, 0.8, 5.0, 1500.0, WEIGHTS, ALPHA)
        assert a.status == b.status == "optimal"
        np.testing.assert_allclose(b.forces, a.forces, atol=1e-3)


@pytest.mark.parametrize("solver", ALL_SOLVERS)
def test_friction_cone_active(solver):
    """A lateral force above mu * weight puts every foot on the pyramid edge; residuals still hold."""
    mu = 0.5
    w_d = WEIGHT_WRENCH + np.array([800.0, 0.0, 0.0, 0.0, 0.0, 0.0])  # > mu * m g = 417 N
    sol = GrfQp(solver).solve(w_d, FEET_REL_COM, Z, mu, 0.0, 2000.0, WEIGHTS, ALPHA)
    assert sol.status == "optimal"
    C, b = friction_constraints(np.tile(Z, (4, 1)), mu, 0.0, 2000.0)
    assert np.min(C @ sol.forces.ravel() - b) >= -RESIDUAL_TOL
    f = sol.forces
    np.testing.assert_allclose(f[:, 0], mu * f[:, 2], rtol=1e-5, atol=1e-5)  # t.f = mu n.f (x face)
    assert np.all(f[:, 2] > 10.0)  # every foot loaded (front/hind shares differ: lateral force pitches)
    assert sol.wrench[0] < 800.0 - 100.0  # the demanded lateral force cannot be met


@pytest.mark.parametrize("solver", ALL_SOLVERS)
def test_unloaded_leg_gets_zero_force(solver):
    qp = GrfQp(solver)
    f_max = np.array([1500.0, 1500.0, 0.0, 1500.0])  # LH being unloaded
    f_min = np.array([5.0, 5.0, 0.0, 5.0])
    sol = qp.solve(WEIGHT_WRENCH, FEET_REL_COM, Z, 0.8, f_min, f_max, WEIGHTS, ALPHA)
    assert sol.status == "optimal"
    np.testing.assert_array_equal(sol.forces[2], 0.0)
    assert np.all(sol.forces[[0, 1, 3], 2] >= 5.0 - RESIDUAL_TOL)
    # Ramp: a small f_max bounds the leg's normal force.
    f_max[2] = 20.0
    sol = qp.solve(WEIGHT_WRENCH, FEET_REL_COM, Z, 0.8, f_min, f_max, WEIGHTS, ALPHA)
    assert sol.status == "optimal"
    assert 0.0 <= sol.forces[2, 2] <= 20.0 + RESIDUAL_TOL
    # All legs unloaded.
    sol = qp.solve(WEIGHT_WRENCH, FEET_REL_COM, Z, 0.8, 0.0, 0.0, WEIGHTS, ALPHA)
    assert sol.status == "optimal"
    np.testing.assert_array_equal(sol.forces, 0.0)


@pytest.mark.parametrize("solver", ALL_SOLVERS)
def test_no_contacts(solver):
    sol = GrfQp(solver).solve(WEIGHT_WRENCH, np.zeros((0, 3)), np.zeros((0, 3)), 0.8, 0.0, 100.0, WEIGHTS)
    assert sol.status == "no_contacts"
    assert sol.forces.shape == (0, 3)
    np.testing.assert_array_equal(sol.wrench, 0.0)
    np.testing.assert_allclose(sol.wrench_error, -WEIGHT_WRENCH)


@pytest.mark.parametrize("solver", ALL_SOLVERS)
def test_infeasible_bounds_fall_back(solver, caplog):
    qp = GrfQp(solver)
    good = qp.solve(WEIGHT_WRENCH, FEET_REL_COM, Z, 0.8, 5.0, 1500.0, WEIGHTS, ALPHA)
    f_min = np.array([5.0, 5.0, 300.0, 5.0])
    f_max = np.array([1500.0, 1500.0, 100.0, 150.0])  # LH: f_min > f_max; RH: below its previous load
    with caplog.at_level(logging.WARNING, logger="quadcrawl.control.grf_qp"):
        sol = qp.solve(WEIGHT_WRENCH, FEET_REL_COM, Z, 0.8, f_min, f_max, WEIGHTS, ALPHA)
    assert sol.status == "infeasible" and not sol.ok
    assert caplog.records
    assert np.all(np.isfinite(sol.forces))
    # Fallback: previous solution clipped into [0, f_max] and the pyramid.
    np.testing.assert_allclose(sol.forces[:2], good.forces[:2], atol=1e-9)
    assert good.forces[2, 2] > 150.0
    assert sol.forces[2, 2] == pytest.approx(100.0)  # clipped to f_max
    assert sol.forces[3, 2] == pytest.approx(150.0)
    # Without a previous solution of the same size: zero forces.
    sol = GrfQp(solver).solve(WEIGHT_WRENCH, FEET_REL_COM, Z, 0.8, f_min, f_max, WEIGHTS, ALPHA)
    assert sol.status == "infeasible"
    np.testing.assert_array_equal(sol.forces, 0.0)
    # The QP recovers once the bounds are consistent again.
    sol = qp.solve(WEIGHT_WRENCH, FEET_REL_COM, Z, 0.8, 5.0, 1500.0, WEIGHTS, ALPHA)
    assert sol.status == "optimal"


@pytest.mark.parametrize("solver", ALL_SOLVERS)
def test_zero_friction_gives_normal_forces(solver):
    sol = GrfQp(solver).solve(WEIGHT_WRENCH, FEET_REL_COM, Z, 0.0, -1e3, 1e3, WEIGHTS, ALPHA)
    assert sol.status == "optimal"
    np.testing.assert_allclose(sol.forces[:, :2], 0.0, atol=1e-6)
    assert np.all(sol.forces[:, 2] >= -RESIDUAL_TOL)  # the pyramid keeps the contact unilateral


def test_solver_failure_falls_back(monkeypatch):
    """The solver reporting inconsistent constraints gives status "infeasible" and the previous forces."""
    qp = GrfQp("quadprog")
    good = qp.solve(WEIGHT_WRENCH, FEET_REL_COM, Z, 0.8, 5.0, 1500.0, WEIGHTS, ALPHA)

    def fail(*args, **kwargs):
        raise ValueError("constraints are inconsistent, no solution")

    monkeypatch.setattr(qp._module, "solve_qp", fail)
    sol = qp.solve(WEIGHT_WRENCH, FEET_REL_COM, Z, 0.8, 5.0, 1500.0, WEIGHTS, ALPHA)
    assert sol.status == "infeasible"
    np.testing.assert_allclose(sol.forces, good.forces, atol=1e-9)


@pytest.mark.parametrize("bad", ["nan_wrench", "nan_position", "nan_fmax", "zero_normal"])
def test_invalid_numbers_do_not_raise(bad):
    qp = GrfQp()
    w_d, r, n, f_max = WEIGHT_WRENCH.copy(), FEET_REL_COM.copy(), np.tile(Z, (4, 1)), np.full(4, 1500.0)
    if bad == "nan_wrench":
        w_d[2] = np.nan
    elif bad == "nan_position":
        r[1, 0] = np.nan
    elif bad == "nan_fmax":
        f_max[0] = np.nan
    else:
        n[0] = 0.0
    sol = qp.solve(w_d, r, n, 0.8, 5.0, f_max, WEIGHTS, ALPHA)
    assert sol.status == "invalid_input"
    assert np.all(np.isfinite(sol.forces))


def test_forces_are_read_only_and_constraint_cache_follows_normals():
    qp = GrfQp()
    sol = qp.solve(WEIGHT_WRENCH, FEET_REL_COM, Z, 0.8, 5.0, 1500.0, WEIGHTS, ALPHA)
    with pytest.raises(ValueError):
        sol.forces[0, 0] = 1.0
    tilted = np.array([np.sin(0.3), 0.0, np.cos(0.3)])
    sol2 = qp.solve(WEIGHT_WRENCH, FEET_REL_COM, tilted, 0.1, 5.0, 1500.0, WEIGHTS, ALPHA)
    C, b = friction_constraints(np.tile(tilted, (4, 1)), 0.1, 5.0, 1500.0)
    assert np.min(C @ sol2.forces.ravel() - b) >= -RESIDUAL_TOL  # C rebuilt for the new normal and mu


def test_config_errors():
    with pytest.raises(ConfigError, match="solver"):
        GrfQp("gurobi")
    qp = GrfQp()
    with pytest.raises(ConfigError, match="alpha"):
        qp.solve(WEIGHT_WRENCH, FEET_REL_COM, Z, alpha=0.0)
    with pytest.raises(ConfigError, match="weights"):
        qp.solve(WEIGHT_WRENCH, FEET_REL_COM, Z, weights=-np.ones(6))
    with pytest.raises(ConfigError, match="mu"):
        qp.solve(WEIGHT_WRENCH, FEET_REL_COM, Z, mu=-0.1)
    with pytest.raises(ValueError):
        qp.solve(WEIGHT_WRENCH[:5], FEET_REL_COM, Z)
    with pytest.raises(ValueError):
        qp.solve(WEIGHT_WRENCH, FEET_REL_COM, np.tile(Z, (3, 1)))


def test_missing_solver_package_raises_config_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "daqp", None)  # makes `import daqp` raise ImportError
    with pytest.raises(ConfigError, match="daqp"):
        GrfQp("daqp")
