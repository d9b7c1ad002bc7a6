"""The values that cross between the parts of quadcrawl, in one module below all of them.

The boundary between a robot (simulated or real) and the controller: what a real robot's sensors give
(:class:`Sensors`, :class:`JointReadings`) and what the user or a navigation layer asks for
(:class:`Command`). Between the controller's layers: the state estimate (:class:`RobotState`), the
planner's output (:class:`PlannerOutput` with its :class:`TrunkReference`), the trunk controller's output
(:class:`TrunkOutput`), and the :class:`Planner` protocol the controller drives.

The controller returns joint torques every 1 kHz tick and never sees the simulator's internal data. It runs at
two rates, as HyQ's real-time computer does (Section V-E: low-level control at 1 kHz, the high-level
controller at 250 Hz): the joint impedance every tick, from the encoders alone (:class:`JointReadings`), and
the trunk layers (estimation, planning, the trunk controller) every ``decimation`` ticks, from the full set of
readings (:class:`Sensors`). ``Controller.needs_full_sensors`` says which one the next tick consumes.

All arrays follow quadcrawl's conventions: joints in leg order (``LEGS`` x (HAA, HFE, KFE)), quaternions
(x, y, z, w) as in Pinocchio, base twist in the base frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from quadcrawl.perception.heightmap import HeightMap

__all__ = [
    "MAP_USES",
    "Command",
    "JointReadings",
    "MapView",
    "Planner",
    "PlannerOutput",
    "PlannerStatus",
    "RobotState",
    "Sensors",
    "TrunkOutput",
    "TrunkReference",
]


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
        height_map: the latest height map the perception system delivered (already degraded and delayed: its
            ``t`` is the scan's time), or None (no perception, or nothing delivered yet).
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
    height_map: HeightMap | None = None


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


@dataclass(frozen=True)
class Command:
    """The user's set-point, an input of every controller tick (teleoperation, a navigation layer, a script).

    vx, vy [m/s]: velocity in the horizontal frame at the commanded heading; yaw_rate [rad/s]. All zero:
    stand still (the crawl rests at the next body-motion start).
    """

    vx: float = 0.0
    vy: float = 0.0
    yaw_rate: float = 0.0

    def __post_init__(self) -> None:
        for name in ("vx", "vy", "yaw_rate"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
                raise ValueError(f"Command.{name}: {value!r} must be a finite number")
            object.__setattr__(self, name, float(value))

    def as_tuple(self) -> tuple[float, float, float]:
        """(vx, vy, yaw_rate)."""
        return (self.vx, self.vy, self.yaw_rate)

    @property
    def is_zero(self) -> bool:
        """Whether the set-point asks for no motion."""
        return abs(self.vx) <= 1e-9 and abs(self.vy) <= 1e-9 and abs(self.yaw_rate) <= 1e-9


STAND_STILL = Command()


@dataclass(frozen=True)
class RobotState:
    """The controller's estimate of the robot's state at one trunk tick (world frame unless named).

    base_pos (3,) [m], R_WB (3, 3), omega (3,) [rad/s] world, com (3,) [m], com_vel (3,) [m/s],
    feet_pos (4, 3) [m], feet_vel (4, 3) [m/s], J (4, 3, 3) leg Jacobians of the feet in the world frame,
    gravity_joints (12,) [Nm], grf (4, 3) [N] estimated GRFs, contacts (4,) bool, q / qd (12,) joint
    positions / velocities.
    """

    t: float
    base_pos: np.ndarray
    R_WB: np.ndarray
    omega: np.ndarray
    com: np.ndarray
    com_vel: np.ndarray
    feet_pos: np.ndarray
    J: np.ndarray
    gravity_joints: np.ndarray
    grf: np.ndarray
    contacts: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    feet_vel: np.ndarray
    shin_points: np.ndarray | None = None  # (4, 3) [m] shin contact points (NaN rows: none); None: no sensors
    shin_J: np.ndarray | None = None  # (4, 3, 3) Jacobians of those points w.r.t. the leg joints, world frame
    shin_normals: np.ndarray | None = None  # (4, 3) contact normals on the shins (into the shin), world frame
    # (6,) [N, N m] the disturbance observer's estimate of the external wrench (Section VIII): force and torque
    # about the CoM, world frame; None: no observer
    external_wrench: np.ndarray | None = None

    @property
    def com_in_base(self) -> np.ndarray:
        """CoM offset from the base origin (3,) [m], base frame."""
        return self.R_WB.T @ (self.com - self.base_pos)

    def with_external_wrench(self, wrench: np.ndarray | None) -> RobotState:
        """This state with the observer's estimate ``wrench`` (6,): ``dataclasses.replace(self,
        external_wrench=wrench)`` at a tenth of its cost (every trunk tick makes one; the class has no
        ``__post_init__`` to run)."""
        new = object.__new__(RobotState)
        new.__dict__.update(self.__dict__)
        new.__dict__["external_wrench"] = wrench
        return new


@dataclass
class TrunkReference:
    """Desired trunk motion: CoM position (3,) [m], velocity (3,) [m/s], acceleration (3,) [m/s^2] in the
    world; orientation R_WB_des (3, 3); angular velocity (3,) [rad/s] and acceleration (3,) in the world."""

    com_pos: np.ndarray
    com_vel: np.ndarray
    com_acc: np.ndarray
    R_des: np.ndarray
    omega: np.ndarray
    omega_dot: np.ndarray


@dataclass(frozen=True)
class PlannerOutput:
    """What a planner gives the trunk controller and the joint impedance each trunk tick.

    trunk: the trunk reference; feet_pos (4, 3) [m] and feet_vel (4, 3) [m/s] desired feet in the world;
    stance (4,) bool, legs in the trunk controller's contact set; load_scale (4,) in [0, 1] (load/unload
    ramps); normals (4, 3) unit terrain normals under the feet; mu (4,) friction coefficients of the cones
    the trunk controller should assume per foot (None: its configured default).
    """

    trunk: TrunkReference
    feet_pos: np.ndarray
    feet_vel: np.ndarray
    stance: np.ndarray
    load_scale: np.ndarray
    normals: np.ndarray
    mu: np.ndarray | None = None


@dataclass(frozen=True)
class TrunkOutput:
    """One trunk-controller tick: wrench_des (6,), grf (4, 3) [N] (zero for legs not in the contact set),
    tau_ff (12,) [Nm], qp_status."""

    wrench_des: np.ndarray
    grf: np.ndarray
    tau_ff: np.ndarray
    qp_status: str


@dataclass(frozen=True)
class PlannerStatus:
    """A planner's counters, for metrics and user code: phase name, touchdowns, time reschedulings
    (Section IV-D) and reflex activations by name (Section V: step, height, slip, ...); ``warnings``, what the
    user should know of the run (a set-point faster than the crawl steps), one line each."""

    phase: str = "stand"
    touchdowns: int = 0
    reschedules: int = 0
    reflexes: dict[str, int] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()


MAP_USES = ("z_only", "full")


@dataclass(frozen=True)
class MapView:
    """The height map as the planner may use it this tick; the controller decides (perception.mode and, in
    ``auto``, the measured map quality). ``use``: "z_only" = the footholds' z from the map only (eq. 14);
    "full" = eqs. (14)-(16) and the stair mode. No MapView (None) = blind stepping (IV-A)."""

    height_map: HeightMap
    use: str

    def __post_init__(self) -> None:
        if self.use not in MAP_USES:
            raise ValueError(f"MapView.use: {self.use!r} must be one of {MAP_USES}")


@runtime_checkable
class Planner(Protocol):
    """What the controller needs of a planner: start from the estimated state, then references every trunk
    tick for the state estimate and the user's command."""

    def reset(self, com_pos: np.ndarray, yaw: float, feet_pos: np.ndarray) -> None:
        """Start standing at the CoM (3,) [m], yaw [rad] and feet (4, 3) [m] (world)."""

    def update(self, t: float, state: RobotState, command: Command, map_view: MapView | None = None) -> PlannerOutput:
        """References at time t [s]; ``map_view`` None: blind (IV-A)."""

    @property
    def status(self) -> PlannerStatus:
        """Counters so far."""
