"""The boundary between a robot (simulated or real) and the controller: what a real robot's sensors give.

The controller returns joint torques every 1 kHz tick and never sees the simulator's internal data. It runs at
two rates, as HyQ's real-time computer does (Section V-E: low-level control at 1 kHz, the high-level
controller at 250 Hz): the joint impedance every tick, from the encoders alone (:class:`JointReadings`), and
the trunk layers (estimation, planning, the trunk controller) every ``decimation`` ticks, from the full set of
readings (:class:`Sensors`). ``Controller.needs_full_sensors`` says which one the next tick consumes.

All arrays follow quadcrawl's conventions: joints in leg order (``LEGS`` x (HAA, HFE, KFE)), quaternions
(x, y, z, w) as in Pinocchio, base twist in the base frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["JointReadings", "Sensors"]


@dataclass(frozen=True)
class Sensors:
    """One tick's sensor readings.

    Attributes:
        t: time stamp [s].
        joint_pos: (12,) joint positions [rad] (encoders).
        joint_vel: (12,) joint velocities [rad/s].
        joint_torque: (12,) measured joint torques [Nm] (torque sensors / load cells).
        imu_quat_xyzw: (4,) IMU orientation of the base in the world, (x, y, z, w).
        imu_angvel_in_base: (3,) IMU angular velocity [rad/s], base frame.
        base_pos_in_world: (3,) base position [m] from the state estimator.
        base_quat_xyzw: (4,) base orientation from the state estimator, (x, y, z, w).
        base_linvel_in_base: (3,) base linear velocity [m/s], base frame, from the state estimator.
        base_angvel_in_base: (3,) base angular velocity [rad/s], base frame, from the state estimator.
        foot_force_in_world: (4, 3) foot contact forces [N] on the robot, world frame, when the robot has foot
            force sensors; None otherwise.
        shin_contact_in_world: (4, 3) contact point [m] on each shin (NaN rows: no contact), world frame, when
            the robot has shin contact sensors; None otherwise.
    """

    t: float
    joint_pos: np.ndarray
    joint_vel: np.ndarray
    joint_torque: np.ndarray
    imu_quat_xyzw: np.ndarray
    imu_angvel_in_base: np.ndarray
    base_pos_in_world: np.ndarray
    base_quat_xyzw: np.ndarray
    base_linvel_in_base: np.ndarray
    base_angvel_in_base: np.ndarray
    foot_force_in_world: np.ndarray | None = None
    shin_contact_in_world: np.ndarray | None = None


@dataclass(frozen=True)
class JointReadings:
    """The joint encoders alone: what the joint impedance loop reads on the ticks between trunk ticks.

    Attributes:
        t: time stamp [s].
        joint_pos: (12,) joint positions [rad].
        joint_vel: (12,) joint velocities [rad/s].
    """

    t: float
    joint_pos: np.ndarray
    joint_vel: np.ndarray
