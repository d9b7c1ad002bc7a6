"""The MuJoCo model (mjcf.add_robot) and the Pinocchio model (RobotModel) hold the same robot as the URDF."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from quadcrawl.config import ControllerParams
from quadcrawl.robot.description import LEGS, load_description
from quadcrawl.robot.mjcf import add_robot
from quadcrawl.robot.model import LegKinematics, RobotModel
from quadcrawl.sim.bridge import MjRobotIO

HYQ_MASS_KG = 86.774  # [kg] sum of the link masses of hyq_no_sensors.urdf
HYQ_FOOT_RADIUS_M = 0.02175  # [m] foot collision sphere of the URDF
TORQUE_LIMIT_NM = 150.0  # [Nm] URDF effort of every HyQ joint
N_CONFIGS = 50


@pytest.fixture(scope="module")
def desc():
    return load_description("hyq")


@pytest.fixture(scope="module")
def robot(desc) -> RobotModel:
    return RobotModel(desc)


@pytest.fixture(scope="module")
def mj(desc):
    """(MjModel, MjData, MjRobotNames, MjRobotIO) of the robot alone (no terrain)."""
    spec = mujoco.MjSpec()
    names = add_robot(spec, desc)
    model = spec.compile()
    data = mujoco.MjData(model)
    return model, data, names, MjRobotIO(model, names)


def random_quat_xyzw(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


def random_states(robot: RobotModel, seed: int, n: int = N_CONFIGS):
    """n random (base_pos (3,), base_quat_xyzw (4,), joints (12,)) within the joint limits."""
    rng = np.random.default_rng(seed)
    for _ in range(n):
        yield (
            rng.uniform(-2.0, 2.0, 3),
            random_quat_xyzw(rng),
            rng.uniform(robot.joint_lower, robot.joint_upper),
        )


def test_total_mass_agrees_with_urdf(desc, robot, mj) -> None:
    model = mj[0]
    assert desc.total_mass == pytest.approx(HYQ_MASS_KG, abs=1e-3)
    assert robot.mass == pytest.approx(desc.total_mass, abs=1e-9)
    assert float(model.body_mass.sum()) == pytest.approx(desc.total_mass, abs=1e-9)
    trunk = model.body(mj[2].base_body).id
    assert float(model.body_subtreemass[trunk]) == pytest.approx(desc.total_mass, abs=1e-9)


def test_whole_body_com_agrees(robot, mj) -> None:
    model, data, names, io = mj
    trunk = model.body(names.base_body).id
    pdata = robot.model.createData()
    worst = 0.0
    for pos, quat, qj in random_states(robot, seed=1):
        io.set_state(data, pos, quat, qj)
        mujoco.mj_forward(model, data)
        com_pin = pin.centerOfMass(robot.model, pdata, robot.q_pin(pos, quat, qj))
        worst = max(worst, float(np.max(np.abs(data.subtree_com[trunk] - com_pin))))
    assert worst < 1e-9, f"largest CoM difference {worst:.3g} m"


def test_foot_positions_agree(robot, mj) -> None:
    model, data, names, io = mj
    pdata = robot.model.createData()
    worst = 0.0
    for pos, quat, qj in random_states(robot, seed=2):
        io.set_state(data, pos, quat, qj)
        mujoco.mj_forward(model, data)
        q = robot.q_pin(pos, quat, qj)
        pin.framesForwardKinematics(robot.model, pdata, q)
        for i, leg in enumerate(LEGS):
            p_mj = data.site_xpos[model.site(names.foot_sites[leg]).id]
            p_pin = pdata.oMf[int(robot.foot_frame_ids[i])].translation
            worst = max(worst, float(np.max(np.abs(p_mj - p_pin))))
    assert worst < 1e-9, f"largest foot position difference {worst:.3g} m"


def test_joint_limits_and_torque_limits_in_mujoco(desc, robot, mj) -> None:
    model, _, names, _ = mj
    for leg in LEGS:
        for jname, aname in zip(names.leg_joints[leg], names.actuators[leg], strict=True):
            urdf = desc.joints[jname]
            j = model.joint(jname)
            assert bool(model.jnt_limited[j.id])
            np.testing.assert_allclose(model.jnt_range[j.id], [urdf.lower, urdf.upper], atol=1e-12)
            np.testing.assert_allclose(model.jnt_actfrcrange[j.id], [-TORQUE_LIMIT_NM, TORQUE_LIMIT_NM], atol=1e-12)
            assert bool(model.jnt_actfrclimited[j.id])
            a = model.actuator(aname)
            assert bool(model.actuator_ctrllimited[a.id])
            np.testing.assert_allclose(model.actuator_ctrlrange[a.id], [-TORQUE_LIMIT_NM, TORQUE_LIMIT_NM], atol=1e-12)
            assert model.actuator_trnid[a.id, 0] == j.id
            assert model.actuator_gear[a.id, 0] == 1.0
    np.testing.assert_allclose(robot.torque_limits, TORQUE_LIMIT_NM)
    lower = [desc.joints[n].lower for n in robot.joint_names]
    upper = [desc.joints[n].upper for n in robot.joint_names]
    np.testing.assert_allclose(robot.joint_lower, lower)
    np.testing.assert_allclose(robot.joint_upper, upper)
    assert np.all(robot.joint_lower < robot.joint_upper)


def test_torque_limit_is_enforced_by_mujoco(robot, mj) -> None:
    """A command beyond the limit is clipped to 150 Nm (ctrlrange), in MuJoCo's actuator force."""
    model, data, _, io = mj
    mujoco.mj_resetData(model, data)
    io.set_state(data, np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, 0.0, 1.0]), np.zeros(12))
    tau = np.linspace(-400.0, 400.0, 12)
    io.write_torques(data, tau)
    mujoco.mj_forward(model, data)
    np.testing.assert_allclose(
        data.actuator_force[io.act_idx], np.clip(tau, -TORQUE_LIMIT_NM, TORQUE_LIMIT_NM), atol=1e-9
    )
    data.ctrl[:] = 0.0


def test_generalized_gravity_agrees(robot, mj) -> None:
    """qfrc_bias at zero velocity (MuJoCo) equals computeGeneralizedGravity (Pinocchio), joint by joint,
    and for the free joint after rotating MuJoCo's world-frame force into the base frame."""
    model, data, _, io = mj
    pdata = robot.model.createData()
    worst_j = worst_b = 0.0
    for pos, quat, qj in random_states(robot, seed=3, n=20):
        io.set_state(data, pos, quat, qj)  # zero velocities
        mujoco.mj_forward(model, data)
        g_pin = pin.computeGeneralizedGravity(robot.model, pdata, robot.q_pin(pos, quat, qj))
        worst_j = max(worst_j, float(np.max(np.abs(data.qfrc_bias[io.qvel_idx] - g_pin[robot.v_idx]))))
        R = pin.Quaternion(quat[3], *quat[:3]).toRotationMatrix()
        base = data.qfrc_bias[io.free_qvel : io.free_qvel + 6]
        worst_b = max(worst_b, float(np.max(np.abs(R.T @ base[:3] - g_pin[:3]))))
        worst_b = max(worst_b, float(np.max(np.abs(base[3:] - g_pin[3:6]))))
    assert worst_j < 1e-8, f"largest joint gravity torque difference {worst_j:.3g} Nm"
    assert worst_b < 1e-8, f"largest base gravity wrench difference {worst_b:.3g}"
    # and the free joint's vertical force at the identity is the weight
    io.set_state(data, np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]), np.zeros(12))
    mujoco.mj_forward(model, data)
    assert data.qfrc_bias[io.free_qvel + 2] == pytest.approx(HYQ_MASS_KG * 9.81, abs=1e-2)


def test_every_inertia_is_positive_definite(mj) -> None:
    model = mj[0]
    for body in range(1, model.nbody):  # body 0 is the world
        name = model.body(body).name
        assert model.body_mass[body] > 0, name
        i1, i2, i3 = model.body_inertia[body]  # principal moments [kg m^2]
        assert min(i1, i2, i3) > 0, (name, i1, i2, i3)
        slack = 1 - 1e-9  # triangle inequality of a physical inertia
        assert i1 + i2 >= i3 * slack and i2 + i3 >= i1 * slack and i1 + i3 >= i2 * slack, name


def test_pinocchio_inertias_are_positive_definite(robot) -> None:
    for i, inertia in enumerate(robot.model.inertias):
        if i == 0:
            continue  # the universe
        assert inertia.mass > 0, robot.model.names[i]
        assert np.linalg.eigvalsh(inertia.inertia).min() > 0, robot.model.names[i]


def test_foot_sphere_radius_is_urdf(desc, robot, mj) -> None:
    model, _, names, _ = mj
    assert desc.foot_radius == pytest.approx(HYQ_FOOT_RADIUS_M, abs=1e-12)
    assert robot.foot_radius == pytest.approx(HYQ_FOOT_RADIUS_M, abs=1e-12)
    for leg in LEGS:
        g = model.geom(names.foot_geoms[leg])
        assert model.geom_type[g.id] == mujoco.mjtGeom.mjGEOM_SPHERE
        assert model.geom_size[g.id, 0] == pytest.approx(HYQ_FOOT_RADIUS_M, abs=1e-12)
        # the sphere is centred on the foot frame (the site)
        site = model.site(names.foot_sites[leg])
        assert model.geom_bodyid[g.id] == model.site_bodyid[site.id]
        np.testing.assert_allclose(model.geom_pos[g.id], model.site_pos[site.id], atol=1e-12)


def test_default_posture_matches_urdf_sign_conventions(robot) -> None:
    """Defaults posture: feet below the hips, front feet ahead, hind behind, left at y > 0, right y < 0."""
    p = ControllerParams()
    posture = np.array([*p.posture_front, *p.posture_front, *p.posture_hind, *p.posture_hind])
    assert np.all(posture >= robot.joint_lower) and np.all(posture <= robot.joint_upper)
    feet = LegKinematics(robot).foot_positions(posture)
    data = robot.model.createData()
    q = robot.q_pin(np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]), posture)
    pin.forwardKinematics(robot.model, data, q)
    hips = np.array([data.oMi[robot.model.getJointId(robot.joint_names[3 * i])].translation for i in range(4)])
    for i, leg in enumerate(LEGS):
        assert feet[i, 2] < hips[i, 2] - 0.4, f"{leg}: foot not well below the hip"
        assert (feet[i, 0] > 0) == leg.endswith("F"), f"{leg}: foot x = {feet[i, 0]}"
        assert (hips[i, 0] > 0) == leg.endswith("F")
        assert (feet[i, 1] > 0) == leg.startswith("L"), f"{leg}: foot y = {feet[i, 1]}"
        assert (hips[i, 1] > 0) == leg.startswith("L")
    # left/right and front/hind mirror symmetry of the default stance
    np.testing.assert_allclose(feet[0], feet[1] * [1, -1, 1], atol=1e-9)
    np.testing.assert_allclose(feet[0], feet[2] * [-1, 1, 1], atol=1e-9)
