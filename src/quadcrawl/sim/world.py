"""The simulated world of a scenario: HyQ, the terrain and the disturbances in one MuJoCo model.

The world owns ``MjModel``/``MjData``; the controller only ever sees the :class:`~quadcrawl.interface.Sensors`
that :meth:`World.sensors` returns, and hands back joint torques through :meth:`World.step`.
"""

from __future__ import annotations

import logging
import math
from pathlib import Path

import mujoco
import numpy as np

from quadcrawl.config import SIM_DT
from quadcrawl.errors import ScenarioError
from quadcrawl.interface import JointReadings, Sensors
from quadcrawl.mathx.rotations import cross, quat_xyzw_to_matrix
from quadcrawl.robot.bounds import trunk_bounding_box
from quadcrawl.robot.description import load_description
from quadcrawl.robot.gait import controller_defaults, is_reference
from quadcrawl.robot.mjcf import add_robot
from quadcrawl.robot.model import LegKinematics, RobotModel
from quadcrawl.robot.robots import robot_spec
from quadcrawl.sim.bodies import RopeBody, StartPose, add_disturbance_bodies
from quadcrawl.sim.bridge import MjRobotIO, TruthState
from quadcrawl.sim.disturbances import Disturbances
from quadcrawl.sim.perception_sim import PerceptionSim
from quadcrawl.sim.scenario import Scenario
from quadcrawl.sim.sensors import SensorModel
from quadcrawl.sim.terrain import build_terrain

__all__ = ["FALL_HEIGHT_M", "FALL_TILT_DEG", "World"]

log = logging.getLogger(__name__)

FALL_HEIGHT_M = 0.30  # [m] base origin closer than this to the course ground: fallen
FALL_TILT_DEG = 50.0  # [deg] trunk tilted beyond this from the vertical: fallen


def _yaw_quat_xyzw(yaw: float) -> np.ndarray:
    return np.array([0.0, 0.0, np.sin(yaw / 2), np.cos(yaw / 2)])


FRICTION_IMPRATIO = 10.0  # MuJoCo's ratio of frictional to normal constraint impedance [-]


def scenario_robot(scenario: Scenario) -> RobotModel:
    """The model of the scenario's robot: a built-in by name, or the user's table (a relative ``urdf`` is
    looked up beside the scenario file first). Raises ConfigError naming the robot's key that is wrong."""
    source = Path(scenario.source)
    base = source.parent if scenario.source.endswith(".toml") and source.is_file() else None
    return RobotModel(load_description(robot_spec(scenario.robot, base)))


def _standing_share(robot: RobotModel) -> float:
    """The robot's base height standing in its default posture over HyQ's in its own (feet on the ground)."""

    def height(model: RobotModel) -> float:
        p = controller_defaults(model)
        feet = LegKinematics(model).foot_positions(model.posture(p.posture_front, p.posture_hind))
        return float(model.foot_radius - feet[:, 2].mean())

    return height(robot) / height(RobotModel(load_description("hyq")))


class World:
    """A compiled MuJoCo world for ``scenario`` with the robot standing at the start in ``posture``.

    Random streams (terrain, disturbances, sensor noise) are spawned from the scenario's seed, so the same
    scenario and seed give the same world and the same run.
    """

    def __init__(self, scenario: Scenario, posture: np.ndarray, robot: RobotModel | None = None) -> None:
        self.scenario = scenario
        self.robot = robot or scenario_robot(scenario)
        desc = self.robot.desc
        # the fall height: HyQ's, scaled by the robot's standing base height (exactly HyQ's for HyQ)
        self.fall_height_m = FALL_HEIGHT_M if is_reference(self.robot) else FALL_HEIGHT_M * _standing_share(self.robot)
        # spawned children are numbered: the first three are those of the worlds before the height map existed
        seeds = np.random.SeedSequence(scenario.seed).spawn(4)
        rng_terrain, rng_dist, rng_sensors = (np.random.default_rng(s) for s in seeds[:3])

        spec = mujoco.MjSpec()
        spec.modelname = f"quadcrawl-{scenario.name}"
        spec.option.timestep = SIM_DT
        # Semi-implicit Euler (joint damping integrated implicitly): the robot is torque driven, with no
        # velocity-dependent actuator forces for implicitfast to linearise. Measured on the stones bench:
        # the same trajectory as implicitfast to 1e-11 m after 20 s, physics 7 % cheaper.
        spec.option.integrator = mujoco.mjtIntegrator.mjINT_EULER
        # MuJoCo's elliptic friction cone: Coulomb's circular cone |f_t| <= mu f_n, the same for every
        # orientation of the contact frame's tangents. The GRF QP imposes a pyramid inscribed in that cone, so
        # every force it asks for is one MuJoCo can produce. MuJoCo's pyramidal cone (edges n +- mu t1,
        # n +- mu t2: a diamond with its corners on MuJoCo's tangent axes, which are not the QP's) refused
        # 10 % of the QP's loaded stance forces on the 22 deg ramp (benchmarks/friction_cone_agreement.py).
        # Friction 10x harder than the normal direction (impratio): MuJoCo's soft contacts otherwise let a
        # loaded foot creep under a tangential load below mu f_n. Measured on the 22 deg ramp: stance feet crept
        # 17 cm down the slope per stance with the pyramidal cone and impratio 1, 3 cm with impratio 10, under
        # 1 cm with the elliptic cone and impratio 10.
        spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
        spec.option.impratio = FRICTION_IMPRATIO
        self.names = add_robot(spec, desc)
        self.terrain = build_terrain(spec, scenario, rng_terrain)
        self._check_attachments(desc)
        posture = np.asarray(posture, dtype=float)
        self.start_pose = self._start_pose(posture)
        # carts and pulleys: bodies on ropes (sim/bodies.py); the other disturbances are forces (xfrc_applied)
        self.bodies: list[RopeBody] = add_disturbance_bodies(
            spec, scenario.disturbance, self.names.base_body, self.start_pose, self.terrain.ground_height_at
        )
        # Resting stones and bricks sleep until something touches them (MuJoCo's island sleeping): the same
        # physics at about half the cost on a stones field (measured: 138 -> 74 us per step, 70 stones).
        # The robot never sleeps.
        spec.option.enableflags |= int(mujoco.mjtEnableBit.mjENBL_SLEEP)
        spec.body(self.names.base_body).sleep = mujoco.mjtSleepPolicy.mjSLEEP_NEVER
        self._add_scenery(spec)
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        self.io = MjRobotIO(self.model, self.names)
        self.trunk_body = self.model.body(self.names.base_body).id
        for body in self.bodies:
            body.bind(self.model)
        self.disturbances = Disturbances(scenario.disturbance, rng_dist, SIM_DT)
        self.sensor_model = SensorModel(scenario.sensors, rng_sensors)
        self._foot_force_sensors = bool(scenario.sensors.foot_force_sensors)  # read once: sensors() runs at 250 Hz
        self._shin_contact_sensors = bool(scenario.sensors.shin_contact_sensors)
        # the height map (vision and auto runs only): scanned, degraded and delayed, read with the sensors
        self.perception: PerceptionSim | None = None
        if scenario.perception.mode != "blind":
            self.perception = PerceptionSim(self.model, scenario.perception, seeds[3])
        self._place_robot(np.asarray(posture, dtype=float))

    # -- construction -------------------------------------------------------------------------------------
    def _add_scenery(self, spec: mujoco.MjSpec) -> None:
        spec.visual.global_.offwidth = 1280
        spec.visual.global_.offheight = 720
        spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
        spec.visual.headlight.diffuse = [0.5, 0.5, 0.5]
        spec.add_texture(
            name="sky",
            type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
            builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
            rgb1=[0.55, 0.68, 0.85],
            rgb2=[0.12, 0.16, 0.22],
            width=256,
            height=256,
        )
        spec.worldbody.add_light(name="sun", pos=[0, 0, 6], dir=[0.3, 0.2, -1], diffuse=[0.6, 0.6, 0.6])
        trunk = spec.body(self.names.base_body)
        trunk.add_camera(
            name="follow",
            mode=mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM,
            pos=[-1.2, -2.6, 0.9],
            xyaxes=[0.91, -0.42, 0, 0.14, 0.30, 0.94],
        )

    def _check_attachments(self, desc) -> None:
        """Every rope is tied to the trunk: ``attach_in_base`` inside the trunk's bounding box (from the URDF's
        collision shapes, :func:`~quadcrawl.robot.bounds.trunk_bounding_box`), else a ScenarioError."""
        lo, hi = trunk_bounding_box(desc)
        for i, item in enumerate(self.scenario.disturbance):
            point = getattr(item, "attach_in_base", None)
            if point is None:
                continue
            p = np.asarray(point, dtype=float)
            if np.any(p < lo - 1e-9) or np.any(p > hi + 1e-9):
                box = ", ".join(f"[{a:.3f}, {b:.3f}]" for a, b in zip(lo, hi, strict=True))
                raise ScenarioError(
                    f"scenario {self.scenario.source or self.scenario.name!r}: disturbance[{i}].attach_in_base: "
                    f"{list(point)} is outside the trunk (its bounding box in the base frame: x, y, z in {box} m)"
                )

    def _start_pose(self, posture: np.ndarray) -> StartPose:
        """The base's start: at the scenario's (x, y) and yaw, the feet of ``posture`` on the ground."""
        st = self.scenario.start
        x, y = st.position
        yaw = float(np.deg2rad(st.yaw_deg))
        feet = LegKinematics(self.robot).foot_positions(posture)
        R = quat_xyzw_to_matrix(_yaw_quat_xyzw(yaw))
        feet_w = feet @ R.T + np.array([x, y, 0.0])
        ground = np.array([float(self.terrain.ground_height_at(fx)) for fx in feet_w[:, 0]])
        z = float(np.max(ground - feet_w[:, 2])) + self.robot.foot_radius
        return StartPose(np.array([x, y, z]), yaw)

    def _place_robot(self, posture: np.ndarray) -> None:
        pose = self.start_pose
        self.io.set_state(self.data, pose.position.copy(), _yaw_quat_xyzw(pose.yaw), posture)
        mujoco.mj_forward(self.model, self.data)
        self.start_pos = pose.position.copy()

    # -- stepping -----------------------------------------------------------------------------------------
    @property
    def time(self) -> float:
        """Simulated time [s]."""
        return float(self.data.time)

    def truth(self, foot_forces: bool = False) -> TruthState:
        """The true robot state (for metrics and the sensor model; never given to the controller)."""
        return self.io.truth(self.data, foot_forces=foot_forces)

    def sensors(self) -> Sensors:
        """What the robot's sensors read now (with the height map the perception system delivers now, when the
        scenario has one)."""
        io, data = self.io, self.data
        shins = io.shin_contacts(data) if self._shin_contact_sensors else None
        height_map = None
        if self.perception is not None:
            i = io.free_qpos
            height_map = self.perception.update(data, float(data.time), data.qpos[i : i + 2], io.foot_forces(data))
        return self.sensor_model.measure(io.truth(data, foot_forces=self._foot_force_sensors), shins, height_map)

    def joint_readings(self) -> JointReadings:
        """What the joint encoders read now (the joint impedance's input between trunk ticks)."""
        q, qd = self.io.joint_state(self.data)
        return self.sensor_model.measure_joints(float(self.data.time), q, qd)

    def step(self, tau: np.ndarray) -> None:
        """Apply joint torques (12,) [Nm] and the disturbances, advance the physics by one tick."""
        self.io.write_torques(self.data, tau)
        t = self.time
        self.disturbances.apply(self.model, self.data, self.trunk_body, t)
        for body in self.bodies:
            body.before_step(self.model, self.data, t)
        mujoco.mj_step(self.model, self.data)

    def external_wrench_truth(self) -> np.ndarray:
        """The true external wrench on the robot in the last step (6,): force [N] and torque [N m] about the
        robot's whole-body CoM, world frame (the layout of ``RobotState.external_wrench``, the observer's
        estimate). The sum of the force disturbances (``xfrc_applied``, which MuJoCo applies at the trunk's
        CoM) and the ropes' pulls (MuJoCo's tendon-limit constraint forces at their attachment points); all
        of the same step's kinematics. For the metrics; never given to the controller."""
        data = self.data
        com = data.subtree_com[self.trunk_body]
        xf = data.xfrc_applied[self.trunk_body]
        force = xf[:3].copy()
        torque = xf[3:].copy() + cross(data.xipos[self.trunk_body] - com, xf[:3])
        for body in self.bodies:
            p, f = body.force_on_trunk(data)
            force += f
            torque += cross(p - com, f)
        return np.concatenate([force, torque])

    # -- what an observer of the experiment measures (truth, never given to the controller) --------------
    def com_in_world(self) -> np.ndarray:
        """True whole-robot CoM (3,) [m], as of the last step's kinematics (computed at its start)."""
        return self.data.subtree_com[self.trunk_body].copy()

    def base_pos_in_world(self) -> np.ndarray:
        """True position (3,) [m] of the base origin now."""
        i = self.io.free_qpos
        return self.data.qpos[i : i + 3].copy()

    def base_quat_xyzw(self) -> np.ndarray:
        """True orientation (4,) of the base now, quaternion (x, y, z, w)."""
        return self.io.base_quat_xyzw(self.data)

    def foot_forces_in_world(self) -> np.ndarray:
        """True contact forces on the feet (4, 3) [N], world frame, as of the last step."""
        return self.io.foot_forces(self.data)

    def feet_pos_in_world(self) -> np.ndarray:
        """True foot centres (4, 3) [m] (a copy), leg order, as of the last step's kinematics (computed at its
        start)."""
        return self.data.site_xpos[self.io.foot_site]

    def ground_height_at(self, x: float) -> float:
        """Height [m] of the course ground at world x [m] (the flat course profile: ramps, steps, stairs)."""
        return float(self.terrain.ground_height_at(x))

    def trunk_touches(self) -> bool:
        """Whether the trunk touches anything (the ground, an obstacle) now."""
        return self.io.trunk_touches(self.data)

    def fall_check(self) -> str | None:
        """Why the robot counts as fallen now, or None: the base origin less than ``fall_height_m`` (HyQ's
        ``FALL_HEIGHT_M``, scaled by the robot's standing height) above the course ground, the trunk tilted
        more than ``FALL_TILT_DEG`` from the vertical, or the trunk touching anything. The one fall test of
        every run and experiment."""
        io, data = self.io, self.data
        qpos = data.qpos
        i = io.free_qpos
        base_x, base_z = float(qpos[i]), float(qpos[i + 2])
        height = base_z - float(self.terrain.ground_height_at(base_x))
        if height < self.fall_height_m:
            return f"trunk {height:.2f} m above the ground at t={self.time:.2f} s"
        _w, qx, qy, _z = qpos[i + 3 : i + 7].tolist()
        r22 = 1 - 2 * (qx * qx + qy * qy)  # R_WB[2, 2] of the base quaternion: cos(tilt)
        tilt = math.degrees(math.acos(min(max(r22, -1.0), 1.0)))
        if tilt > FALL_TILT_DEG:
            return f"trunk tilted {tilt:.0f} deg at t={self.time:.2f} s"
        if io.trunk_touches(data):
            return f"trunk touched the ground at t={self.time:.2f} s"
        return None

    def warnings(self) -> list[str]:
        """MuJoCo's warnings raised so far (instabilities, contact buffer overflow, ...)."""
        out = []
        for i, w in enumerate(self.data.warning):
            if w.number > 0:
                out.append(f"MuJoCo warning {mujoco.mjtWarning(i).name}: {w.number} time(s)")
        return out
