"""The pallet scenario and the Section VI-C/D terrain-estimation experiment (plain fit vs smart estimator)."""

from __future__ import annotations

import json
import math

import mujoco
import numpy as np
import pytest

from quadcrawl.config import ControllerParams
from quadcrawl.controller import build_controller as make_controller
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

    ctrl = make_controller(ControllerParams.from_table(scn.controller))
    world = World(scn, ctrl.posture, robot=ctrl.robot)
    feet = world.feet_pos_in_world()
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


def _synthetic_run():
    """A made-up record: flat crawl, LF steps onto a 0.1 m pallet at t = 4 s, LH follows at t = 7.5 s.

    The CoM rises by 0.025 m with LF's first body motion on the pallet (t in [4, 5)), then moves up and down
    by 0.01 m (a square wave) until LH touches down; a spike at t = 7.8 s comes after that.
    """
    from quadcrawl.experiments.terrain_estimation import _Run

    rec = _Run()
    dt = 0.01
    for k in range(int(9.0 / dt)):
        t = k * dt
        z = 0.54
        if t >= 4.0:
            z += 0.025 * min(1.0, t - 4.0)
        if 5.0 <= t < 7.5:
            z += 0.01 * (int(t / 0.5) % 2)
        if 7.8 <= t < 7.9:
            z += 0.05
        rec.t.append(t)
        rec.com.append(np.array([0.1 * t, 0.0, z]))
        rec.base.append(np.array([0.1 * t, 0.0, z + 0.04]))
        rec.rpy.append(np.zeros(3))
    feet_flat = np.column_stack([[0.37, 0.37, -0.37, -0.37], [0.33, -0.33, 0.33, -0.33], np.full(4, 0.02)])
    for t_ev in np.arange(0.0, 9.0, 1.0):
        feet = feet_flat.copy()
        if t_ev >= 4.0:
            feet[0, 2] += 0.1
        if t_ev >= 8.0:
            feet[2, 2] += 0.1
        target = 0.54 + (0.025 if t_ev >= 4.0 else 0.0) + (0.004 if t_ev in (6.0, 7.0) else 0.0)
        rec.events.append({"t": float(t_ev), "feet": feet, "com_target_z": target})
    rec.touchdowns = [(3.9, "LF", np.array([0.5, 0.3, 0.12])), (7.5, "LH", np.array([0.9, 0.3, 0.12]))]
    return rec


def test_up_and_down_windows_and_figures() -> None:
    from quadcrawl.experiments.terrain_estimation import (
        FLAT_SKIP,
        _flat_window,
        _label_events,
        _level_motion,
        _one_foot_window,
    )

    rec = _synthetic_run()
    for ev in rec.events:
        ev["e_ls_true"] = 0.0
    _label_events(rec, 0.02, 0.1)
    # LF alone on the pallet from t = 4; the first body motion there (the common rise) is left out, and the
    # window ends at LH's touchdown on the pallet, not at the next body-motion start
    assert _one_foot_window(rec, 0.02, 0.1) == pytest.approx((5.0, 7.5))
    assert _flat_window(rec) == pytest.approx((float(FLAT_SKIP), 3.0))  # up to LF's step-on turn
    one = _level_motion(rec, _one_foot_window(rec, 0.02, 0.1))
    flat = _level_motion(rec, _flat_window(rec))
    assert one["com_z_excursion_m"] == pytest.approx(0.01)  # the square wave, neither the rise nor the spike
    assert one["com_z_std_m"] == pytest.approx(0.005, abs=5e-4)
    assert one["planned_com_z_range_m"] == pytest.approx(0.004)  # targets of the body motions at 5, 6, 7 s
    assert one["n_body_motions"] == 3
    assert flat["com_z_excursion_m"] == pytest.approx(0.0)
    assert flat["n_body_motions"] == 1 and flat["planned_com_z_range_m"] is None  # no range from one target
    assert one["com_z_mean_m"] - flat["com_z_mean_m"] == pytest.approx(
        0.025 + 0.004, abs=1e-4
    )  # rise + mean of the wave (2 of 5 half-periods up)
    # too short a phase or no flat stretch: no figures
    assert _level_motion(rec, None) is None
    rec.events = rec.events[:5]  # one body motion with LF on the pallet
    assert _one_foot_window(rec, 0.02, 0.1) is None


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
    # Section VI-D: the smart estimator removes the up-and-down motion while one foot is on the pallet (after
    # the one-off rise of ~h/4 that both make) and keeps the trunk level ...
    plain, smart = (n["pallet"][k]["up_and_down"] for k in ("vertical", "smart"))
    for ud in (plain, smart):
        assert 0.15 * h < ud["step_on_rise_m"] < 0.35 * h
        assert ud["one_foot_LF"]["n_body_motions"] >= 4 and ud["flat_ground"]["n_body_motions"] >= 3
    p1, s1 = plain["one_foot_LF"], smart["one_foot_LF"]
    assert s1["planned_com_z_range_m"] < 0.2 * p1["planned_com_z_range_m"]  # the plan: level vs up and down
    assert p1["planned_com_z_range_m"] > 0.05 * h
    assert s1["com_z_excursion_m"] < 0.75 * p1["com_z_excursion_m"]  # the true CoM: clearly smaller
    assert s1["com_z_std_m"] < 0.5 * p1["com_z_std_m"]
    assert s1["roll_excursion_deg"] < 0.5 * p1["roll_excursion_deg"]
    assert n["up_and_down_com_z_excursion_smart_m"] == pytest.approx(s1["com_z_excursion_m"], abs=1e-5)
    assert "LH's touchdown" in n["up_and_down_measured"]
    # ... and the plane with the diamond: the raised feet's terms cancel, both planes stay nearly level. (On
    # 6b3c848 the plain fit's was tilted 2.9 deg, the smart one's 0.5 deg: a foot landed 4 cm above the
    # pallet's top, its foothold on the plane instead of a step along it; with eq. (13) the feet land on the
    # pallets and the planes are 0.4 and 0.9 deg off level.)
    for d in n["diamond"]["estimators"].values():
        assert math.hypot(d["plane_roll_deg"], d["plane_pitch_deg"]) < 1.5, d
    assert result.passed is True
