"""Carts and pulleys as MuJoCo bodies on a rope: the rope pulls only, the pulley halves the load, the cart's
tension on a slope, the loads dropped in, and the reported truth against MuJoCo's own constraint forces."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from quadcrawl.config import ControllerParams
from quadcrawl.controller import build_controller
from quadcrawl.errors import ScenarioError
from quadcrawl.robot.bounds import trunk_bounding_box
from quadcrawl.robot.description import load_description
from quadcrawl.sim.bodies import CartBody, PulleyBody, StartPose
from quadcrawl.sim.scenario import Cart, Pulley, parse_scenario
from quadcrawl.sim.world import World

G = 9.81  # [m/s^2]


def toy(item, cls, gravity=(0.0, 0.0, -G), **kw):
    """A world of a floor and a mocap 'trunk' at 0.6 m (moved by the test) with one rope body behind it."""
    spec = mujoco.MjSpec()
    spec.option.timestep = 0.001
    spec.option.gravity = list(gravity)
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.impratio = 10
    spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[20, 20, 0.1])
    trunk = spec.worldbody.add_body(name="trunk", pos=[0, 0, 0.6], mocap=True)
    trunk.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.4, 0.2, 0.07], contype=0, conaffinity=0)
    pose = StartPose(np.array([0.0, 0.0, 0.6]), 0.0)
    body = cls(spec, item, 0, "trunk", pose, lambda x: 0.0, **kw)
    model = spec.compile()
    data = mujoco.MjData(model)
    body.bind(model)
    mujoco.mj_forward(model, data)
    return model, data, body


def settle(model, data, body, seconds: float) -> None:
    for _ in range(int(round(seconds / model.opt.timestep))):
        body.before_step(model, data, data.time)
        mujoco.mj_step(model, data)


def test_pulley_at_rest_pulls_the_trunk_back_with_half_the_load() -> None:
    model, data, body = toy(Pulley(mass_kg=15.0), PulleyBody)
    tendon = model.tendon(body.tendon).id
    assert data.ten_length[tendon] < body.rope_length_m  # slack at the start: the load on the floor
    assert body.tension(data) == 0.0
    model.tendon_range[tendon, 1] = data.ten_length[tendon] - 0.3  # as if the robot walked 0.3 m away
    settle(model, data, body, 3.0)
    assert body.lift(data) == pytest.approx(0.15, abs=2e-3)  # a moving pulley: half the rope's travel
    point, force = body.force_on_trunk(data)
    # the two strands are 0.12 m apart over about 2.3 m: cos a = 0.9993, so m g / (2 cos a) = 73.6 N
    assert body.tension(data) == pytest.approx(body.static_tension(model, data), rel=1e-5)
    assert body.tension(data) == pytest.approx(15.0 * G / 2, rel=2e-3)
    np.testing.assert_allclose(force, [-body.tension(data), 0.0, 0.0], atol=1e-6)  # horizontal, backwards
    np.testing.assert_allclose(point, [-0.6, 0.0, 0.68], atol=1e-12)


def test_cart_rope_goes_tight_when_pulled_and_slack_when_the_cart_runs_ahead() -> None:
    model, data, body = toy(Cart(mass_kg=12.0), CartBody)
    chassis = model.body(body.chassis).id
    settle(model, data, body, 0.5)
    assert body.tension(data) == 0.0 and body.rope_length(data) < 1.0  # 2 cm of slack at the start
    x0 = data.xpos[chassis, 0]
    tight = []
    for _ in range(1500):  # the trunk pulls forward at 0.4 m/s for 1.5 s
        data.mocap_pos[0, 0] += 0.4 * model.opt.timestep
        settle(model, data, body, model.opt.timestep)
        tight.append(body.tension(data))
    assert max(tight) > 10.0  # it pulled
    assert data.xpos[chassis, 0] - x0 > 0.5  # the cart followed
    assert body.rope_length(data) == pytest.approx(1.0, abs=0.02)  # the rope's length, stretched 1-2 %
    _, force = body.force_on_trunk(data)
    assert force[0] < 0.0  # the trunk is pulled back
    for _ in range(200):  # the trunk stops dead; the rolling cart runs on and the rope goes slack
        settle(model, data, body, model.opt.timestep)
    assert body.rope_length(data) < 1.0 - 1e-3
    assert body.tension(data) == 0.0
    np.testing.assert_array_equal(body.force_on_trunk(data)[1], 0.0)


def test_cart_held_on_a_slope_pulls_m_g_sin_slope_and_more_with_each_load() -> None:
    """A 22 deg slope as tilted gravity; no rolling friction, so at rest the rope alone holds m g sin 22."""
    slope = math.radians(22.0)
    gravity = (-G * math.sin(slope), 0.0, -G * math.cos(slope))
    item = Cart(mass_kg=12.0, loads=((2.0, 10.0), (4.0, 5.0)))
    model, data, body = toy(item, CartBody, gravity=gravity, rolling_friction_m=0.0)
    chassis = model.body(body.chassis).id
    for t_end, mass in ((2.0, 12.0), (4.0, 22.0), (6.0, 27.0)):
        settle(model, data, body, t_end - data.time - 0.001)
        assert body.carried_mass() == pytest.approx(mass)
        assert model.body_subtreemass[chassis] == pytest.approx(mass, abs=1e-3)  # mj_setConst ran
        _, force = body.force_on_trunk(data)
        assert -force[0] == pytest.approx(mass * G * math.sin(slope), rel=5e-3)
        assert np.linalg.norm(data.cvel[chassis]) < 1e-3  # at rest
        settle(model, data, body, 0.001)  # the next load drops on this tick


def cart_world() -> tuple[World, CartBody]:
    scenario = parse_scenario({"name": "c", "duration_s": 5.0, "disturbance": [{"type": "cart", "mass_kg": 27.0}]}, "t")
    ctrl = build_controller(ControllerParams())
    world = World(scenario, ctrl.posture, robot=ctrl.robot)
    return world, world.bodies[0]


def test_world_truth_equals_mujocos_constraint_force_on_the_trunk() -> None:
    world, cart = cart_world()
    model, data = world.model, world.data
    tendon = model.tendon(cart.tendon).id
    model.tendon_range[tendon, 1] = data.ten_length[tendon] - 0.03  # the rope stretched by 3 cm: it pulls
    mujoco.mj_forward(model, data)
    rows = np.flatnonzero(
        (data.efc_type[: data.nefc] == mujoco.mjtConstraint.mjCNSTR_LIMIT_TENDON) & (data.efc_id[: data.nefc] == tendon)
    )
    assert rows.size == 1 and data.efc_force[rows[0]] > 50.0
    only_rope = np.zeros(data.nefc)
    only_rope[rows] = data.efc_force[rows]
    qfrc = np.zeros(model.nv)
    mujoco.mj_mulJacTVec(model, data, qfrc, only_rope)  # J^T f of the rope's constraint row alone
    dof = model.jnt_dofadr[model.joint(world.names.free_joint).id]
    trunk = world.trunk_body
    R = data.xmat[trunk].reshape(3, 3)
    force = qfrc[dof : dof + 3]  # the free joint: force in world axes, torque about the body origin in body axes
    torque_about_com = R @ qfrc[dof + 3 : dof + 6] + np.cross(data.xpos[trunk] - data.subtree_com[trunk], force)
    truth = world.external_wrench_truth()
    np.testing.assert_allclose(truth[:3], force, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(truth[3:], torque_about_com, rtol=1e-9, atol=1e-9)
    # the legs feel nothing of the rope: it is tied to the trunk
    np.testing.assert_allclose(qfrc[world.io.qvel_idx], 0.0, atol=1e-9)


def test_trunk_bounding_box_holds_the_default_attachment() -> None:
    lo, hi = trunk_bounding_box(load_description("hyq"))
    np.testing.assert_allclose(lo, [-0.645, -0.298, -0.104], atol=2e-3)  # HyQ's trunk mesh, 1.29 m long
    np.testing.assert_allclose(hi, [0.645, 0.298, 0.270], atol=2e-3)
    assert np.all(lo < [-0.6, 0.0, 0.08]) and np.all([-0.6, 0.0, 0.08] < hi)


def test_attachment_outside_the_trunk_is_refused_naming_the_field() -> None:
    scenario = parse_scenario(
        {
            "name": "c",
            "duration_s": 5.0,
            "disturbance": [{"type": "pulley", "mass_kg": 15.0, "attach_in_base": [-0.9, 0, 0]}],
        },
        "t",
    )
    ctrl = build_controller(ControllerParams())
    with pytest.raises(
        ScenarioError, match=r"disturbance\[0\]\.attach_in_base: \[-0.9, 0.0, 0.0\] is outside the trunk"
    ):
        World(scenario, ctrl.posture, robot=ctrl.robot)


@pytest.mark.parametrize(
    ("item", "field", "problem"),
    [
        ({"type": "cart", "mass_kg": 0.0}, r"disturbance\[0\]\.mass_kg", "must be > 0"),
        ({"type": "pulley", "mass_kg": -1.0}, r"disturbance\[0\]\.mass_kg", "must be > 0"),
        (
            {"type": "cart", "mass_kg": 12.0, "loads": [[-1.0, 5.0]]},
            r"disturbance\[0\]\.loads\[0\]\[0\]",
            "must be >= 0",
        ),
        ({"type": "cart", "mass_kg": 12.0, "loads": [[1.0, 0.0]]}, r"disturbance\[0\]\.loads\[0\]\[1\]", "must be > 0"),
        ({"type": "cart", "mass_kg": 12.0, "loads": [[1.0, 5], [11.0, 5]]}, r"loads\[1\]\[0\]", "after the run's end"),
        ({"type": "cart", "mass_kg": 12.0, "rope_length_m": 0.0}, r"disturbance\[0\]\.rope_length_m", "must be > 0"),
    ],
)
def test_bad_disturbance_values_name_the_field(item: dict, field: str, problem: str) -> None:
    with pytest.raises(ScenarioError, match=rf"{field}: .*{problem}"):
        parse_scenario({"name": "c", "duration_s": 10.0, "disturbance": [item]}, "t")


def test_crawling_away_lifts_the_pulley_load_and_feels_half_its_weight() -> None:
    """Closed loop, 10 s of the built-in ``pull``: the robot walks away, the load lifts, the rope pulls the
    trunk back with m g / 2 (the strands' angle included); the observer sees it."""
    from quadcrawl.sim.runner import RunOptions, run_scenario
    from quadcrawl.sim.scenario import apply_overrides, load_scenario

    scenario = apply_overrides(load_scenario("pull"), duration_s=10.0)
    res = run_scenario(scenario, RunOptions(write_log=False))
    assert not res.metrics["fell"]
    t, wrench = res.series["t"], res.series["wrench_true"]
    late = t > 7.0
    assert np.mean(wrench[late, 0]) == pytest.approx(-15.0 * G / 2, rel=0.05)  # ~75 N backwards
    assert np.max(np.abs(wrench[late, 1])) < 5.0  # a horizontal pull straight back
    assert np.all(wrench[t < 0.2, :3] == 0.0)  # slack at the start: nothing yet
    est = res.series["wrench_est"]
    assert np.mean(est[late, 0]) == pytest.approx(np.mean(wrench[late, 0]), abs=15.0)


@pytest.mark.slow
@pytest.mark.parametrize(
    "name",
    [
        "wheelbarrow",
        "pull",
        "payload",
    ],
)
def test_disturbance_scenarios_reach_their_goals_at_the_defaults(name: str) -> None:
    """The built-in scenarios of issue 12 at the default parameters (compensation on)."""
    from quadcrawl.sim.runner import RunOptions, run_scenario
    from quadcrawl.sim.scenario import load_scenario

    m = run_scenario(load_scenario(name), RunOptions(write_log=False)).metrics
    assert m["success"], m["warnings"]
