"""LegKinematics: forward kinematics, IK round trips, Jacobians against finite differences, eq. (4)."""

from __future__ import annotations

import numpy as np
import pytest

from quadcrawl.config import ControllerParams
from quadcrawl.mathx.linalg3 import inv3
from quadcrawl.robot.model import LegKinematics, RobotModel


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return RobotModel()


@pytest.fixture(scope="module")
def kin(robot) -> LegKinematics:
    return LegKinematics(robot)


def posture() -> np.ndarray:
    p = ControllerParams()
    return np.array([*p.posture_front, *p.posture_front, *p.posture_hind, *p.posture_hind])


def random_q(robot: RobotModel, rng: np.random.Generator, margin: float = 0.15) -> np.ndarray:
    """Joints (12,) uniformly inside the limits shrunk by ``margin`` [rad] (away from limits, well-posed)."""
    return rng.uniform(robot.joint_lower + margin, robot.joint_upper - margin)


def well_conditioned(J: np.ndarray, min_sv: float = 0.03) -> bool:
    return bool(np.linalg.svd(J, compute_uv=False).min(axis=1).min() > min_sv)


def test_ik_round_trip_from_perturbed_guess(robot, kin) -> None:
    rng = np.random.default_rng(7)
    checked = 0
    while checked < 40:
        q_true = random_q(robot, rng)
        feet, J = kin.jacobians(q_true)
        if not well_conditioned(J):
            continue  # near a singularity the IK may legitimately take more iterations
        guess = q_true + rng.uniform(-0.1, 0.1, 12)
        res = kin.inverse(feet, guess)
        assert res.converged.all(), (q_true, res.residual)
        np.testing.assert_allclose(kin.foot_positions(res.q), feet, atol=1e-6)
        assert np.all(res.residual < 1e-5)
        assert np.all(res.q >= robot.joint_lower) and np.all(res.q <= robot.joint_upper)
        # small perturbation, well-conditioned leg: the same branch, so the same joints
        np.testing.assert_allclose(res.q, q_true, atol=1e-4)
        checked += 1


def test_ik_result_jacobians_belong_to_the_solution(kin) -> None:
    q0 = posture()
    feet = kin.foot_positions(q0)
    res = kin.inverse(feet + 0.01, q0)
    _, J = kin.jacobians(res.q)
    np.testing.assert_allclose(res.jacobians, J, atol=1e-4)


def test_ik_does_not_change_the_guess_array(kin) -> None:
    q0 = posture()
    guess = q0 + 0.05
    copy = guess.copy()
    kin.inverse(kin.foot_positions(q0), guess)
    np.testing.assert_array_equal(guess, copy)


HIP_TO_HFE_M = 0.08  # [m] HAA to HFE joint of HyQ's URDF
THIGH_M = 0.35  # [m] HFE to KFE
SHIN_M = 0.346  # [m] KFE to foot


def test_foot_positions_closed_form(robot, kin) -> None:
    """Zero joints: a straight leg 0.776 m under the HAA joint. HAA = 0: the foot lies in the sagittal plane
    of its hip, at the law-of-cosines distance from the HFE joint (0.08 m under the HAA joint)."""
    hips = np.array([[0.3735, 0.207], [0.3735, -0.207], [-0.3735, 0.207], [-0.3735, -0.207]])  # [m]
    feet = kin.foot_positions(np.zeros(12))
    np.testing.assert_allclose(feet[:, :2], hips, atol=1e-12)
    np.testing.assert_allclose(feet[:, 2], -(HIP_TO_HFE_M + THIGH_M + SHIN_M), atol=1e-12)
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = np.clip(rng.uniform(-1.2, 1.2, 12), robot.joint_lower, robot.joint_upper)
        q[0::3] = 0.0
        feet = kin.foot_positions(q)
        hfe = np.column_stack([hips, np.full(4, -HIP_TO_HFE_M)])
        kfe = q[2::3]
        dist = np.sqrt(THIGH_M**2 + SHIN_M**2 + 2 * THIGH_M * SHIN_M * np.cos(kfe))
        np.testing.assert_allclose(np.linalg.norm(feet - hfe, axis=1), dist, atol=1e-12)
        np.testing.assert_allclose(feet[:, 1], hips[:, 1], atol=1e-12)


def test_jacobians_match_central_finite_differences(robot, kin) -> None:
    rng = np.random.default_rng(11)
    h = 1e-6  # [rad]
    for _ in range(10):
        q = random_q(robot, rng, margin=0.01)
        _, J = kin.jacobians(q)
        J_fd = np.zeros((4, 3, 3))
        for leg in range(4):
            for j in range(3):
                dq = np.zeros(12)
                dq[3 * leg + j] = h
                J_fd[leg, :, j] = (kin.foot_positions(q + dq)[leg] - kin.foot_positions(q - dq)[leg]) / (2 * h)
        np.testing.assert_allclose(J, J_fd, atol=1e-6)


def test_legs_are_independent(robot, kin) -> None:
    """Moving one leg's joints moves that foot only (Jacobians are per leg)."""
    q = posture()
    base = kin.foot_positions(q)
    for leg in range(4):
        dq = np.zeros(12)
        dq[3 * leg : 3 * leg + 3] = 0.1
        moved = kin.foot_positions(q + dq)
        others = [i for i in range(4) if i != leg]
        np.testing.assert_allclose(moved[others], base[others], atol=1e-12)
        assert np.linalg.norm(moved[leg] - base[leg]) > 1e-3


def test_joint_velocities_eq4_inverts_the_jacobian(robot, kin) -> None:
    rng = np.random.default_rng(5)
    for _ in range(10):
        q = random_q(robot, rng)
        _, J = kin.jacobians(q)
        if not well_conditioned(J):
            continue
        qd = rng.normal(size=12)
        xd = np.einsum("lij,lj->li", J, qd.reshape(4, 3))  # foot velocities (4, 3)
        np.testing.assert_allclose(LegKinematics.joint_velocities(inv3(J), xd), qd, atol=1e-8)
        # and against an explicit J^-1 xd per leg
        explicit = np.concatenate([np.linalg.inv(J[i]) @ xd[i] for i in range(4)])
        np.testing.assert_allclose(LegKinematics.joint_velocities(inv3(J), xd), explicit, atol=1e-8)


def test_joint_velocities_match_finite_difference_of_ik(kin) -> None:
    """qd = J^-1 xd is the rate of change of the IK solution along a foot velocity."""
    q0 = posture()
    feet, J = kin.jacobians(q0)
    xd = np.tile([0.05, -0.02, 0.03], (4, 1))
    dt = 1e-4
    q1 = kin.inverse(feet + xd * dt, q0).q
    np.testing.assert_allclose((q1 - q0) / dt, LegKinematics.joint_velocities(inv3(J), xd), atol=1e-3)


def test_unreachable_target_reports_not_converged_and_respects_limits(robot, kin) -> None:
    q0 = posture()
    feet = kin.foot_positions(q0)
    target = feet.copy()
    target[0] += [0.0, 0.0, -2.0]  # LF 2 m further down: the leg is < 0.8 m long
    target[3] += [3.0, 0.0, 0.0]  # RH 3 m forward
    res = kin.inverse(target, q0)
    assert not res.converged[0]
    assert not res.converged[3]
    assert res.converged[1] and res.converged[2]
    assert res.residual[0] > 1.0 and res.residual[3] > 1.0
    assert np.all(res.q >= robot.joint_lower) and np.all(res.q <= robot.joint_upper)
    assert np.all(np.isfinite(res.q))
    np.testing.assert_allclose(res.q[3:9], q0[3:9], atol=1e-6)


def test_joint_references_recover_from_an_ik_start_that_stalls() -> None:
    """Damped Newton started with the hind knee at its lower limit stalls 0.5 m from a reachable target (the
    situation of a touchdown on a descending ramp); the controller's joint references retry from the
    measured joints and land on the target."""
    from quadcrawl.control.joint_references import JointReferences
    from quadcrawl.estimation.state import StateEstimator
    from quadcrawl.interface import PlannerOutput, Sensors, TrunkReference

    robot = RobotModel()
    params = ControllerParams()
    posture = np.array([*params.posture_front, *params.posture_front, *params.posture_hind, *params.posture_hind])
    refs = JointReferences(robot, posture, 1.0 / params.trunk_rate_hz)
    q_true = posture.copy()
    q_true[9:12] = [-0.07, -1.0, 0.45]
    bad = q_true.copy()
    bad[9:12] = [-0.02, -0.36, 0.349]
    target = refs.kin.foot_positions(q_true)
    assert not refs.kin.inverse(target, bad).converged[3]  # the start alone fails

    quat = np.array([0.0, 0.0, 0.0, 1.0])
    zero = np.zeros(3)
    s = Sensors(0.0, q_true, np.zeros(12), np.zeros(12), quat, zero, np.array([0.0, 0.0, 0.6]), quat, zero, zero)
    st = StateEstimator(robot, params.contact_threshold_n).estimate(s, np.tile([0.0, 0.0, 1.0], (4, 1)))
    trunk = TrunkReference(com_pos=st.com, com_vel=zero, com_acc=zero, R_des=np.eye(3), omega=zero, omega_dot=zero)
    plan = PlannerOutput(
        trunk=trunk,
        feet_pos=st.feet_pos,
        feet_vel=np.zeros((4, 3)),
        stance=np.ones(4, dtype=bool),
        load_scale=np.ones(4),
        normals=np.tile([0.0, 0.0, 1.0], (4, 1)),
    )
    refs.q_des, refs.qd_des = bad, np.zeros(12)
    refs.update(st, plan)
    np.testing.assert_allclose(refs.q_des, q_true, atol=1e-3)
    assert refs.ik_residual < 1e-4
