"""The trunk controller's torque-limited GRF distribution: tau_ff = g_j - J^T f within (1 - margin) tau_max."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from quadcrawl.config import ControllerParams
from quadcrawl.control.trunk import GRAVITY, TrunkController
from quadcrawl.errors import ConfigError
from quadcrawl.robot.model import LegKinematics, RobotModel

MASS = 86.774  # [kg] HyQ
INERTIA = np.diag([4.0, 10.0, 12.0])  # [kg m^2]
LIMITS = np.full(12, 150.0)  # [N m] HyQ's actuators


@pytest.fixture(scope="module")
def standing():
    """HyQ's feet relative to the CoM (4, 3) [m] (the CoM ~ the base origin) and leg Jacobians (4, 3, 3)."""
    p = ControllerParams()
    posture = np.array([*p.posture_front, *p.posture_front, *p.posture_hind, *p.posture_hind])
    feet, J = LegKinematics(RobotModel()).jacobians(posture)
    return feet, J


def _wrench(lateral):
    return np.array([lateral, 0.6 * lateral, 3.5 * MASS * GRAVITY, 20.0, 40.0, 0.0])  # a hard push up


@pytest.mark.parametrize("margin", [0.0, 0.1, 0.3])
def test_feedforward_within_the_margin(standing, margin):
    """A wrench that needs more torque than the actuators give: with the torque rows every stance joint's
    feed-forward stays within (1 - margin) * 150 N m; without them it exceeds the limit."""
    feet, J = standing
    rng = np.random.default_rng(3)
    g = rng.normal(scale=10.0, size=12)
    params = ControllerParams(qp_torque_margin=margin)
    limited = TrunkController(params, MASS, INERTIA, LIMITS)
    free = TrunkController(dataclasses.replace(params, qp_torque_limits=False), MASS, INERTIA, LIMITS)
    normals = np.tile([0.0, 0.0, 1.0], (4, 1))
    for stance in ([True] * 4, [True, True, True, False]):
        stance = np.array(stance)
        args = (_wrench(200.0), feet, stance, normals, np.ones(4))
        grf, status = limited.distribute(*args, J_world=J, gravity_joints=g)
        grf_free, _ = free.distribute(*args, J_world=J, gravity_joints=g)
        assert status == "optimal"
        tau = TrunkController.feedforward_torques(J, grf, g).reshape(4, 3)[stance]
        tau_free = TrunkController.feedforward_torques(J, grf_free, g).reshape(4, 3)[stance]
        assert np.abs(tau_free).max() > 150.0  # the instance needs the rows
        assert np.abs(tau).max() <= (1.0 - margin) * 150.0 + 1e-6
        np.testing.assert_array_equal(grf[~stance], 0.0)


def test_without_jacobians_no_torque_rows(standing):
    """No J (or no limits at construction): the distribution is the friction-only QP's, bit for bit."""
    feet, J = standing
    normals = np.tile([0.0, 0.0, 1.0], (4, 1))
    args = (_wrench(50.0), feet, np.ones(4, dtype=bool), normals, np.ones(4))
    a, _ = TrunkController(ControllerParams(), MASS, INERTIA).distribute(*args, J_world=J)
    b, _ = TrunkController(ControllerParams(), MASS, INERTIA, LIMITS).distribute(*args)
    np.testing.assert_array_equal(a, b)


def test_margin_checked():
    with pytest.raises(ConfigError, match="qp_torque_margin"):
        ControllerParams(qp_torque_margin=1.0)
    with pytest.raises(ConfigError, match="qp_torque_margin"):
        ControllerParams(qp_torque_margin=-0.1)


def _shin_case(standing, leg=1):
    """A stance leg's shin on an edge (Section V-D), with a hard push up: the QP would load the shin."""
    feet, J = standing
    shin_rel_com = (feet[leg] + np.array([0.0, 0.0, 0.25]))[None]  # 25 cm above the foot
    shin_normals = np.array([[-0.3, 0.0, 0.95]])
    # a synthetic shin Jacobian: the foot's own (the QP's algebra does not depend on where the point is)
    J_shin = J[leg][None].copy()
    return feet, J, shin_rel_com, shin_normals, J_shin


def _total_feedforward(J, grf, g, leg, J_shin, f_shin):
    """tau = g - J^T f per leg, and -J_shin^T f_shin on the shin's leg (the controller's sum)."""
    tau = TrunkController.feedforward_torques(J, grf, g)
    tau[3 * leg : 3 * leg + 3] -= J_shin[0].T @ f_shin[0]
    return tau


@pytest.mark.parametrize("lateral", [0.0, -200.0, -400.0])
def test_a_stance_legs_shin_force_counts_in_its_torque_rows(standing, lateral):
    """With the shin's Jacobian its force joins its leg's torque rows: the whole feed-forward
    g - J^T f - J_shin^T f_shin stays within (1 - margin) tau_max; without it the same case exceeds 150 N m
    (what template seed 3 showed: every feed-forward over the limit had a shin on an edge)."""
    leg = 1
    feet, J, shin_rel_com, shin_normals, J_shin = _shin_case(standing, leg)
    params = ControllerParams()
    g = np.zeros(12)
    w = np.array([lateral, 0.0, 3.0 * MASS * GRAVITY, 0.0, 0.0, 0.0])
    args = (w, feet, np.ones(4, dtype=bool), np.tile([0.0, 0.0, 1.0], (4, 1)), np.ones(4))
    shin = {"shin_rel_com": shin_rel_com, "shin_normals": shin_normals, "J_world": J, "gravity_joints": g}
    grf, status, f_shin = TrunkController(params, MASS, INERTIA, LIMITS).distribute(*args, **shin)
    assert status == "optimal"
    assert np.abs(_total_feedforward(J, grf, g, leg, J_shin, f_shin)).max() > 150.0
    coupled = {**shin, "shin_legs": np.array([leg]), "shin_jacobians": J_shin}
    grf, status, f_shin = TrunkController(params, MASS, INERTIA, LIMITS).distribute(*args, **coupled)
    assert status == "optimal"
    tau = _total_feedforward(J, grf, g, leg, J_shin, f_shin)
    assert np.abs(tau).max() <= (1.0 - params.qp_torque_margin) * 150.0 + 1e-6


def test_a_shins_coupling_is_cleared_when_the_shin_leaves(standing):
    """The QP's workspace is shared between ticks: after a tick with a coupled shin, a tick with the shin on
    another leg, then one with no coupling, give what fresh controllers give, bit for bit."""
    feet, J, shin_rel_com, shin_normals, J_shin = _shin_case(standing)
    params, g = ControllerParams(), np.zeros(12)
    w = np.array([-200.0, 0.0, 3.0 * MASS * GRAVITY, 0.0, 0.0, 0.0])
    args = (w, feet, np.ones(4, dtype=bool), np.tile([0.0, 0.0, 1.0], (4, 1)), np.ones(4))
    base = {"shin_rel_com": shin_rel_com, "shin_normals": shin_normals, "J_world": J, "gravity_joints": g}
    ticks = [
        {**base, "shin_legs": np.array([1]), "shin_jacobians": J_shin},
        {**base, "shin_legs": np.array([2]), "shin_jacobians": J[2][None]},
        base,
    ]
    reused = TrunkController(params, MASS, INERTIA, LIMITS)
    for kw in ticks:
        a = reused.distribute(*args, **kw)
        b = TrunkController(params, MASS, INERTIA, LIMITS).distribute(*args, **kw)
        np.testing.assert_array_equal(a[0], b[0])
        np.testing.assert_array_equal(a[2], b[2])


def test_a_shin_coupling_with_an_unloaded_leg(standing):
    """A leg unloaded by its ramp (out of the QP) before the shin's leg: the coupling is renumbered with the
    active contacts and still bounds the shin's leg; the unloaded leg gets no force."""
    leg = 1
    feet, J, shin_rel_com, shin_normals, J_shin = _shin_case(standing, leg)
    params, g = ControllerParams(), np.zeros(12)
    w = np.array([-200.0, 0.0, 2.5 * MASS * GRAVITY, 0.0, 0.0, 0.0])
    load = np.array([0.0, 1.0, 1.0, 1.0])
    args = (w, feet, np.ones(4, dtype=bool), np.tile([0.0, 0.0, 1.0], (4, 1)), load)
    kw = {"shin_rel_com": shin_rel_com, "shin_normals": shin_normals, "J_world": J, "gravity_joints": g}
    grf, _, f_shin = TrunkController(params, MASS, INERTIA, LIMITS).distribute(*args, **kw)
    assert np.abs(_total_feedforward(J, grf, g, leg, J_shin, f_shin)).max() > 150.0
    kw.update(shin_legs=np.array([leg]), shin_jacobians=J_shin)
    grf, status, f_shin = TrunkController(params, MASS, INERTIA, LIMITS).distribute(*args, **kw)
    assert status == "optimal"
    np.testing.assert_array_equal(grf[0], 0.0)
    tau = _total_feedforward(J, grf, g, leg, J_shin, f_shin)
    assert np.abs(tau).max() <= (1.0 - params.qp_torque_margin) * 150.0 + 1e-6
