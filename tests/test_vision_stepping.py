"""Vision stepping (Section IV-B, eqs. 14-15), clearance optimisation (IV-C, eq. 16) and the stair mode (VII-B)
as pure functions on synthetic height maps, against hand-worked cases; then the crawl planner driven on a
synthetic stairs map (the world follows the references)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from quadcrawl.config import ControllerParams
from quadcrawl.estimation.terrain_plane import terrain_roll_pitch
from quadcrawl.interface import Command, MapView
from quadcrawl.planning.body_motion import com_target_on_slope, support_triangle_target
from quadcrawl.planning.clearance import (
    APEX_CANDIDATES,
    apex_time_ratio,
    clearance_profile,
    optimise_clearance,
    quintic_share,
    swing_profile_share,
)
from quadcrawl.planning.crawl import CrawlPlanner
from quadcrawl.planning.stairs import conservative_foothold, detect_stairs, level_runs, resequence_leg
from quadcrawl.planning.state_machine import CrawlStateMachine, Phase
from quadcrawl.planning.vision import project_terrain_normal, swing_frame, vision_foothold
from synthetic import synthetic_state
from synthetic_map import GridMap, stairs_profile

LF, RF, LH, RH = range(4)


def flat(z: float) -> GridMap:
    return GridMap(lambda x, y: z + 0.0 * x)


# -- eq. (14) --------------------------------------------------------------------------------------------------
def test_eq14_takes_the_footholds_height_from_the_map_and_keeps_x_y() -> None:
    tg, used = vision_foothold(np.array([0.5, 0.1, 0.02]), flat(0.14))
    assert used and tg.tolist() == pytest.approx([0.5, 0.1, 0.14])
    tg, _ = vision_foothold(np.array([0.5, 0.1, 0.02]), flat(0.14), foot_radius=0.02)  # the foot's centre
    assert tg.tolist() == pytest.approx([0.5, 0.1, 0.16])


def test_eq14_on_an_unknown_cell_or_off_the_map_keeps_the_blind_foothold() -> None:
    holes = GridMap(lambda x, y: 0.14 + 0.0 * x, unknown=lambda x, y: (x > 0.4) & (x < 0.6))
    blind = np.array([0.5, 0.1, 0.02])
    for m, xy in ((holes, (0.5, 0.1)), (flat(0.14), (9.0, 0.0))):
        tg, used = vision_foothold(np.array([*xy, 0.02]), m)
        assert not used and tg.tolist() == pytest.approx([*xy, 0.02])
    assert vision_foothold(blind, holes)[0] is not blind  # a copy, never the caller's array


# -- eq. (15) --------------------------------------------------------------------------------------------------
def _eq15_as_printed(foot, target, R_WB):
    a_z = np.cross(target - foot, R_WB[:, 1])
    z = a_z / np.linalg.norm(a_z)
    y = np.cross(z, R_WB[:, 0])
    y /= np.linalg.norm(y)
    x = np.cross(y, z)
    return np.column_stack([x, y, z])


def test_eq15_a_step_up_gives_x_along_the_step_and_z_normal_to_it() -> None:
    """Foot (0, 0, 0) to (0.3, 0, 0.14), base level: X = (0.3, 0, 0.14)/0.331, Z = (-0.14, 0, 0.3)/0.331."""
    R = swing_frame(np.zeros(3), np.array([0.3, 0.0, 0.14]), np.eye(3))
    L = math.hypot(0.3, 0.14)
    assert R[:, 0] == pytest.approx([0.3 / L, 0.0, 0.14 / L])
    assert R[:, 2] == pytest.approx([-0.14 / L, 0.0, 0.3 / L])
    assert R[:, 1] == pytest.approx([0.0, 1.0, 0.0])
    assert R.T @ R == pytest.approx(np.eye(3)) and np.linalg.det(R) == pytest.approx(1.0)


@pytest.mark.parametrize("yaw, pitch", [(0.0, 0.0), (0.7, 0.0), (-0.4, 0.25), (2.5, -0.2)])
def test_eq15_equals_the_printed_formula_for_steps_in_the_bases_sagittal_plane(yaw, pitch) -> None:
    cy, sy, cp, sp = math.cos(yaw), math.sin(yaw), math.cos(pitch), math.sin(pitch)
    R_WB = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]]) @ np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    foot = np.array([0.2, -0.1, 0.05])
    for step_b in ([0.3, 0.0, 0.14], [0.25, 0.0, -0.14], [0.3, 0.0, 0.0]):
        target = foot + R_WB @ np.array(step_b)
        assert swing_frame(foot, target, R_WB) == pytest.approx(_eq15_as_printed(foot, target, R_WB), abs=1e-12)


def test_eq15_a_sideways_step_up_keeps_z_up_and_normal_to_the_step() -> None:
    """The printed cross product tips over here ((0, 0.2, 0.1) x e_y = (-0.1, 0, 0): horizontal, backwards)."""
    d = np.array([0.0, 0.2, 0.1])
    R = swing_frame(np.zeros(3), d, np.eye(3))
    assert R[:, 0] == pytest.approx(d / np.linalg.norm(d))
    assert R[:, 2] == pytest.approx(np.array([0.0, -0.1, 0.2]) / math.hypot(0.1, 0.2))
    assert swing_frame(np.zeros(3), np.zeros(3), np.eye(3)) is None


def test_the_maps_normal_tilts_the_swing_frame_about_x_only() -> None:
    """n_r = (0.2, -0.3, 1)/|.|: its X part is removed, Z = (0, -0.3, 1)/|.|, X unchanged (IV-B)."""
    R0 = swing_frame(np.zeros(3), np.array([0.3, 0.0, 0.0]), np.eye(3))
    n_r = np.array([0.2, -0.3, 1.0]) / np.linalg.norm([0.2, -0.3, 1.0])
    R = project_terrain_normal(R0, n_r)
    assert R[:, 0] == pytest.approx([1.0, 0.0, 0.0])
    assert R[:, 2] == pytest.approx(np.array([0.0, -0.3, 1.0]) / math.hypot(0.3, 1.0))
    assert R.T @ R == pytest.approx(np.eye(3))
    assert project_terrain_normal(R0, np.full(3, np.nan)) is R0  # no normal from the map
    assert project_terrain_normal(R0, np.array([0.0, 1.0, 0.1])) is R0  # a wall beside the foot: kept


def test_the_normal_of_a_laterally_slanted_map_tilts_the_frame_sideways() -> None:
    m = GridMap(lambda x, y: 0.2 * y)  # rises to the left: n = (0, -0.2, 1)/|.|
    R0 = swing_frame(np.zeros(3), np.array([0.3, 0.0, 0.0]), np.eye(3))
    R = project_terrain_normal(R0, m.normal(0.3, 0.0))
    assert R[:, 2] == pytest.approx(np.array([0.0, -0.2, 1.0]) / math.hypot(0.2, 1.0), abs=1e-9)


# -- eq. (16) --------------------------------------------------------------------------------------------------
STEP_UP = GridMap(lambda x, y: np.where(x >= 0.12 - 1e-9, 0.14, 0.0))  # 4 cm cells centred on 0.04 i: edge 0.10


def test_eq16_on_a_step_up_puts_the_apex_at_the_edge() -> None:
    """Foot (0.01, 0, 0) to (0.41, 0, 0.14), N = 8: s_k at x = 0.01 + 0.05 k, z = 0.0175 k; the terrain is 0.14
    from x = 0.10, so delta_2 = 0.14 - 0.035 = 0.105 is the largest, and perpendicular to the segment it is
    0.105 * 0.4 / |(0.4, 0, 0.14)| = 0.09911 m."""
    foot, tg = np.array([0.01, 0.0, 0.0]), np.array([0.41, 0.0, 0.14])
    perp = clearance_profile(foot, tg, STEP_UP, 8)
    cos = 0.4 / math.hypot(0.4, 0.14)
    expected = [0.0] + [(0.14 - 0.0175 * k) * cos for k in range(2, 9)]
    assert perp == pytest.approx(expected, abs=1e-12)
    c = optimise_clearance(foot, tg, STEP_UP, 8, 0.05, 0.13, 0.22, 0.5)
    assert c.valid and c.k_max == 2 and c.asperity_m == pytest.approx(0.105 * cos)
    assert quintic_share(c.apex_ratio) == pytest.approx(2 / 8, abs=1e-9)  # the apex over the edge
    assert c.step_height_m == pytest.approx(0.105 * cos + 0.05)  # eq. (16): the largest asperity binds


def test_eq16_with_the_edge_late_in_the_swing_raises_the_apex_until_the_edge_is_cleared() -> None:
    """The edge at 7/8 of the way (x = 0.36 of 0.01 -> 0.41): the apex ratio is clipped at 0.7 in time, where the
    quintic has covered 84 % of the way; at the edge the profile is a share g < 1 of the apex, and the height is
    delta_perp / g + margin (ours) rather than eq. (16)'s delta_perp + margin."""
    late = GridMap(lambda x, y: np.where(x >= 0.36 - 1e-9, 0.14, 0.0))  # edge at 0.34 (cell boundary)
    foot, tg = np.array([0.01, 0.0, 0.0]), np.array([0.41, 0.0, 0.14])
    c = optimise_clearance(foot, tg, late, 8, 0.05, 0.02, 0.30, 0.5)
    perp = clearance_profile(foot, tg, late, 8)
    assert c.k_max == 7 and perp[6] == pytest.approx(0.0175 * 0.4 / math.hypot(0.4, 0.14))
    g = swing_profile_share(apex_time_ratio(7 / 8, chi_min=0.0), c.apex_ratio)
    assert c.apex_ratio == pytest.approx(0.7) and 0.5 < g < 1.0
    assert c.step_height_m == pytest.approx(perp[6] / g + 0.05)


def test_eq16_moves_the_apex_where_a_plateau_near_the_foothold_asks_the_least_height() -> None:
    """A 5 cm brick from x = 0.18 to 0.34 of a 0.4 m step (the foothold just past it): at eq. (16)'s place (the
    brick's first sample) the swing's profile has sagged well under the apex over the brick's far end, and the
    height needed there exceeds what an apex moved later needs. The apex goes where the height is least, worked
    out here by the same rule (max_k delta_k / g_k + margin) over every candidate."""
    brick = GridMap(lambda x, y: np.where((x >= 0.18 - 1e-9) & (x <= 0.34 + 1e-9), 0.05, 0.0), resolution=0.01)
    foot, tg, n, margin = np.array([0.0, 0.0, 0.0]), np.array([0.4, 0.0, 0.0]), 20, 0.05
    perp = clearance_profile(foot, tg, brick, n)
    taus = [apex_time_ratio((k + 1) / n, chi_min=0.0) for k in range(n)]

    def needed(chi):
        gs = [(perp[k], swing_profile_share(taus[k], chi)) for k in range(n) if perp[k] > 0.0]
        return max([perp.max()] + [d / g for d, g in gs if g >= 0.1]) + margin

    k_max = int(np.argmax(perp)) + 1
    at_eq16 = needed(apex_time_ratio(k_max / n))
    c = optimise_clearance(foot, tg, brick, n, margin, 0.02, 0.5, 0.5)
    assert c.k_max == k_max and c.asperity_m == pytest.approx(0.05)
    best = min(needed(chi) for chi in APEX_CANDIDATES)
    assert best - 1e-12 <= c.step_height_m <= best + 1e-3  # a gain under a millimetre does not move the apex
    assert c.step_height_m < at_eq16 - 0.01 and needed(c.apex_ratio) == pytest.approx(c.step_height_m)


def test_conservative_stepping_on_a_ramp_moves_a_foothold_off_a_brick_and_leaves_a_clean_one() -> None:
    """A 10 deg ramp is level in the sense that matters (planar along the step): a clean foothold stays where it
    is; one 2 cm behind a 6 cm brick lying on the ramp moves until 10 cm either side of it are planar. With the
    spread taken about the horizontal, no place on the ramp was level and the foothold stayed by the brick."""
    slope = math.tan(math.radians(10.0))
    ramp = GridMap(lambda x, y: slope * x, resolution=0.01)
    brick = GridMap(lambda x, y: slope * x + np.where((x >= 0.60) & (x <= 0.80), 0.06, 0.0), resolution=0.01)
    foot, kw = np.array([0.2, 0.0, 0.02]), {"edge_margin_m": 0.10, "max_shift_m": 0.14, "flat_m": 0.025}
    clean = np.array([0.58, 0.0, 0.58 * slope])
    assert conservative_foothold(foot, clean, ramp, **kw)[1] == 0.0
    moved, shift = conservative_foothold(foot, clean, brick, **kw)
    assert shift < 0.0 and moved[0] <= 0.60 - 0.10 + 0.011
    assert moved[2] == pytest.approx(brick.height(moved[0], moved[1]))
    steep = GridMap(lambda x, y: math.tan(math.radians(40.0)) * x, resolution=0.01)  # planar, but no foothold
    assert conservative_foothold(foot, clean, steep, **kw)[1] == 0.0


def test_full_vision_swings_keep_their_forward_speed_under_the_limit() -> None:
    """vision.swing_speed_max_mps stretches a full-vision swing so that its reference's horizontal speed peaks
    below it (the XY quintic peaks at 1.875 d / T); with a limit far above the gait's, the same swings are faster."""

    def peak_speeds(v_max):
        params = ControllerParams()
        params = dataclasses.replace(params, vision=dataclasses.replace(params.vision, swing_speed_max_mps=v_max))
        _, swings = crawl_on(flat(0.0), "full", 6.0, params)
        steps = [np.diff(np.array(path)[:, :2], axis=0) for _, path in swings if len(path) > 2]
        return [float(np.max(np.hypot(d[:, 0], d[:, 1]))) / DT for d in steps]

    slow, fast = peak_speeds(0.8), peak_speeds(100.0)
    assert len(slow) >= 3 and max(slow) <= 0.8 * 1.02
    assert max(fast) > 1.0


def test_eq16_on_a_step_down_and_on_flat_ground() -> None:
    down = GridMap(lambda x, y: np.where(x >= 0.12 - 1e-9, 0.0, 0.14))
    foot, tg = np.array([0.01, 0.0, 0.14]), np.array([0.41, 0.0, 0.0])
    c = optimise_clearance(foot, tg, down, 8, 0.05, 0.13, 0.22, 0.5)
    assert c.k_max == 1 and c.asperity_m == pytest.approx(0.0175 * 0.4 / math.hypot(0.4, 0.14))  # the edge's nose
    assert c.step_height_m == 0.13  # floored at the nominal step height
    flat_c = optimise_clearance(np.zeros(3), np.array([0.3, 0.0, 0.0]), flat(0.0), 8, 0.05, 0.13, 0.22, 0.5)
    assert (flat_c.k_max, flat_c.asperity_m, flat_c.step_height_m, flat_c.apex_ratio) == (0, 0.0, 0.13, 0.5)
    high = GridMap(lambda x, y: np.where(x >= 0.12 - 1e-9, 0.40, 0.0))
    assert optimise_clearance(foot * 0, tg * 0 + [0.41, 0, 0.4], high, 8, 0.05, 0.13, 0.22, 0.5).step_height_m == 0.22


def test_eq16_with_an_unknown_slice_keeps_the_nominal_apex() -> None:
    holes = GridMap(lambda x, y: 0.0 * x, unknown=lambda x, y: x > 0.0)
    c = optimise_clearance(np.zeros(3), np.array([0.4, 0.0, 0.0]), holes, 8, 0.05, 0.13, 0.22, 0.5)
    assert not c.valid and c.step_height_m == 0.13 and c.apex_ratio == 0.5


def test_the_apex_time_ratio_inverts_the_quintic_and_is_clipped() -> None:
    assert apex_time_ratio(0.5) == pytest.approx(0.5)
    assert quintic_share(apex_time_ratio(0.7)) == pytest.approx(0.7)
    assert apex_time_ratio(0.01) == 0.3 and apex_time_ratio(0.99) == pytest.approx(0.7)


# -- stair mode (VII-B) ----------------------------------------------------------------------------------------
def test_resequencing_moves_the_other_foot_of_the_pair_onto_the_same_step() -> None:
    """LF has landed on the next step (0.14), RF stands below (0.0) and its next foothold is on LF's step."""
    z = np.array([0.14, 0.0, 0.0, 0.0])
    assert resequence_leg(LF, z, 0.14, 0.05) == RF
    assert resequence_leg(LF, z, 0.28, 0.05) is None  # RF's foothold is on yet another step
    assert resequence_leg(LF, z, math.nan, 0.05) is None  # unknown on the map
    assert resequence_leg(LF, np.array([0.14, 0.13, 0.0, 0.0]), 0.14, 0.05) is None  # same step already
    assert resequence_leg(RH, np.array([0.14, 0.14, 0.0, 0.14]), 0.13, 0.05) == LH  # the hind pair too
    assert resequence_leg(LH, np.array([-0.14, -0.14, -0.14, 0.0]), -0.15, 0.05) == RH  # going down
    # sideways, the legs beside each other across the travel are a side's: LF with LH, RF with RH
    assert resequence_leg(LF, np.array([0.14, 0.0, 0.0, 0.0]), 0.14, 0.05, sideways=True) == LH
    assert resequence_leg(RH, np.array([0.0, 0.14, 0.0, 0.14]), 0.14, 0.05, sideways=True) is None  # RF there already
    assert resequence_leg(RH, np.array([0.0, 0.0, 0.0, 0.14]), 0.13, 0.05, sideways=True) == RF


def test_the_state_machine_swaps_the_resequenced_leg_in() -> None:
    """RH, RF, LH, LF: after RF's touchdown LH is due; resequenced, LF swings, then LH, then RH again."""
    sm = CrawlStateMachine((RH, RF, LH, LF), 0.1, 0.1, 0.02)
    sm.reset(0.0, idle=False)
    t, order = 0.0, []
    for _ in range(40):
        t += 0.05
        for tr in sm.update(t, touchdown=True):
            if tr.to is Phase.SWING:
                order.append(tr.leg)
            if tr.to is Phase.LOAD and tr.leg == RF and len(order) == 2:
                assert sm.swap_next(LF)
                assert not sm.swap_next(LF)  # already next
    assert order[:6] == [RH, RF, LF, LH, RH, RF]


STAIRS = stairs_profile(0.5, 0.14, 0.48, 5)


@pytest.mark.parametrize("rise, tread", [(0.14, 0.48), (0.12, 0.40), (0.16, 0.50), (0.12, 0.50), (0.16, 0.40)])
@pytest.mark.parametrize("direction", [1, -1])
def test_the_detector_sees_stairs_up_and_down(rise, tread, direction) -> None:
    m = GridMap(stairs_profile(0.5, rise, tread, 5, direction))
    assert detect_stairs(m, np.array([0.3, 0.0]), 0.0).found
    assert detect_stairs(m, np.array([1.5, 0.0]), 0.0).found  # on the flight


def test_the_detector_sees_stairs_along_any_heading() -> None:
    yaw = 0.6
    c, s = math.cos(yaw), math.sin(yaw)
    m = GridMap(lambda x, y: STAIRS(c * x + s * y, 0.0 * x), x_range=(-1.0, 3.0), y_range=(-1.0, 3.0))
    assert detect_stairs(m, np.array([0.2 * c, 0.2 * s]), yaw).found


@pytest.mark.parametrize("angle_deg", [8.0, 15.0, 22.0, -15.0])
def test_the_detector_sees_no_stairs_on_a_ramp(angle_deg) -> None:
    t = math.tan(math.radians(angle_deg))
    m = GridMap(lambda x, y: np.clip(x - 0.5, 0.0, 2.0) * t)
    assert not detect_stairs(m, np.array([0.3, 0.0]), 0.0).found
    assert not detect_stairs(m, np.array([1.3, 0.0]), 0.0).found


def test_the_detector_sees_no_stairs_on_stones_or_a_single_step() -> None:
    rng = np.random.default_rng(3)
    stones = rng.uniform([0.3, -0.7, 0.04], [2.5, 0.7, 0.12], size=(60, 3))  # (x, y, diameter)

    def rocky(x, y):
        h = 0.0 * x
        for sx, sy, d in stones:
            h = np.where((x - sx) ** 2 + (y - sy) ** 2 <= (d / 2) ** 2, np.maximum(h, d), h)
        return h

    assert not detect_stairs(GridMap(rocky), np.array([0.5, 0.0]), 0.0).found
    assert not detect_stairs(GridMap(rocky), np.array([1.5, 0.0]), 0.0).found
    step = GridMap(lambda x, y: np.where(x > 0.8, 0.08, 0.0))
    det = detect_stairs(step, np.array([0.5, 0.0]), 0.0)
    assert not det.found and det.any_riser and len(det.risers) == 1


def test_level_runs_cut_a_profile_at_its_risers() -> None:
    h = np.r_[np.zeros(20), np.full(24, 0.14), np.full(24, 0.28)]
    runs = level_runs(h, 0.02, 0.03, 0.03, 0.2)
    assert [(r.start, r.stop) for r in runs] == [(0, 20), (20, 44), (44, 68)]
    assert [r.height for r in runs] == pytest.approx([0.0, 0.14, 0.28])


def test_conservative_stepping_moves_a_foothold_off_the_edge() -> None:
    """Risers at x = 0.5, 0.98, ... (edges between cells, 0.48 m treads): a foothold 3 cm short of the first
    riser moves back until the 8 cm either side of it is level; one in mid-tread stays."""
    m = GridMap(STAIRS, resolution=0.01)
    foot = np.array([0.2, 0.0, 0.0])
    tg, shift = conservative_foothold(
        foot, np.array([0.47, 0.0, 0.0]), m, edge_margin_m=0.08, max_shift_m=0.14, flat_m=0.025
    )
    assert shift < 0.0 and tg[0] <= 0.5 - 0.08 + 0.011 and tg[2] == 0.0
    tg2, shift2 = conservative_foothold(
        foot, np.array([0.53, 0.0, 0.14]), m, edge_margin_m=0.08, max_shift_m=0.14, flat_m=0.025
    )
    assert shift2 > 0.0 and tg2[0] >= 0.5 + 0.08 - 0.011 and tg2[2] == pytest.approx(0.14)
    mid = np.array([0.74, 0.0, 0.14])
    assert conservative_foothold(foot, mid, m, edge_margin_m=0.08, max_shift_m=0.14, flat_m=0.025)[1] == 0.0


# -- the planner on a synthetic map ----------------------------------------------------------------------------
HIPS = np.array([[0.37, 0.21, 0.0], [0.37, -0.21, 0.0], [-0.37, 0.21, 0.0], [-0.37, -0.21, 0.0]])
FEET0 = np.array([[0.37, 0.33, 0.0], [0.37, -0.33, 0.0], [-0.37, 0.33, 0.0], [-0.37, -0.33, 0.0]])
COM0 = np.array([0.0, 0.0, 0.52])
DT = 1.0 / 250.0


def crawl_on(
    height_map,
    use: str | None,
    until_t: float,
    params: ControllerParams | None = None,
    command: Command | None = None,
    kinematics=None,
):
    """The planner (with ``kinematics``, a LegKinematics, where given) in a world where the trunk and the swing
    foot follow their references exactly and a swing foot touches down where it meets the map (or at its
    reference's end), at the set-point ``command`` (None: 0.1 m/s forward); returns the planner and every swing's
    (leg, sampled reference (n, 3))."""
    command = command or Command(0.1)
    pl = CrawlPlanner(params or ControllerParams(), HIPS, kinematics=kinematics)
    feet = FEET0.copy()
    pl.reset(COM0, 0.0, feet)
    com, vel, t = COM0.copy(), np.zeros((4, 3)), 0.0
    view = None if use is None else MapView(height_map, use)
    swings: list[tuple[int, list]] = []
    while t < until_t:
        grf = np.tile([0.0, 0.0, 200.0], (4, 1))
        before = pl.swing
        out = pl.update(t, synthetic_state(t, feet, vel, grf, com), command, view)
        if before is None and pl.swing is not None:
            swings.append((pl.sm.swing_leg, []))
        com = out.trunk.com_pos.copy()
        vel[:] = 0.0
        if pl.phase is Phase.SWING:
            leg = pl.sm.swing_leg
            feet[leg] = out.feet_pos[leg]
            swings[-1][1].append(out.feet_pos[leg].copy())
            vel[leg] = out.feet_vel[leg]
        t += DT
    return pl, swings


def _edge_clearance(path, x_edge: float, z_edge: float) -> float:
    """[m] the foot's height above a step's edge (x_edge, z_edge) where its path crosses x = x_edge."""
    p = np.array(path)
    k = int(np.argmax(p[:, 0] >= x_edge))
    w = (x_edge - p[k - 1, 0]) / (p[k, 0] - p[k - 1, 0])
    return float(p[k - 1, 2] + w * (p[k, 2] - p[k - 1, 2]) - z_edge)


def test_blind_updates_are_the_same_with_no_map_view() -> None:
    a = CrawlPlanner(ControllerParams(), HIPS)
    b = CrawlPlanner(ControllerParams(), HIPS)
    for p in (a, b):
        p.reset(COM0, 0.0, FEET0)
    grf = np.tile([0.0, 0.0, 200.0], (4, 1))
    for k in range(400):
        st = synthetic_state(k * DT, FEET0, np.zeros((4, 3)), grf, COM0)
        oa, ob = a.update(k * DT, st, Command(0.1)), b.update(k * DT, st, Command(0.1), None)
        assert np.array_equal(oa.feet_pos, ob.feet_pos) and np.array_equal(oa.trunk.com_pos, ob.trunk.com_pos)


def test_full_vision_swings_clear_a_step_that_the_blind_swings_would_not_know() -> None:
    """A 14 cm step at x = 0.6 m (cells centred on 0.04 i: its edge at 0.58): with the full map every swing over it
    passes the edge with most of the margin (eq. 16); every foothold is on the map (eq. 14). The blind swings, on
    the same footholds' plane, pass lower."""
    m = GridMap(lambda x, y: np.where(x >= 0.6 - 1e-9, 0.14, 0.0))

    def edge_clearances(use):
        pl, swings = crawl_on(m, use, 12.0)
        crossing = [(leg, path) for leg, path in swings if path and path[0][0] < 0.58 < path[-1][0]]
        return pl, [_edge_clearance(path, 0.58, 0.14) for _, path in sorted(crossing, key=lambda c: c[0])]

    pl, full = edge_clearances("full")
    _, blind = edge_clearances(None)
    assert len(full) == len(blind) == 4  # each leg once
    assert min(full) > 0.6 * ControllerParams().vision.clearance_margin_m  # 0.045-0.117 m measured
    assert all(f > b for f, b in zip(full, blind, strict=True))  # blind: -0.058 to -0.010 m (through the step)
    for _t, _leg, _lo, tg, *_ in pl.swing_log:
        assert tg[2] == pytest.approx(m.height(tg[0], tg[1]))
    assert pl.vision_counts["full"] == len(pl.swing_log) and pl.vision_counts["fallbacks"] == 0


def test_z_only_takes_the_footholds_from_the_map_with_the_terrain_frame() -> None:
    m = GridMap(lambda x, y: np.where(x >= 0.6, 0.14, 0.0))
    pl, _ = crawl_on(m, "z_only", 6.0)
    assert pl.vision_counts["footholds"] > 0 and pl.vision_counts["full"] == 0
    for *_, tg, _h, apex, used, stairs in pl.swing_log:
        assert used and tg[2] == pytest.approx(m.height(tg[0], tg[1])) and apex == 0.5 and not stairs


def test_an_unknown_map_falls_back_to_the_blind_rule() -> None:
    m = GridMap(lambda x, y: 0.0 * x, unknown=lambda x, y: x > -10.0)  # every cell unknown
    pl_v, sw_v = crawl_on(m, "full", 5.0)
    pl_b, sw_b = crawl_on(m, None, 5.0)
    assert pl_v.vision_counts["fallbacks"] == len(pl_v.swing_log) > 0
    assert [leg for leg, _ in sw_v] == [leg for leg, _ in sw_b]
    assert np.array_equal(np.array(sw_v[-1][1]), np.array(sw_b[-1][1]))


def test_stair_mode_auto_turns_on_before_a_flight_and_off_on_flat_ground() -> None:
    m = GridMap(STAIRS, x_range=(-1.0, 4.0))
    pl, _ = crawl_on(m, "full", 3.0)
    assert pl.stairs_active and pl.vision_counts["stair_body_motions"] > 0
    pl_flat, _ = crawl_on(flat(0.0), "full", 3.0)
    assert not pl_flat.stairs_active
    off = ControllerParams.from_table({"stair_mode": "off"})
    assert not crawl_on(m, "full", 3.0, off)[0].stairs_active
    assert not crawl_on(m, "z_only", 3.0)[0].stairs_active  # the stair mode needs the full map


def _stair_body_motions(
    monkeypatch, direction: int, params: ControllerParams | None = None
) -> list[tuple[float, float, float]]:
    """(target pitch [rad], terrain plane's pitch [rad], CoM target's height above eq. (2)'s [m]) of every
    stair-mode body motion of :func:`crawl_on` at 0.1 m/s onto a flight of 14 cm x 48 cm steps going up
    (``direction`` 1) or down (-1) along the travel."""
    m = GridMap(stairs_profile(0.5, 0.14, 0.48, 5, direction), x_range=(-1.0, 4.0))
    start, within = CrawlPlanner._start_body_motion, CrawlPlanner._within_reach
    motions, asked = [], []

    def within_recorded(pl, st, com_tg, R_tg):
        asked.append(com_tg.copy())  # the target before the torque check draws it back
        return within(pl, st, com_tg, R_tg)

    def start_recorded(pl, t, st):
        start(pl, t, st)
        if pl.stairs_active:
            rpy = pl.body.rpy.eval(pl.body.rpy.duration)[0]
            proj = support_triangle_target(st.feet_pos[:, :2], pl.sm.swing_leg, pl.p.com_margin_m)
            eq2 = com_target_on_slope(proj, pl.plane, pl.height * float(pl.plane.normal[2]))
            plane_pitch = terrain_roll_pitch(pl.plane.normal, float(rpy[2]))[1]
            motions.append((float(rpy[1]), plane_pitch, float(asked[-1][2] - eq2[2])))

    with monkeypatch.context() as mp:
        mp.setattr(CrawlPlanner, "_within_reach", within_recorded)
        mp.setattr(CrawlPlanner, "_start_body_motion", start_recorded)
        crawl_on(m, "full", 20.0, params)
    return motions


def test_stair_mode_halves_the_pitch_and_lowers_the_trunk_stepping_down(monkeypatch) -> None:
    """In stair mode the trunk takes half the terrain plane's pitch (at the full pitch a front leg's HFE met its
    limit climbing, a hind leg's stepping down). On a flight up the CoM target is eq. (2)'s; on a flight down it
    is lowered until the front hips stand as low as at the full pitch: by d (sin(theta) - sin(theta / 2)), d the
    front hips' distance ahead of the hips' centre (0.37 m here), the trunk level across (no roll)."""
    up, down = _stair_body_motions(monkeypatch, 1), _stair_body_motions(monkeypatch, -1)
    tilted_up = [m for m in up if m[1] < -0.05]  # nose up: the plane rises ahead
    tilted_down = [m for m in down if m[1] > 0.05]
    assert len(tilted_up) >= 3 and len(tilted_down) >= 3
    for pitch, plane, _dz in tilted_up + tilted_down:
        assert pitch == pytest.approx(0.5 * plane, abs=1e-9)
    for _pitch, _plane, dz in tilted_up:
        assert dz == pytest.approx(0.0, abs=1e-9)
    for _pitch, plane, dz in tilted_down:  # 2.7-5.5 cm here
        assert dz == pytest.approx(-0.37 * (math.sin(plane) - math.sin(0.5 * plane)), abs=2e-3)
    off = ControllerParams.from_table({"vision": {"stair_descent_lowering": False}})
    kept = [m for m in _stair_body_motions(monkeypatch, -1, off) if m[1] > 0.05]
    assert kept and all(dz == pytest.approx(0.0, abs=1e-9) for *_, dz in kept)


def test_stair_mode_on_in_a_blind_scenario_is_an_error_naming_the_field(capsys) -> None:
    from quadcrawl.cli import main

    assert main(["run", "flat", "--set", "controller.stair_mode=on", "--duration", "1"]) == 2
    assert "controller.stair_mode: 'on' needs a height map" in capsys.readouterr().err
    assert main(["run", "flat", "--set", "controller.stair_mode=sometimes", "--duration", "1"]) == 2
    assert "controller.stair_mode" in capsys.readouterr().err


def test_the_functions_run_on_the_perception_height_map_alike() -> None:
    """The same answers on quadcrawl.perception's HeightMap (3 m x 3 m around the robot) as on the test grid."""
    from quadcrawl.perception.heightmap import HeightMap

    real = HeightMap.from_function(STAIRS, np.array([1.0, 0.0]))
    grid = GridMap(STAIRS)
    assert detect_stairs(real, np.array([0.3, 0.0]), 0.0).found
    foot, tg = np.array([0.3, 0.0, 0.0]), np.array([0.62, 0.0, 0.14])
    assert clearance_profile(foot, tg, real, 30, 0.08) == pytest.approx(clearance_profile(foot, tg, grid, 30, 0.08))
    assert vision_foothold(tg, real, 0.02)[0] == pytest.approx(vision_foothold(tg, grid, 0.02)[0])
    kw = {"edge_margin_m": 0.1, "max_shift_m": 0.14, "flat_m": 0.025}
    assert conservative_foothold(foot, tg, real, **kw)[0] == pytest.approx(
        conservative_foothold(foot, tg, grid, **kw)[0]
    )
