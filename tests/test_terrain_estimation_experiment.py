"""The pallet scenario and the Section VI-C/D terrain-estimation experiment (plain fit vs smart estimator)."""

from __future__ import annotations

import json
import math

import mujoco
import numpy as np
import pytest

from quadcrawl.config import ControllerParams
from quadcrawl.sim.runner import make_controller
from quadcrawl.sim.scenario import Box, load_scenario
from quadcrawl.sim.world import World

HEIGHT_TOL_M = 1e-6  # [m] ray-cast heights against the box's top
RAY_TOP_M = 2.0  # [m] rays start this high
LEFT_FEET_Y_M = (0.25, 0.30, 0.36)  # [m] where HyQ's left feet walk (y ~ +0.30)
RIGHT_FEET_Y_M = (-0.20, -0.25, -0.33)  # [m] and its right feet (y ~ -0.25)


def _ray_down(world: World, x: float, y: float) -> tuple[float, int]:
    """Height [m] of the first static surface under (x, y) and the id of the body that owns it."""
    geom_id = np.zeros(1, dtype=np.int32)
    dist = mujoco.mj_ray(
        world.model, world.data, np.array([x, y, RAY_TOP_M]), np.array([0.0, 0.0, -1.0]), None, 1, -1, geom_id
    )
    assert dist >= 0.0, f"nothing under ({x}, {y})"
    return RAY_TOP_M - dist, int(world.model.geom_bodyid[geom_id[0]])


def test_pallet_scenario_puts_the_box_under_the_left_feet_only() -> None:
    scn = load_scenario("pallet")
    assert scn.description and scn.command.at(0.0) == (0.1, 0.0, 0.0) and scn.perception.mode == "blind"
    (box,) = [e for e in scn.terrain if isinstance(e, Box)]
    x0, x1 = box.position[0] - box.size[0] / 2, box.position[0] + box.size[0] / 2
    y0, y1 = box.position[1] - box.size[1] / 2, box.position[1] + box.size[1] / 2
    h = box.size[2]
    assert 0.05 <= h <= 0.15 and box.yaw_deg == 0.0
    assert 0.10 <= y0 <= 0.20 and y1 >= 0.45  # under the left feet, clear of the right ones
    assert x0 > 0.6 and x1 - x0 >= 1.2 and scn.goal.x_m is not None and scn.goal.x_m > x1
    assert scn.duration_s * 0.1 > scn.goal.x_m  # time enough to walk to the goal at 0.1 m/s

    ctrl = make_controller(ControllerParams.from_table(scn.controller), scn.command.at)
    world = World(scn, ctrl.posture, robot=ctrl.robot)
    feet = world.data.site_xpos[world.io.foot_site]
    assert np.all(feet[:, 0] < x0 - 0.2)  # the robot starts before the pallet, on the ground
    for x in np.linspace(x0 + 0.05, x1 - 0.05, 5):
        for y in LEFT_FEET_Y_M:
            z, body = _ray_down(world, float(x), y)
            assert body == 0 and z == pytest.approx(h, abs=HEIGHT_TOL_M), (x, y)
        for y in RIGHT_FEET_Y_M:
            z, body = _ray_down(world, float(x), y)
            assert body == 0 and z == pytest.approx(0.0, abs=HEIGHT_TOL_M), (x, y)
    for x in (x0 - 0.1, x1 + 0.1):  # before and past it: ground under the left feet too
        assert _ray_down(world, x, LEFT_FEET_Y_M[1])[0] == pytest.approx(0.0, abs=HEIGHT_TOL_M)


def test_closed_form_e_ls_on_a_rectangle() -> None:
    from quadcrawl.estimation.terrain_plane import vertical_fit
    from quadcrawl.experiments.terrain_estimation import _closed_form_e_ls

    xy = np.array([[0.37, 0.33], [0.37, -0.33], [-0.37, 0.33], [-0.37, -0.33]])  # LF, RF, LH, RH
    h = 0.1
    for raised, expected in (([1, 0, 0, 0], h / 2), ([1, 0, 1, 0], 0.0), ([1, 0, 0, 1], h)):
        up = np.array(raised, dtype=bool)
        assert _closed_form_e_ls(xy, up, h) == pytest.approx(expected, abs=1e-12)
        feet = np.column_stack([xy, h * up])
        assert vertical_fit(feet).residual == pytest.approx(expected, abs=1e-12)


@pytest.mark.slow
def test_terrain_estimation_experiment(tmp_path) -> None:
    from quadcrawl.experiments.terrain_estimation import EXPERIMENT

    assert EXPERIMENT.name == "terrain-estimation" and EXPERIMENT.description
    result = EXPERIMENT.run(tmp_path)
    png = tmp_path / "terrain_estimation.png"
    assert str(png) in result.files and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    json.dumps(result.numbers, allow_nan=False)  # what run_experiment writes must serialise
    n = result.numbers
    h = n["pallet_height_m"]
    for est in ("vertical", "smart"):
        assert not n["pallet"][est]["fell"] and n["pallet"][est]["goal_reached"], est
        assert not n["diamond"]["estimators"][est]["fell"] and n["diamond"]["estimators"][est]["diamond_found"]
    e = n["e_ls_m"]
    assert 0.25 * h < e["one_foot"] < h  # ~h/2 on a rectangle, depends on the stance's shape
    assert 0.0 < e["lateral_pair"] < 0.1 * h  # the lateral pair: nearly coplanar feet
    assert 0.6 * h < e["diamond"] < 1.4 * h  # ~h on a rectangle
    assert all(math.isfinite(v) and v > 0.0 for v in e.values() if v is not None)
    # Section VI-D: the smart estimator keeps the trunk level while one foot is on the pallet ...
    plain, smart = n["one_foot_trunk"]["vertical"], n["one_foot_trunk"]["smart"]
    assert smart["steady_com_z_excursion_m"] < plain["steady_com_z_excursion_m"]
    assert smart["roll_excursion_deg"] < plain["roll_excursion_deg"]
    # ... and the plane with the diamond (the raised feet's terms cancel)
    d_plain, d_smart = (n["diamond"]["estimators"][k] for k in ("vertical", "smart"))
    tilt = {k: math.hypot(d["plane_roll_deg"], d["plane_pitch_deg"]) for k, d in (("v", d_plain), ("s", d_smart))}
    assert tilt["s"] < tilt["v"]
    assert result.passed is True
