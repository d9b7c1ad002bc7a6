"""The state estimator's kinematics against Pinocchio's own algorithms at random states: the CoM and its
velocity (pinocchio.centerOfMass), the legs' gravity torques (computeGeneralizedGravity), the feet and their
Jacobians (a finite-difference check of the foot velocities)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from quadcrawl.estimation.state import StateEstimator
from quadcrawl.interface import Sensors
from quadcrawl.mathx.rotations import quat_xyzw_to_matrix
from quadcrawl.robot.model import RobotModel

UP = np.tile([0.0, 0.0, 1.0], (4, 1))


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return RobotModel()


def _random_sensors(robot: RobotModel, rng: np.random.Generator) -> Sensors:
    quat = rng.normal(size=4)
    quat /= np.linalg.norm(quat)
    q = rng.uniform(robot.joint_lower, robot.joint_upper)
    return Sensors(
        t=0.0,
        joint_pos=q,
        joint_vel=rng.normal(size=12),
        joint_torque=rng.normal(scale=20.0, size=12),
        imu_quat_xyzw=quat,
        imu_angvel_in_base=np.zeros(3),
        base_pos_in_world=rng.normal(size=3),
        base_quat_xyzw=quat,
        base_linvel_in_base=rng.normal(size=3),
        base_angvel_in_base=rng.normal(size=3),
    )


def test_com_velocity_and_gravity_torques_match_pinocchio(robot: RobotModel) -> None:
    est = StateEstimator(robot, 50.0)
    data = robot.model.createData()
    rng = np.random.default_rng(3)
    for _ in range(20):
        s = _random_sensors(robot, rng)
        st = est.estimate(s, UP)
        q = robot.q_pin(s.base_pos_in_world, s.base_quat_xyzw, s.joint_pos)
        v = robot.v_pin(s.base_linvel_in_base, s.base_angvel_in_base, s.joint_vel)
        pin.centerOfMass(robot.model, data, q, v)
        np.testing.assert_allclose(st.com, data.com[0], atol=1e-12)
        # Pinocchio's vcom of a free flyer is in the world frame
        np.testing.assert_allclose(st.com_vel, data.vcom[0], atol=1e-12)
        g = pin.computeGeneralizedGravity(robot.model, data, q)[robot.v_sel]
        np.testing.assert_allclose(st.gravity_joints, g, atol=1e-9)


def test_foot_velocities_are_the_derivative_of_the_feet(robot: RobotModel) -> None:
    """feet_vel from the twist and J qd against central differences of the feet along the same motion."""
    est = StateEstimator(robot, 50.0)
    rng = np.random.default_rng(4)
    s = _random_sensors(robot, rng)
    st = est.estimate(s, UP)
    h = 1e-6
    R = quat_xyzw_to_matrix(s.base_quat_xyzw)

    def moved(sign: float) -> np.ndarray:
        w_world = R @ s.base_angvel_in_base
        dR = pin.exp3(sign * h * w_world)
        quat = pin.Quaternion(dR @ R).coeffs()  # (x, y, z, w)
        pos = s.base_pos_in_world + sign * h * (R @ s.base_linvel_in_base)
        s2 = Sensors(
            0.0, s.joint_pos + sign * h * s.joint_vel, s.joint_vel, s.joint_torque, quat, np.zeros(3), pos, quat,
            s.base_linvel_in_base, s.base_angvel_in_base,
        )  # fmt: skip
        return est.estimate(s2, UP).feet_pos

    fd = (moved(1.0) - moved(-1.0)) / (2 * h)
    np.testing.assert_allclose(st.feet_vel, fd, atol=1e-6)
