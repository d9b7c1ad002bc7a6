"""The MuJoCo <-> Pinocchio bridge (quaternion order, velocity frames, name-resolved indices), the foot
contact forces it reads, and the sensor model's noise and bias."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from quadcrawl.config import ControllerParams
from quadcrawl.controller import build_controller as make_controller
from quadcrawl.mathx.rotations import quat_xyzw_to_matrix
from quadcrawl.robot.description import LEGS, load_description
from quadcrawl.robot.mjcf import add_robot
from quadcrawl.sim.bridge import (
    MjRobotIO,
    TruthState,
    mj_free_to_pin,
    pin_free_to_mj,
    quat_wxyz_to_xyzw,
    quat_xyzw_to_wxyz,
)
from quadcrawl.sim.loop import ClosedLoop, Observer
from quadcrawl.sim.scenario import SensorNoise, load_scenario
from quadcrawl.sim.sensors import SensorModel
from quadcrawl.sim.world import World

G = 9.81  # [m/s^2]


def random_quat_xyzw(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


@pytest.fixture(scope="module")
def mj():
    desc = load_description("hyq")
    spec = mujoco.MjSpec()
    names = add_robot(spec, desc)
    model = spec.compile()
    return model, mujoco.MjData(model), names, MjRobotIO(model, names)


# -- pure conversions -----------------------------------------------------------------------------------
def test_quaternion_order_conversions() -> None:
    q_wxyz = np.array([0.1, 0.2, 0.3, 0.4])
    np.testing.assert_array_equal(quat_wxyz_to_xyzw(q_wxyz), [0.2, 0.3, 0.4, 0.1])
    np.testing.assert_array_equal(quat_xyzw_to_wxyz(quat_wxyz_to_xyzw(q_wxyz)), q_wxyz)


def test_free_joint_round_trip_random_states() -> None:
    rng = np.random.default_rng(0)
    for _ in range(100):
        qpos = np.concatenate([rng.normal(size=3), quat_xyzw_to_wxyz(random_quat_xyzw(rng))])
        qvel = rng.normal(size=6)
        q, v = mj_free_to_pin(qpos, qvel)
        qpos2, qvel2 = pin_free_to_mj(q, v)
        np.testing.assert_allclose(qpos2, qpos, atol=1e-12)
        np.testing.assert_allclose(qvel2, qvel, atol=1e-12)
        # and the other way round
        q3, v3 = mj_free_to_pin(*pin_free_to_mj(q, v))
        np.testing.assert_allclose(q3, q, atol=1e-12)
        np.testing.assert_allclose(v3, v, atol=1e-12)


def test_free_joint_conventions_closed_form() -> None:
    """Yaw of 90 deg: a world velocity along +x is -y in the base; angular velocity passes through."""
    s = np.sqrt(0.5)
    qpos = np.array([1.0, 2.0, 3.0, s, 0.0, 0.0, s])  # (x, y, z, w, qx, qy, qz): 90 deg about z
    qvel = np.array([1.0, 0.0, 0.0, 0.1, 0.2, 0.3])
    q, v = mj_free_to_pin(qpos, qvel)
    np.testing.assert_allclose(q, [1.0, 2.0, 3.0, 0.0, 0.0, s, s], atol=1e-15)
    np.testing.assert_allclose(v, [0.0, -1.0, 0.0, 0.1, 0.2, 0.3], atol=1e-12)


def test_base_velocity_matches_mujoco_object_velocity(mj) -> None:
    model, data, names, io = mj
    trunk = model.body(names.base_body).id
    rng = np.random.default_rng(1)
    vel = np.zeros(6)
    for _ in range(30):
        mujoco.mj_resetData(model, data)
        data.qpos[io.free_qpos : io.free_qpos + 3] = rng.normal(size=3)
        data.qpos[io.free_qpos + 3 : io.free_qpos + 7] = quat_xyzw_to_wxyz(random_quat_xyzw(rng))
        data.qpos[io.qpos_idx] = rng.uniform(-0.3, 0.3, 12)
        data.qvel[:] = rng.normal(size=model.nv)
        mujoco.mj_forward(model, data)
        q, v = mj_free_to_pin(data.qpos[io.free_qpos : io.free_qpos + 7], data.qvel[io.free_qvel : io.free_qvel + 6])
        R_WB = data.xmat[trunk].reshape(3, 3)
        np.testing.assert_allclose(quat_xyzw_to_matrix(q[3:7]), R_WB, atol=1e-12)
        np.testing.assert_allclose(q[:3], data.xpos[trunk], atol=1e-12)
        # world-aligned 6D velocity (rot; lin) of the trunk frame origin
        mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_XBODY, trunk, vel, 0)
        np.testing.assert_allclose(v[:3], R_WB.T @ vel[3:], atol=1e-10)
        np.testing.assert_allclose(v[3:], R_WB.T @ vel[:3], atol=1e-10)
        # and the body-frame version directly
        mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_XBODY, trunk, vel, 1)
        np.testing.assert_allclose(v[:3], vel[3:], atol=1e-10)
        np.testing.assert_allclose(v[3:], vel[:3], atol=1e-10)


def test_set_state_then_truth_returns_what_was_set(mj) -> None:
    model, data, names, io = mj
    rng = np.random.default_rng(2)
    for _ in range(20):
        mujoco.mj_resetData(model, data)
        pos, quat = rng.normal(size=3), random_quat_xyzw(rng)
        qj, v, w, qd = rng.uniform(-0.3, 0.3, 12), rng.normal(size=3), rng.normal(size=3), rng.normal(size=12)
        io.set_state(data, pos, quat, qj, v, w, qd)
        mujoco.mj_forward(model, data)
        t = io.truth(data)
        np.testing.assert_allclose(t.base_pos, pos, atol=1e-12)
        # q and -q are the same rotation; set_state writes it as given
        np.testing.assert_allclose(t.base_quat_xyzw, quat, atol=1e-12)
        np.testing.assert_allclose(t.base_linvel_in_base, v, atol=1e-12)
        np.testing.assert_allclose(t.base_angvel_in_base, w, atol=1e-12)
        np.testing.assert_allclose(t.joint_pos, qj, atol=1e-12)
        np.testing.assert_allclose(t.joint_vel, qd, atol=1e-12)
        # leg order is resolved by name, not by qpos position
        for i, jname in enumerate(n for leg in LEGS for n in names.leg_joints[leg]):
            j = model.joint(jname)
            assert data.qpos[j.qposadr[0]] == qj[i]
            assert data.qvel[j.dofadr[0]] == qd[i]
        # the MuJoCo world velocity of the free joint is R v
        R = quat_xyzw_to_matrix(quat)
        np.testing.assert_allclose(data.qvel[io.free_qvel : io.free_qvel + 3], R @ v, atol=1e-12)


def test_write_torques_by_actuator_name(mj) -> None:
    model, data, names, io = mj
    tau = np.arange(12, dtype=float) - 5.5
    io.write_torques(data, tau)
    for i, aname in enumerate(n for leg in LEGS for n in names.actuators[leg]):
        assert data.ctrl[model.actuator(aname).id] == tau[i]
    data.ctrl[:] = 0.0


# -- foot forces while standing -----------------------------------------------------------------------
@pytest.fixture(scope="module")
def standing_world():
    """The stand scenario after 1 s under the real controller (World + make_controller)."""
    ctrl = make_controller(ControllerParams())
    world = World(load_scenario("stand"), ctrl.posture, robot=ctrl.robot)
    ClosedLoop(world, ctrl).run(1.0)
    return world, ctrl


def test_foot_forces_sum_to_the_weight_when_standing(standing_world) -> None:
    world, ctrl = standing_world
    weight = ctrl.robot.mass * G
    f = world.io.foot_forces(world.data)
    assert f.shape == (4, 3)
    assert np.sum(f[:, 2]) == pytest.approx(weight, rel=0.02)
    assert np.all(f[:, 2] > 0.1 * weight / 4), f  # every foot carries load, pushing the robot up
    assert np.linalg.norm(np.sum(f[:, :2], axis=0)) < 0.02 * weight
    # truth() reports the same forces
    np.testing.assert_allclose(world.truth(foot_forces=True).foot_force_in_world, f, atol=1e-9)


def test_foot_force_sensors_equal_the_contact_list_on_movable_stones() -> None:
    """The feet's contact sensors give the same force as summing mj_contactForce over the contact list,
    while the robot stands on loose stones (many contacts, stones moving, feet touching both kinds)."""
    from quadcrawl.sim.scenario import parse_scenario

    scn = parse_scenario(
        {
            "name": "stand-on-stones",
            "duration_s": 1.0,
            "terrain": [
                {"type": "stones", "x": -0.6, "length": 1.2, "width": 1.0, "count": 40, "diameter": [0.04, 0.1]}
            ],
        },
        "<test>",
    )
    ctrl = make_controller(ControllerParams())
    world = World(scn, ctrl.posture, robot=ctrl.robot)
    m = world.model
    stones = [i for i in range(m.ngeom) if (m.geom(i).name or "").startswith("terrain/stone")]
    assert len(stones) == 40
    stone_contacts = 0

    class _Compare(Observer):
        def on_tick(self, loop) -> None:
            nonlocal stone_contacts
            if loop.tick % 5 == 0:
                ref = world.io.foot_forces_from_contacts(world.data)
                np.testing.assert_allclose(world.io.foot_forces(world.data), ref, atol=1e-9)
                geoms = world.data.contact.geom[: world.data.ncon]
                on_foot = np.isin(geoms, world.io.foot_geom).any(axis=1)
                stone_contacts += int(np.sum(on_foot & np.isin(geoms, stones).any(axis=1)))

    ClosedLoop(world, ctrl).run(0.6, [_Compare()])
    assert stone_contacts > 0  # the comparison covered feet on stones


def test_only_the_feet_touch_the_ground_when_standing(standing_world) -> None:
    world, _ = standing_world
    feet = set(int(g) for g in world.io.foot_geom)
    assert world.data.ncon >= 4
    for k in range(world.data.ncon):
        c = world.data.contact[k]
        assert int(c.geom1) in feet or int(c.geom2) in feet
    assert not world.io.trunk_touches(world.data)
    assert world.warnings() == []


def test_trunk_contact_sensor_counts_the_trunk_on_the_ground() -> None:
    """The trunk's contact sensor reads what the contact list says: no contact standing, contacts lying."""
    ctrl = make_controller(ControllerParams())
    world = World(load_scenario("stand"), ctrl.posture, robot=ctrl.robot)
    base_geoms = set(int(g) for g in world.io.trunk_geoms)

    def listed() -> bool:
        geoms = world.data.contact.geom[: world.data.ncon]
        return any(int(a) in base_geoms or int(b) in base_geoms for a, b in geoms)

    mujoco.mj_step(world.model, world.data)
    assert not world.io.trunk_touches(world.data) and not listed()
    # the trunk dropped onto the floor, legs folded up above it
    folded = np.tile([0.0, -1.2, 2.4], 4)
    world.io.set_state(world.data, np.array([0.0, 0.0, 0.05]), np.array([0.0, 0.0, 0.0, 1.0]), folded)
    mujoco.mj_forward(world.model, world.data)
    mujoco.mj_step(world.model, world.data)
    assert listed()
    assert world.io.trunk_touches(world.data)


def test_joint_readings_between_trunk_ticks_give_the_same_run() -> None:
    """The controller reads only the encoders between trunk ticks: feeding it the full Sensors every tick
    or the JointReadings where it asks for them gives the same torques; a trunk tick refuses JointReadings."""
    runs = []
    for multirate in (False, True):
        ctrl = make_controller(ControllerParams())
        world = World(load_scenario("stand"), ctrl.posture, robot=ctrl.robot)
        taus = []
        for _ in range(40):
            full = not multirate or ctrl.needs_full_sensors
            tau = ctrl.step(world.sensors() if full else world.joint_readings())
            taus.append(tau)
            world.step(tau)
        runs.append(np.array(taus))
    np.testing.assert_array_equal(runs[0], runs[1])
    assert ctrl.needs_full_sensors  # 40 ticks: a multiple of the decimation
    with pytest.raises(TypeError, match="full Sensors"):
        ctrl.step(world.joint_readings())


# -- sensor model --------------------------------------------------------------------------------------
def truth_state(rng: np.random.Generator) -> TruthState:
    return TruthState(
        t=0.5,
        base_pos=rng.normal(size=3),
        base_quat_xyzw=random_quat_xyzw(rng),
        base_linvel_in_base=rng.normal(size=3),
        base_angvel_in_base=rng.normal(size=3),
        joint_pos=rng.normal(size=12),
        joint_vel=rng.normal(size=12),
        joint_torque=rng.normal(size=12),
        foot_force_in_world=rng.normal(size=(4, 3)),
    )


def test_zero_noise_gives_exactly_the_truth() -> None:
    truth = truth_state(np.random.default_rng(3))
    s = SensorModel(SensorNoise(), np.random.default_rng(0)).measure(truth)
    assert s.t == truth.t
    np.testing.assert_array_equal(s.base_pos_in_world, truth.base_pos)
    np.testing.assert_array_equal(s.base_quat_xyzw, truth.base_quat_xyzw)
    np.testing.assert_array_equal(s.imu_quat_xyzw, truth.base_quat_xyzw)
    np.testing.assert_array_equal(s.base_linvel_in_base, truth.base_linvel_in_base)
    np.testing.assert_array_equal(s.base_angvel_in_base, truth.base_angvel_in_base)
    np.testing.assert_array_equal(s.imu_angvel_in_base, truth.base_angvel_in_base)
    np.testing.assert_array_equal(s.joint_pos, truth.joint_pos)
    np.testing.assert_array_equal(s.joint_vel, truth.joint_vel)
    np.testing.assert_array_equal(s.joint_torque, truth.joint_torque)
    assert s.foot_force_in_world is None
    s2 = SensorModel(SensorNoise(foot_force_sensors=True), np.random.default_rng(0)).measure(truth)
    np.testing.assert_array_equal(s2.foot_force_in_world, truth.foot_force_in_world)


NOISE = SensorNoise(
    base_pos_noise_std_m=0.002,
    base_vel_noise_std_mps=0.01,
    base_ori_noise_std_rad=0.005,
    gyro_noise_std_radps=0.02,
    joint_pos_noise_std_rad=0.001,
    joint_vel_noise_std_radps=0.05,
    joint_torque_noise_std_nm=0.5,
)
N_DRAWS = 4000  # relative std error of a sample std ~ 1/sqrt(2N) ~ 1.1 %


def _rotvec_between(q_a: np.ndarray, q_b: np.ndarray) -> np.ndarray:
    """Rotation vector of R_a^T R_b (body-frame difference)."""
    R = quat_xyzw_to_matrix(q_a).T @ quat_xyzw_to_matrix(q_b)
    angle = np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1))
    axis = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    return axis * (0.5 if angle < 1e-9 else angle / (2 * np.sin(angle)))


def test_noise_std_matches_configuration() -> None:
    truth = truth_state(np.random.default_rng(4))
    model = SensorModel(NOISE, np.random.default_rng(5))
    draws = [model.measure(truth) for _ in range(N_DRAWS)]

    def check(name: str, values: np.ndarray, expected_std: float) -> None:
        std = values.std(axis=0)
        np.testing.assert_allclose(std, expected_std, rtol=0.10, err_msg=name)
        assert np.all(np.abs(values.mean(axis=0)) < 5 * expected_std / np.sqrt(N_DRAWS)), name

    check("base_pos", np.array([s.base_pos_in_world for s in draws]) - truth.base_pos, 0.002)
    check("base_vel", np.array([s.base_linvel_in_base for s in draws]) - truth.base_linvel_in_base, 0.01)
    check("gyro", np.array([s.imu_angvel_in_base for s in draws]) - truth.base_angvel_in_base, 0.02)
    check("joint_pos", np.array([s.joint_pos for s in draws]) - truth.joint_pos, 0.001)
    check("joint_vel", np.array([s.joint_vel for s in draws]) - truth.joint_vel, 0.05)
    check("joint_torque", np.array([s.joint_torque for s in draws]) - truth.joint_torque, 0.5)
    rotvecs = np.array([_rotvec_between(truth.base_quat_xyzw, s.base_quat_xyzw) for s in draws])
    check("orientation", rotvecs, 0.005)
    for s in draws[:10]:
        assert np.linalg.norm(s.base_quat_xyzw) == pytest.approx(1.0, abs=1e-12)
        np.testing.assert_array_equal(s.base_angvel_in_base, s.imu_angvel_in_base)


def test_bias_shifts_the_mean() -> None:
    truth = truth_state(np.random.default_rng(6))
    bias = dataclasses.replace(
        NOISE,
        base_pos_bias_m=(0.05, -0.02, 0.01),
        base_vel_bias_mps=(0.1, 0.0, -0.1),
        gyro_bias_radps=(0.0, 0.03, -0.03),
    )
    model = SensorModel(bias, np.random.default_rng(7))
    draws = [model.measure(truth) for _ in range(N_DRAWS)]
    tol = 5 / np.sqrt(N_DRAWS)  # five standard errors, in units of the noise std
    mean_pos = np.mean([s.base_pos_in_world for s in draws], axis=0) - truth.base_pos
    np.testing.assert_allclose(mean_pos, bias.base_pos_bias_m, atol=tol * 0.002)
    mean_vel = np.mean([s.base_linvel_in_base for s in draws], axis=0) - truth.base_linvel_in_base
    np.testing.assert_allclose(mean_vel, bias.base_vel_bias_mps, atol=tol * 0.01)
    mean_gyro = np.mean([s.imu_angvel_in_base for s in draws], axis=0) - truth.base_angvel_in_base
    np.testing.assert_allclose(mean_gyro, bias.gyro_bias_radps, atol=tol * 0.02)
    # bias without noise is an exact shift
    exact = SensorModel(SensorNoise(base_pos_bias_m=(0.05, -0.02, 0.01)), np.random.default_rng(0)).measure(truth)
    np.testing.assert_allclose(exact.base_pos_in_world, truth.base_pos + [0.05, -0.02, 0.01], atol=1e-15)


def test_same_seed_same_noise() -> None:
    truth = truth_state(np.random.default_rng(8))
    a = SensorModel(NOISE, np.random.default_rng(9)).measure(truth)
    b = SensorModel(NOISE, np.random.default_rng(9)).measure(truth)
    np.testing.assert_array_equal(a.base_pos_in_world, b.base_pos_in_world)
    np.testing.assert_array_equal(a.joint_pos, b.joint_pos)


def test_joint_readings_noise() -> None:
    """The encoders' readings carry the joint noise of the sensors table (and nothing else)."""
    rng = np.random.default_rng(3)
    noise = SensorNoise(joint_pos_noise_std_rad=0.01, joint_vel_noise_std_radps=0.2)
    model = SensorModel(noise, rng)
    q, qd = np.zeros(12), np.ones(12)
    r = [model.measure_joints(0.1, q, qd) for _ in range(2000)]
    dq = np.array([x.joint_pos for x in r])
    dv = np.array([x.joint_vel for x in r]) - 1.0
    assert r[0].t == 0.1
    assert np.std(dq) == pytest.approx(0.01, rel=0.05)
    assert np.std(dv) == pytest.approx(0.2, rel=0.05)
    assert abs(np.mean(dq)) < 1e-3 and abs(np.mean(dv)) < 0.02
    quiet = SensorModel(SensorNoise(), rng).measure_joints(0.0, q, qd)
    np.testing.assert_array_equal(quiet.joint_pos, q)
    np.testing.assert_array_equal(quiet.joint_vel, qd)
