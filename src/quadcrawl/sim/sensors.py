"""Sensor model: turns the simulator's true robot state into what a real robot's sensors would report.

The state estimator is modelled as ground truth plus configurable white noise and constant bias (the
scenario's ``sensors`` table). Orientation noise is a random rotation of the given standard deviation.
"""

from __future__ import annotations

import numpy as np

from quadcrawl.interface import JointReadings, Sensors
from quadcrawl.perception.heightmap import HeightMap
from quadcrawl.sim.bridge import TruthState

__all__ = ["SensorModel"]


def _quat_mul_xyzw(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ]
    )


def _small_rotation_xyzw(rotvec: np.ndarray) -> np.ndarray:
    angle = float(np.linalg.norm(rotvec))
    if angle < 1e-12:
        return np.array([0.0, 0.0, 0.0, 1.0])
    axis = rotvec / angle
    return np.concatenate([axis * np.sin(angle / 2), [np.cos(angle / 2)]])


class SensorModel:
    """Adds noise and bias to a :class:`TruthState`. ``noise`` is a scenario ``SensorNoise`` value."""

    def __init__(self, noise, rng: np.random.Generator) -> None:
        self.noise = noise
        self.rng = rng
        self._pos_bias = np.asarray(noise.base_pos_bias_m, dtype=float)
        self._vel_bias = np.asarray(noise.base_vel_bias_mps, dtype=float)
        self._gyro_bias = np.asarray(noise.gyro_bias_radps, dtype=float)
        n = noise
        # encoders without noise (read once: measure_joints runs every 1 kHz tick)
        self._exact_joints = n.joint_pos_noise_std_rad <= 0 and n.joint_vel_noise_std_radps <= 0
        self._noisy = any(
            v > 0
            for v in (
                n.base_pos_noise_std_m,
                n.base_vel_noise_std_mps,
                n.base_ori_noise_std_rad,
                n.gyro_noise_std_radps,
                n.joint_pos_noise_std_rad,
                n.joint_vel_noise_std_radps,
                n.joint_torque_noise_std_nm,
            )
        )

    def _g(self, std: float, shape) -> np.ndarray | float:
        return self.rng.normal(0.0, std, shape) if std > 0 else 0.0

    def measure(
        self, truth: TruthState, shin_contacts: np.ndarray | None = None, height_map: HeightMap | None = None
    ) -> Sensors:
        """The readings for one tick (``shin_contacts`` (4, 3) from the shin bumpers, when the robot has them;
        ``height_map`` the perception system's map, passed through)."""
        n = self.noise
        quat = truth.base_quat_xyzw
        if n.base_ori_noise_std_rad > 0:
            quat = _quat_mul_xyzw(quat, _small_rotation_xyzw(self.rng.normal(0, n.base_ori_noise_std_rad, 3)))
        if not self._noisy:
            gyro = truth.base_angvel_in_base + self._gyro_bias
            return Sensors(
                t=truth.t,
                joint_pos=truth.joint_pos,
                joint_vel=truth.joint_vel,
                joint_torque=truth.joint_torque,
                imu_quat_xyzw=quat,
                imu_angvel_in_base=gyro,
                base_pos_in_world=truth.base_pos + self._pos_bias,
                base_quat_xyzw=quat,
                base_linvel_in_base=truth.base_linvel_in_base + self._vel_bias,
                base_angvel_in_base=gyro,
                foot_force_in_world=truth.foot_force_in_world if n.foot_force_sensors else None,
                shin_contact_in_world=shin_contacts,
                height_map=height_map,
            )
        gyro = truth.base_angvel_in_base + self._gyro_bias + self._g(n.gyro_noise_std_radps, 3)
        return Sensors(
            t=truth.t,
            joint_pos=truth.joint_pos + self._g(n.joint_pos_noise_std_rad, 12),
            joint_vel=truth.joint_vel + self._g(n.joint_vel_noise_std_radps, 12),
            joint_torque=truth.joint_torque + self._g(n.joint_torque_noise_std_nm, 12),
            imu_quat_xyzw=quat,
            imu_angvel_in_base=gyro,
            base_pos_in_world=truth.base_pos + self._pos_bias + self._g(n.base_pos_noise_std_m, 3),
            base_quat_xyzw=quat,
            base_linvel_in_base=truth.base_linvel_in_base + self._vel_bias + self._g(n.base_vel_noise_std_mps, 3),
            base_angvel_in_base=gyro,
            foot_force_in_world=truth.foot_force_in_world if n.foot_force_sensors else None,
            shin_contact_in_world=shin_contacts,
            height_map=height_map,
        )

    def measure_joints(self, t: float, joint_pos: np.ndarray, joint_vel: np.ndarray) -> JointReadings:
        """The encoders' readings for one tick (true joint positions / velocities (12,) plus their noise)."""
        if self._exact_joints:
            return JointReadings(t, joint_pos, joint_vel)
        n = self.noise
        return JointReadings(
            t=t,
            joint_pos=joint_pos + self._g(n.joint_pos_noise_std_rad, 12),
            joint_vel=joint_vel + self._g(n.joint_vel_noise_std_radps, 12),
        )
