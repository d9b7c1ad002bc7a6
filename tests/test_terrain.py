"""Terrain: every element is where the scenario puts it, checked by vertical ray casts on the world."""

from __future__ import annotations

import math
from typing import Any

import mujoco
import numpy as np
import pytest

from quadcrawl.sim.scenario import load_scenario, parse_scenario
from quadcrawl.sim.terrain import TerrainInfo, build_terrain, ground_profile

TOL = 1e-6  # ray-cast heights against closed forms [m]
RAY_TOP = 10.0  # rays start this high [m]


def build(terrain: list[dict[str, Any]], seed: int = 0) -> tuple[mujoco.MjModel, mujoco.MjData, TerrainInfo]:
    scenario = parse_scenario({"name": "t", "duration_s": 1.0, "terrain": terrain}, "test")
    spec = mujoco.MjSpec()
    info = build_terrain(spec, scenario, np.random.default_rng(seed))
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data, info


def ray_down(model: mujoco.MjModel, data: mujoco.MjData, x: float, y: float = 0.0) -> tuple[float, str]:
    """Height [m] of the first surface under (x, y) and the name of the geom hit."""
    geom_id = np.zeros(1, dtype=np.int32)
    dist = mujoco.mj_ray(model, data, np.array([x, y, RAY_TOP]), np.array([0.0, 0.0, -1.0]), None, 1, -1, geom_id)
    assert dist >= 0.0, f"nothing under ({x}, {y})"
    return RAY_TOP - dist, model.geom(int(geom_id[0])).name


def test_ramp_heights_before_on_and_after() -> None:
    angle, x0, length = 15.0, 1.0, 2.0
    model, data, info = build([{"type": "ramp", "x": x0, "length": length, "angle_deg": angle}])
    rise = length * math.tan(math.radians(angle))
    assert ray_down(model, data, 0.5)[0] == pytest.approx(0.0, abs=TOL)
    z_mid, name = ray_down(model, data, x0 + length / 2)
    assert name.startswith("terrain/ramp") and z_mid == pytest.approx(rise / 2, abs=TOL)
    for frac in (0.1, 0.37, 0.9):
        z, _ = ray_down(model, data, x0 + frac * length, 0.7)
        assert z == pytest.approx(frac * rise, abs=TOL)
    assert ray_down(model, data, x0 + length + 0.3)[0] == pytest.approx(rise, abs=TOL)
    assert ray_down(model, data, 20.0)[0] == pytest.approx(rise, abs=TOL)
    assert info.profile.height_at(x0 + length / 2) == pytest.approx(rise / 2, abs=1e-12)
    assert info.profile.end_height == pytest.approx(rise, abs=1e-12)
    assert info.course_end_x == pytest.approx(x0 + length)


def test_down_ramp_keeps_the_ground_solid() -> None:
    model, data, info = build([{"type": "ramp", "x": 0.0, "length": 1.0, "angle_deg": -20.0, "width": 2.0}])
    drop = math.tan(math.radians(20.0))
    assert ray_down(model, data, -3.0)[0] == pytest.approx(0.0, abs=TOL)
    assert ray_down(model, data, 0.5)[0] == pytest.approx(-drop / 2, abs=TOL)
    assert ray_down(model, data, 4.0)[0] == pytest.approx(-drop, abs=TOL)
    # The plane lies at the lowest course height, so nothing under the course is hollow.
    ground = model.geom("terrain/ground")
    assert ground.type[0] == mujoco.mjtGeom.mjGEOM_PLANE and data.geom_xpos[ground.id][2] == pytest.approx(-drop)
    # Beside the 2 m wide ramp the ground is lower, but still there.
    assert ray_down(model, data, 0.5, 1.5)[0] < -drop / 2


def test_ramp_is_solid_under_its_slope() -> None:
    """A ray from the side, just below the slope, meets the ramp at once (no hollow under the tilted box)."""
    model, data, _ = build([{"type": "ramp", "x": 0.0, "length": 2.0, "angle_deg": 25.0, "width": 2.0}])
    geom_id = np.zeros(1, dtype=np.int32)
    for x in np.linspace(0.1, 1.9, 10):
        z = x * math.tan(math.radians(25.0)) - 0.05
        dist = mujoco.mj_ray(model, data, np.array([x, -3.0, z]), np.array([0.0, 1.0, 0.0]), None, 1, -1, geom_id)
        assert dist == pytest.approx(2.0, abs=1e-6)  # enters the ramp at its side, y = -1


def test_step_up_and_down() -> None:
    model, data, info = build([{"type": "step", "x": 1.0, "height": 0.15}, {"type": "step", "x": 2.0, "height": -0.25}])
    assert ray_down(model, data, 0.9)[0] == pytest.approx(0.0, abs=TOL)
    assert ray_down(model, data, 1.1)[0] == pytest.approx(0.15, abs=TOL)
    assert ray_down(model, data, 1.9)[0] == pytest.approx(0.15, abs=TOL)
    assert ray_down(model, data, 2.1)[0] == pytest.approx(-0.10, abs=TOL)
    assert ray_down(model, data, 15.0, 5.0)[0] == pytest.approx(-0.10, abs=TOL)
    np.testing.assert_allclose(info.profile.height_at(np.array([0.9, 1.0, 1.5, 2.0, 3.0])), [0, 0.15, 0.15, -0.1, -0.1])


@pytest.mark.parametrize("direction", ["up", "down"])
def test_straight_stairs_each_tread(direction: str) -> None:
    rise, tread, count, x0, h0 = 0.14, 0.48, 5, 1.5, 0.1
    model, data, info = build(
        [
            {"type": "step", "x": 0.5, "height": h0},
            {"type": "stairs", "x": x0, "rise": rise, "tread": tread, "count": count, "direction": direction},
        ]
    )
    sign = 1.0 if direction == "up" else -1.0
    assert ray_down(model, data, x0 - 0.2)[0] == pytest.approx(h0, abs=TOL)
    for k in range(count):
        for y in (0.0, 0.6):  # inside the 1.5 m default width
            z, name = ray_down(model, data, x0 + (k + 0.5) * tread, y)
            assert z == pytest.approx(h0 + sign * (k + 1) * rise, abs=TOL)
            # The lowest tread of a flight that goes down to the plane is the plane itself.
            assert name.startswith("terrain/stairs") or (direction == "down" and k == count - 1), name
    end = h0 + sign * count * rise
    assert ray_down(model, data, x0 + count * tread + 0.3)[0] == pytest.approx(end, abs=TOL)
    assert info.profile.end_height == pytest.approx(end)
    assert info.course_end_x == pytest.approx(x0 + count * tread)


def test_turning_stairs_yaw_each_step_and_land_along_the_final_heading() -> None:
    rise, tread, count, turn = 0.12, 0.4, 6, 90.0
    model, data, info = build(
        [{"type": "stairs", "x": 1.0, "rise": rise, "tread": tread, "count": count, "turn_deg": turn}]
    )
    p = np.array([1.0, 0.0])
    for k in range(count):
        yaw = math.radians(k * turn / count)
        quat = model.geom(f"terrain/stairs_{k}").quat
        np.testing.assert_allclose(quat, [math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)], atol=1e-9)
        heading = np.array([math.cos(yaw), math.sin(yaw)])
        centre = p + heading * tread / 2
        assert ray_down(model, data, *centre)[0] == pytest.approx((k + 1) * rise, abs=TOL)
        p = p + heading * tread
    final = np.array([math.cos(math.radians(turn)), math.sin(math.radians(turn))])
    for distance in (0.3, 2.0):
        z, name = ray_down(model, data, *(p + final * distance))
        assert name.startswith("terrain/landing") and z == pytest.approx(count * rise, abs=TOL)
    assert info.course_end_x == pytest.approx(1.0 + count * tread)


def test_box_stands_on_the_ground_where_it_is_put_and_is_yawed() -> None:
    size = (1.2, 0.4, 0.12)
    model, data, _ = build(
        [
            {"type": "step", "x": 1.0, "height": 0.2},
            {"type": "box", "position": [3.0, 1.0], "size": list(size), "yaw_deg": 90.0},
            {"type": "box", "position": [-2.0, 0.0], "size": [0.5, 0.5, 0.3]},
        ]
    )
    z, name = ray_down(model, data, 3.0, 1.0)
    assert name.startswith("terrain/box") and z == pytest.approx(0.2 + size[2], abs=TOL)
    # Yawed 90 deg: 0.5 m off centre along y is on the box, along x it is not.
    assert ray_down(model, data, 3.0, 1.5)[0] == pytest.approx(0.2 + size[2], abs=TOL)
    assert ray_down(model, data, 3.5, 1.0)[0] == pytest.approx(0.2, abs=TOL)
    assert ray_down(model, data, -2.0, 0.0)[0] == pytest.approx(0.3, abs=TOL)


STONES = {"type": "stones", "x": 1.0, "length": 1.0, "width": 0.8, "count": 25, "diameter": [0.04, 0.12]}


@pytest.mark.parametrize("diameter", [0.04, 0.12])
def test_a_kicked_stone_rolls_and_comes_to_rest(diameter: float) -> None:
    """A movable stone set rolling at 0.3 m/s rolls a few centimetres and stops (its rolling friction), then
    falls asleep; the same sphere without rolling friction (MuJoCo's default contact) is still rolling."""
    stones = {**STONES, "count": 1, "diameter": [diameter, diameter], "movable": True}
    travelled, speed, awake = [], [], []
    for rolling_friction in (True, False):
        model, data, info = build([stones])
        model.opt.enableflags |= int(mujoco.mjtEnableBit.mjENBL_SLEEP)
        body = model.body(info.movable_body_names[0])
        if not rolling_friction:
            model.geom_condim[body.geomadr[0]] = 3
        r, v0 = diameter / 2, 0.3
        for _ in range(200):  # settle on the ground
            mujoco.mj_step(model, data)
        dof = model.jnt_dofadr[body.jntadr[0]]
        data.qvel[dof : dof + 6] = [v0, 0.0, 0.0, 0.0, v0 / r, 0.0]  # rolling along +x without slipping
        x0 = float(data.xpos[body.id][0])
        for _ in range(6000):
            mujoco.mj_step(model, data)
        travelled.append(float(data.xpos[body.id][0]) - x0)
        speed.append(float(np.linalg.norm(data.qvel[dof : dof + 3])))
        awake.append(int(data.body_awake[body.id]))
    assert 0.02 < travelled[0] < 0.4, travelled
    assert speed[0] < 1e-3 and awake[0] == 0  # at rest and asleep: next to no cost to the physics from now on
    assert speed[1] > 0.25 and travelled[1] > 3.0 and awake[1] == 1  # a perfect sphere rolls on


def _scan_bumps(model: mujoco.MjModel, data: mujoco.MjData, xs: np.ndarray, ys: np.ndarray, ground: float) -> int:
    return sum(ray_down(model, data, float(x), float(y))[0] > ground + 1e-4 for x in xs for y in ys)


@pytest.mark.parametrize("movable", [True, False])
def test_stones_lie_in_their_area_on_the_ground(movable: bool) -> None:
    model, data, info = build([{"type": "step", "x": 0.5, "height": 0.1}, {**STONES, "movable": movable}])
    names = [model.geom(i).name for i in range(model.ngeom) if model.geom(i).name.startswith("terrain/stone")]
    assert len(names) == 25
    for name in names:
        geom = model.geom(name)
        r = geom.size[0]
        assert 0.02 - 1e-12 <= r <= 0.06 + 1e-12
        x, y, z = data.geom_xpos[geom.id]
        assert 1.0 <= x <= 2.0 and -0.4 <= y <= 0.4
        assert z == pytest.approx(0.1 + r, abs=1e-12)  # resting on the course ground
    if movable:
        assert len(info.movable_body_names) == 25
        for name in info.movable_body_names:
            body = model.body(name)
            assert model.jnt_type[body.jntadr[0]] == mujoco.mjtJoint.mjJNT_FREE
            r = model.geom(name).size[0]
            assert body.mass[0] == pytest.approx(2500.0 * 4.0 / 3.0 * math.pi * r**3, rel=1e-9)
    else:
        assert info.movable_body_names == () and model.nbody == 1
    inside = _scan_bumps(model, data, np.linspace(1.02, 1.98, 25), np.linspace(-0.38, 0.38, 20), 0.1)
    assert inside > 20
    outside_x = _scan_bumps(model, data, np.linspace(0.6, 0.93, 8), np.linspace(-0.5, 0.5, 8), 0.1)
    outside_y = _scan_bumps(model, data, np.linspace(1.0, 2.0, 8), np.array([-0.7, -0.5, 0.5, 0.7]), 0.1)
    assert outside_x == 0 and outside_y == 0


def test_bricks_have_their_size_random_yaw_and_density() -> None:
    size = [0.2, 0.1, 0.06]
    model, data, info = build(
        [
            {
                "type": "bricks",
                "x": 2.0,
                "length": 1.5,
                "width": 1.2,
                "count": 12,
                "movable": True,
                "size": size,
            }
        ]
    )
    assert info.movable_body_names == tuple(f"terrain/brick_{k}" for k in range(12))
    yaws = []
    for name in info.movable_body_names:
        geom = model.geom(name)
        np.testing.assert_allclose(geom.size, np.array(size) / 2, atol=1e-12)
        body = model.body(name)
        assert body.mass[0] == pytest.approx(2000.0 * np.prod(size), rel=1e-9)
        x, y, z = data.xpos[body.id]
        assert 2.0 <= x <= 3.5 and -0.6 <= y <= 0.6 and z == pytest.approx(0.03, abs=1e-12)
        q = data.xquat[body.id]
        assert abs(q[1]) < 1e-12 and abs(q[2]) < 1e-12  # flat: yaw only
        yaws.append(2 * math.atan2(q[3], q[0]))
    assert np.ptp(yaws) > 0.5
    assert ray_down(model, data, 1.8)[0] == pytest.approx(0.0, abs=TOL)


def _stone_positions(seed: int) -> np.ndarray:
    model, data, _ = build([STONES, {"type": "bricks", "x": 2.5, "length": 1, "width": 1, "count": 5}], seed)
    return np.array([data.geom_xpos[i] for i in range(model.ngeom) if model.geom(i).name[8:13] in ("stone", "brick")])


def test_same_seed_same_world_other_seed_other_world() -> None:
    a, b, c = _stone_positions(3), _stone_positions(3), _stone_positions(4)
    assert a.shape == (30, 3)
    np.testing.assert_array_equal(a, b)
    assert np.abs(a - c).max() > 0.05


def test_friction_contact_bits_and_names() -> None:
    model, _, _ = build(
        [
            {"type": "ramp", "x": 0.0, "length": 1.0, "angle_deg": 10.0, "friction": 0.5},
            {"type": "stones", **{k: v for k, v in STONES.items() if k != "type"}, "friction": 1.1, "x": 2.0},
            {"type": "box", "position": [-3.0, 0.0], "size": [1, 1, 0.1]},
        ]
    )
    for i in range(model.ngeom):
        geom = model.geom(i)
        assert geom.name.startswith("terrain/")
        assert model.geom_contype[i] == 1 and model.geom_conaffinity[i] == 1
        expected = 0.5 if geom.name.startswith("terrain/ramp") else 1.1 if "stone" in geom.name else 0.8
        np.testing.assert_allclose(model.geom_friction[i], [expected, 0.005, 0.0001], atol=1e-12)


def test_profile_is_vectorised_and_matches_the_course() -> None:
    zoo = load_scenario("terrain-zoo")
    profile = ground_profile(zoo.terrain)
    xs = np.linspace(-2.0, 10.0, 121)
    zs = profile.height_at(xs)
    assert zs.shape == xs.shape
    np.testing.assert_allclose(zs, [profile.height_at(float(x)) for x in xs], atol=0.0)
    assert isinstance(profile.height_at(1.0), float)


def test_terrain_zoo_builds_and_its_stones_start_at_rest() -> None:
    zoo = load_scenario("terrain-zoo")
    spec = mujoco.MjSpec()
    info = build_terrain(spec, zoo, np.random.default_rng(zoo.seed))
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    xs = [0.5, 1.7, 3.2, 6.7, 7.5, 8.0]  # flat, ramp, after the step, first and third tread, after the stairs
    for x, z in zip(xs, info.profile.height_at(np.array(xs)), strict=True):
        assert ray_down(model, data, x, 0.3)[0] == pytest.approx(z, abs=TOL)
    for _ in range(100):
        mujoco.mj_step(model, data)
    assert np.all(np.isfinite(data.qvel)) and np.abs(data.qvel).max() < 0.5
    assert not any(data.warning.number)


def test_bricks_on_a_ramp_lie_flat_on_the_slope() -> None:
    """Bricks over a 10 deg ramp (Fig. 2's descending ramp) are tilted with it and rest on it, not in it."""
    angle = math.radians(10.0)
    model, data, info = build(
        [
            {"type": "ramp", "x": 0.0, "length": 3.0, "width": 2.0, "angle_deg": 10.0},
            {"type": "bricks", "x": 0.5, "length": 2.0, "width": 0.8, "count": 6, "movable": False},
        ]
    )
    bricks = [i for i in range(model.ngeom) if model.geom(i).name.startswith("terrain/brick")]
    assert len(bricks) == 6
    for g in bricks:
        R = data.geom_xmat[g].reshape(3, 3)
        normal = np.array([-math.sin(angle), 0.0, math.cos(angle)])  # the ramp's upward normal
        assert abs(abs(R[:, 2] @ normal) - 1.0) < 1e-9  # the brick's z axis is the slope normal
        x, _, z = data.geom_xpos[g]
        half_z = model.geom_size[g][2]
        # the brick's centre is half its height above the slope, measured along the normal
        assert (z - float(info.profile.height_at(x))) * math.cos(angle) == pytest.approx(half_z, abs=1e-9)
