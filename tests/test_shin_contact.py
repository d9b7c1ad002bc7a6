"""Shin contacts (Section V-D): the Jacobian of a contact point on the lower leg, and the trunk controller
sharing the wrench with a shin contact."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from quadcrawl.config import ControllerParams
from quadcrawl.controller import Controller
from quadcrawl.interface import Sensors
from quadcrawl.robot.model import RobotModel


@pytest.fixture(scope="module")
def ctrl() -> Controller:
    return Controller(RobotModel(), ControllerParams())


def _sensors(ctrl: Controller, q: np.ndarray, shin: np.ndarray | None) -> Sensors:
    quat = np.array([0.0, 0.0, 0.0, 1.0])
    return Sensors(
        t=0.0,
        joint_pos=q,
        joint_vel=np.zeros(12),
        joint_torque=np.zeros(12),
        imu_quat_xyzw=quat,
        imu_angvel_in_base=np.zeros(3),
        base_pos_in_world=np.array([0.3, -0.1, 0.6]),
        base_quat_xyzw=quat,
        base_linvel_in_base=np.zeros(3),
        base_angvel_in_base=np.zeros(3),
        shin_contact_in_world=shin,
    )


def test_shin_point_jacobian_matches_finite_differences(ctrl: Controller) -> None:
    """J of a point fixed on the lower leg (half-way down the shin) against central differences."""
    rb = ctrl.robot
    rng = np.random.default_rng(5)
    q = ctrl.posture + rng.uniform(-0.2, 0.2, 12)
    base = np.array([0.3, -0.1, 0.6])
    data = rb.model.createData()

    def point(qj: np.ndarray, leg: int) -> np.ndarray:
        qq = rb.q_pin(base, np.array([0.0, 0.0, 0.0, 1.0]), qj)
        pin.forwardKinematics(rb.model, data, qq)
        jid = rb.knee_joint_ids[leg]
        return data.oMi[jid].act(np.array([0.17, 0.0, 0.0]))  # 17 cm along the shin from the knee

    shin = np.array([point(q, leg) for leg in range(4)])
    st = ctrl.estimate(_sensors(ctrl, q, shin))
    eps = 1e-6
    for leg in range(4):
        fd = np.zeros((3, 3))
        for j in range(3):
            dq = np.zeros(12)
            dq[3 * leg + j] = eps
            fd[:, j] = (point(q + dq, leg) - point(q - dq, leg)) / (2 * eps)
        np.testing.assert_allclose(st.shin_J[leg], fd, atol=1e-6)


def test_no_shin_sensors_no_shin_state(ctrl: Controller) -> None:
    st = ctrl.estimate(_sensors(ctrl, ctrl.posture, None))
    assert st.shin_points is None and st.shin_J is None


def test_a_shin_contact_shares_the_weight(ctrl: Controller) -> None:
    """With three feet and one shin in contact, the QP puts load on the shin and the wrench is still met."""
    feet_rel = np.array([[0.37, 0.33, -0.55], [0.37, -0.33, -0.55], [-0.37, 0.33, -0.55], [-0.37, -0.33, -0.55]])
    stance = np.array([True, True, True, False])
    normals = np.tile([0.0, 0.0, 1.0], (4, 1))
    wrench = np.array([0.0, 0.0, 85.0 * 9.81, 0.0, 0.0, 0.0])
    shin = np.array([[-0.30, -0.30, -0.35]])
    grf, status, f_shin = ctrl.trunk.distribute(
        wrench, feet_rel, stance, normals, np.ones(4), None, shin_rel_com=shin, shin_normals=normals[:1]
    )
    assert status == "optimal"
    assert f_shin.shape == (1, 3) and f_shin[0, 2] > 50.0  # the shin carries a real share
    total = grf.sum(axis=0) + f_shin.sum(axis=0)
    np.testing.assert_allclose(total[2], wrench[2], rtol=0.02)
    assert np.all(grf[~stance] == 0.0)


def test_shin_contact_normal_points_into_the_shin_perpendicular_to_it() -> None:
    """The normal of a contact on the shin cylinder: perpendicular to the knee-foot axis, towards it."""
    from quadcrawl.estimation.state import shin_contact_normal

    rng = np.random.default_rng(3)
    for _ in range(50):
        foot = rng.normal(size=3)
        foot *= 0.35 / np.linalg.norm(foot)
        axis = foot / np.linalg.norm(foot)
        radial = rng.normal(size=3)
        radial -= (radial @ axis) * axis
        radial /= np.linalg.norm(radial)
        along = rng.uniform(0.05, 0.3)
        p = along * axis + 0.02 * radial  # a point on the surface of a 2 cm shin
        n = shin_contact_normal(p, foot)
        np.testing.assert_allclose(n, -radial, atol=1e-12)
        assert abs(n @ axis) < 1e-12
    # on the axis there is no direction
    assert np.isnan(shin_contact_normal(np.array([0.0, 0.0, -0.1]), np.array([0.0, 0.0, -0.35]))).all()
