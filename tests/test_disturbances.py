"""Disturbances: closed-form wrenches, push windows, random steps, and MuJoCo's xfrc_applied convention."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from quadcrawl.sim.disturbances import Disturbances
from quadcrawl.sim.scenario import Cart, Pulley, Push, RandomSteps, Wrench

DT = 0.001  # [s]


def rotation(seed: int) -> np.ndarray:
    """A random rotation matrix (3, 3) from a fixed seed."""
    q = np.random.default_rng(seed).normal(size=4)
    q /= np.linalg.norm(q)
    mat = np.zeros(9)
    mujoco.mju_quat2Mat(mat, q)
    return mat.reshape(3, 3)


def test_force_at_an_offset_point_gives_lever_arm_torque() -> None:
    R_WB, p_WB = rotation(1), np.array([0.3, -0.2, 0.6])
    point, force, torque = (
        np.array([-0.6, 0.1, 0.08]),
        np.array([10.0, -20.0, 5.0]),
        np.array([1.0, 2.0, -3.0]),
    )
    d = Disturbances((Wrench(tuple(point), tuple(force), tuple(torque)),), np.random.default_rng(0), DT)
    f, tau, p = d.wrench_at(0.0, R_WB, p_WB)
    np.testing.assert_allclose(f, force, atol=1e-12)
    np.testing.assert_allclose(tau, np.cross(R_WB @ point, force) + torque, atol=1e-12)
    np.testing.assert_allclose(p, p_WB + R_WB @ point, atol=1e-12)


def test_forces_at_two_points_sum_about_the_base_origin() -> None:
    R_WB, p_WB = rotation(2), np.array([1.0, 2.0, 0.5])
    a, b = np.array([0.5, 0.0, 0.0]), np.array([-0.5, 0.2, 0.1])
    fa, fb = np.array([0.0, 0.0, 40.0]), np.array([0.0, 30.0, 0.0])
    items = (
        Wrench(tuple(a), tuple(fa)),
        Push(t=0.0, duration_s=1.0, force=tuple(fb), point_in_base=tuple(b)),
    )
    f, tau, p = Disturbances(items, np.random.default_rng(0), DT).wrench_at(0.5, R_WB, p_WB)
    np.testing.assert_allclose(f, fa + fb, atol=1e-12)
    np.testing.assert_allclose(tau, np.cross(R_WB @ a, fa) + np.cross(R_WB @ b, fb), atol=1e-12)
    np.testing.assert_allclose(p, p_WB, atol=0.0)


def test_push_is_active_only_in_its_window() -> None:
    d = Disturbances((Push(t=2.0, duration_s=0.3, force=(0.0, 100.0, 0.0)),), np.random.default_rng(0), DT)
    eye, origin = np.eye(3), np.zeros(3)
    for t, expected in [
        (0.0, 0.0),
        (1.999, 0.0),
        (2.0, 100.0),
        (2.15, 100.0),
        (2.299, 100.0),  # the last 1 ms tick of the window (windows are on the tick grid, +-dt/2)
        (2.3, 0.0),
        (5, 0),
    ]:
        f, tau, _ = d.wrench_at(t, eye, origin)
        np.testing.assert_allclose(f, [0.0, expected, 0.0], atol=0.0, err_msg=f"t = {t}")
        np.testing.assert_allclose(tau, 0.0, atol=0.0)


def _magnitudes(item: RandomSteps, seed: int, n: int) -> np.ndarray:
    d = Disturbances((item,), np.random.default_rng(seed), DT)
    direction = np.asarray(item.direction) / np.linalg.norm(item.direction)
    return np.array([d.wrench_at(k * DT, np.eye(3), np.zeros(3))[0] @ direction for k in range(n)])


def test_random_steps_levels_stay_in_range_and_hold_for_hold_s() -> None:
    item = RandomSteps(magnitude_n=(40.0, 200.0), hold_s=(1.0, 3.0), direction=(0.0, 2.0, 0.0))
    dt = 0.01  # a coarse sampling period keeps the test fast; levels change in continuous time [s]
    d = Disturbances((item,), np.random.default_rng(5), dt)
    forces = np.array([d.wrench_at(k * dt, np.eye(3), np.zeros(3))[0] for k in range(6_000)])
    np.testing.assert_allclose(forces[:, [0, 2]], 0.0, atol=0.0)  # along the normalised direction only
    magnitude = forces[:, 1]
    assert magnitude.min() >= 40.0 and magnitude.max() <= 200.0
    changes = np.flatnonzero(np.diff(magnitude) != 0.0) + 1
    holds = np.diff(np.concatenate(([0], changes))) * dt
    assert len(holds) >= 15  # 60 s of 1-3 s levels
    assert holds.min() >= 1.0 - dt - 1e-9 and holds.max() <= 3.0 + dt + 1e-9
    assert np.ptp(magnitude) > 80.0


def test_random_steps_noise_is_white_with_its_std() -> None:
    noisy = RandomSteps(magnitude_n=(40.0, 200.0), hold_s=(1.0, 3.0), noise_std_n=20.0)
    clean = RandomSteps(magnitude_n=(40.0, 200.0), hold_s=(1.0, 3.0))
    n = 5_000
    noise = _magnitudes(noisy, 9, n) - _magnitudes(clean, 9, n)  # same levels from the same seed
    assert abs(noise.mean()) < 4 * 20.0 / math.sqrt(n)
    assert noise.std() == pytest.approx(20.0, rel=0.05)  # the std's own standard error is 1 %
    assert abs(np.corrcoef(noise[:-1], noise[1:])[0, 1]) < 0.06  # uncorrelated sample to sample


def test_random_steps_are_deterministic_and_independent_of_query_order() -> None:
    item = RandomSteps(magnitude_n=(0.0, 50.0), hold_s=(0.2, 0.5), noise_std_n=5.0)
    a = Disturbances((item,), np.random.default_rng(11), DT)
    b = Disturbances((item,), np.random.default_rng(11), DT)
    c = Disturbances((item,), np.random.default_rng(12), DT)
    times = [0.0, 0.4, 3.7, 1.2, 9.9, 0.4]
    fa = [a.wrench_at(t, np.eye(3), np.zeros(3))[0] for t in times]
    fb = [b.wrench_at(t, np.eye(3), np.zeros(3))[0] for t in reversed(times)][::-1]
    np.testing.assert_array_equal(fa, fb)
    assert not np.array_equal(fa, [c.wrench_at(t, np.eye(3), np.zeros(3))[0] for t in times])
    a.reset()
    np.testing.assert_array_equal(fa, [a.wrench_at(t, np.eye(3), np.zeros(3))[0] for t in times])


@pytest.mark.parametrize("item", [Cart(mass_kg=27.0), Pulley(mass_kg=15.0)])
def test_cart_and_pulley_are_bodies_not_forces(item: Cart | Pulley) -> None:
    """Carts and pulleys are MuJoCo bodies on ropes (tests/test_bodies.py): the force sum skips them."""
    d = Disturbances((Push(0.0, 1.0, (1.0, 0.0, 0.0)), item), np.random.default_rng(0), DT)
    assert d.items == (Push(0.0, 1.0, (1.0, 0.0, 0.0)),)
    f, tau, _ = d.wrench_at(0.5, np.eye(3), np.zeros(3))
    np.testing.assert_allclose(f, [1.0, 0.0, 0.0], atol=0.0)


FREE_BOX = """
<mujoco>
  <option gravity="0 0 0" timestep="0.001"/>
  <worldbody>
    <body name="trunk" pos="0.2 -0.1 0.7" quat="0.9 0.1 0.3 -0.2">
      <freejoint/>
      <geom type="box" size="0.4 0.2 0.1" pos="0.15 0.05 -0.03" density="1000"/>
    </body>
  </worldbody>
</mujoco>
"""


def test_xfrc_applied_shifts_the_torque_to_the_com_and_accelerates_as_newton_euler() -> None:
    model = mujoco.MjModel.from_xml_string(FREE_BOX)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    trunk = model.body("trunk").id
    point, force, torque = (-0.6, 0.0, 0.08), (15.0, -40.0, 25.0), (2.0, 0.0, -1.0)
    d = Disturbances((Wrench(point, force, torque),), np.random.default_rng(0), DT)
    d.apply(model, data, trunk, 0.0)

    R_WB, p_WB, p_WC = data.xmat[trunk].reshape(3, 3), data.xpos[trunk], data.xipos[trunk]
    assert np.linalg.norm(p_WB - p_WC) > 0.1  # the CoM is off the body origin, so the shift matters
    lever = p_WB + R_WB @ np.array(point) - p_WC
    tau_com = np.cross(lever, force) + np.array(torque)
    np.testing.assert_allclose(data.xfrc_applied[trunk], np.concatenate((force, tau_com)), atol=1e-12)
    np.testing.assert_allclose(d.last_force_in_world, force, atol=0.0)
    np.testing.assert_allclose(d.last_torque_about_com_in_world, tau_com, atol=1e-12)

    mujoco.mj_forward(model, data)  # at rest: a_C = F / m, alpha = I_W^-1 tau_C
    mass = model.body_mass[trunk]
    R_WI = data.ximat[trunk].reshape(3, 3)
    inertia_in_world = R_WI @ np.diag(model.body_inertia[trunk]) @ R_WI.T
    alpha = np.linalg.solve(inertia_in_world, tau_com)
    a_com = np.array(force) / mass
    a_origin = a_com + np.cross(alpha, p_WB - p_WC)  # free joint: linear part is the body origin's
    np.testing.assert_allclose(data.qacc[:3], a_origin, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(data.qacc[3:6], R_WB.T @ alpha, rtol=1e-9, atol=1e-9)  # angular: body frame


def test_apply_writes_zero_outside_a_push() -> None:
    model = mujoco.MjModel.from_xml_string(FREE_BOX)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    trunk = model.body("trunk").id
    d = Disturbances((Push(t=1.0, duration_s=0.2, force=(100.0, 0.0, 0.0)),), np.random.default_rng(0), DT)
    d.apply(model, data, trunk, 1.1)
    assert data.xfrc_applied[trunk, 0] == 100.0
    d.apply(model, data, trunk, 1.2)
    np.testing.assert_array_equal(data.xfrc_applied[trunk], 0.0)
    np.testing.assert_array_equal(d.last_force_in_world, 0.0)
