"""Stepping back on a descent (``vision.step_back``, README open item 1): on the way down a flight a hind leg met
its HFE limit mid-swing 3 cm short of the nose it was to pass, its reference ran on, and the foot came down on
the nose. The place it steps back to (a pure function on a synthetic map), and the planner on a synthetic
step down whose swing feet cannot get past the nose: without the rule they touch down on it."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from quadcrawl.config import ControllerParams
from quadcrawl.interface import Command, MapView
from quadcrawl.planning.crawl import CrawlPlanner
from quadcrawl.planning.stairs import step_back_foothold
from quadcrawl.planning.state_machine import Phase
from synthetic import synthetic_state
from synthetic_map import GridMap

HIPS = np.array([[0.37, 0.21, 0.0], [0.37, -0.21, 0.0], [-0.37, 0.21, 0.0], [-0.37, -0.21, 0.0]])
FEET0 = np.array([[0.37, 0.33, 0.0], [0.37, -0.33, 0.0], [-0.37, 0.33, 0.0], [-0.37, -0.33, 0.0]])
COM0 = np.array([0.0, 0.0, 0.52])
DT = 1.0 / 250.0
RISE = 0.14
# a step down at x = 0.6 m; the map's cells are centred on 0.04 i, so the last upper cell ends at 0.58 m
STEP_DOWN = GridMap(lambda x, y: np.where(x < 0.6 - 1e-9, 0.0, -RISE))
NOSE_X = 0.58
MARGIN = ControllerParams().vision.edge_margin_m


def test_the_step_back_place_is_level_ground_behind_the_foot_never_past_the_nose() -> None:
    """A foot 3 cm short of the nose goes back until the tread is level for edge_margin_m on both sides (0.10 m
    before the nose, within a 1 cm search step), on the tread's height; a foot already on level ground stays; with
    less room than that behind it (max_shift_m) there is no place; backwards follows the step's direction."""
    kw = dict(edge_margin_m=MARGIN, max_shift_m=0.14, flat_m=0.025)
    back = step_back_foothold(np.array([NOSE_X - 0.03, 0.1, 0.05]), np.array([1.0, 0.0]), STEP_DOWN, **kw)
    assert back is not None
    assert NOSE_X - MARGIN - 0.03 <= back[0] <= NOSE_X - MARGIN
    assert back[1] == pytest.approx(0.1) and back[2] == pytest.approx(0.0)
    here = step_back_foothold(np.array([0.2, 0.0, 0.0]), np.array([1.0, 0.0]), STEP_DOWN, **kw)
    assert here is not None and here[:2] == pytest.approx([0.2, 0.0])
    assert (
        step_back_foothold(
            np.array([NOSE_X - 0.03, 0.0, 0.0]), np.array([1.0, 0.0]), STEP_DOWN, **{**kw, "max_shift_m": 0.05}
        )
        is None
    )
    # a step along -x from beyond the nose: "back" is +x, onto the lower tread, away from the riser
    lower = step_back_foothold(np.array([NOSE_X + 0.03, 0.0, -RISE]), np.array([-1.0, 0.0]), STEP_DOWN, **kw)
    assert lower is not None and lower[0] >= NOSE_X + MARGIN and lower[2] == pytest.approx(-RISE)
    assert step_back_foothold(np.zeros(3), np.zeros(2), STEP_DOWN, **kw) is None


def _held_short_of_the_nose(step_back: bool, until_t: float = 14.0):
    """The planner in a world where the trunk follows its reference and a swing foot its own, except that a foot
    swinging down the step cannot get within 3 cm of the nose while it is over the upper tread (held there, as
    at the HFE limit: the synthetic encoders read q = 0, 0.02 rad from the limits given); a held foot that its
    reference leaves below the tread stays on it (on the nose). Returns the planner, the touchdowns (t, leg,
    foot (3,), whether the swing was a step back) and the CoM reference's height at every lift-off (t, leg, z)."""
    params = ControllerParams()
    params = dataclasses.replace(params, vision=dataclasses.replace(params.vision, step_back=step_back))
    pl = CrawlPlanner(params, HIPS, joint_limits=(np.full(12, -1.0), np.full(12, 0.02)))
    feet = FEET0.copy()
    pl.reset(COM0, 0.0, feet)
    com, vel, t = COM0.copy(), np.zeros((4, 3)), 0.0
    view = MapView(STEP_DOWN, "full")
    touchdowns: list[tuple[float, int, np.ndarray, bool]] = []
    liftoffs: list[tuple[float, int, float]] = []
    replaced = False  # whether the current swing replaced another (a step back)
    while t < until_t:
        grf = np.tile([0.0, 0.0, 200.0], (4, 1))
        before, leg_before = pl.swing, pl.sm.swing_leg
        out = pl.update(t, synthetic_state(t, feet, vel, grf, com), Command(0.1), view)
        if before is not None and pl.swing is None:
            touchdowns.append((t, leg_before, feet[leg_before].copy(), replaced))
        if before is None and pl.swing is not None:
            liftoffs.append((t, pl.sm.swing_leg, float(out.trunk.com_pos[2])))
            replaced = False
        elif before is not None and pl.swing is not None and pl.swing is not before:
            replaced = True
        com = out.trunk.com_pos.copy()
        vel[:] = 0.0
        if pl.phase is Phase.SWING and pl.swing is not None:
            leg = pl.sm.swing_leg
            ref, ref_vel = out.feet_pos[leg], out.feet_vel[leg]
            sw = pl.swing
            down = sw.p_lo[2] - sw.p_tg[2] > 0.06 and sw.p_tg[0] > NOSE_X
            if down and feet[leg, 0] < NOSE_X and ref[0] > NOSE_X - 0.03:  # held short of the nose
                feet[leg] = [NOSE_X - 0.03, ref[1], max(ref[2], 0.0)]
            else:
                feet[leg], vel[leg] = ref, ref_vel
        t += DT
    return pl, touchdowns, liftoffs


def test_a_foot_held_short_of_the_nose_steps_back_onto_the_tread_and_the_trunk_rises_for_its_next_swing() -> None:
    """Without the rule the held feet touch down on the nose (0.03 m short of it, 0.14 m above their footholds:
    the falls of stairs courses 100, 128, 176); with it every held foot steps back onto the upper tread, at least
    edge_margin_m before the nose, and the body motion before that leg's next swing puts the CoM step_reflex.lift_m
    higher than the one before its step back (the leg then tries again, once)."""
    pl_off, tds_off, _ = _held_short_of_the_nose(False)
    on_nose = [f for _, _, f, _ in tds_off if abs(f[0] - (NOSE_X - 0.03)) < 1e-9 and f[2] > -0.01]
    assert on_nose and pl_off.step_backs == 0

    pl, tds, liftoffs = _held_short_of_the_nose(True)
    assert pl.step_backs >= 2
    assert pl.status.reflexes["step_back"] == pl.step_backs and "step_back" not in pl_off.status.reflexes
    backs = [(t, leg, f) for t, leg, f, back in tds if back]
    assert len(backs) == pl.step_backs
    first_held = {}
    for t, leg, f in backs:
        first_held.setdefault(leg, (t, f))
    assert len(first_held) >= 2
    for _t, f in first_held.values():
        assert f[0] <= NOSE_X - MARGIN + 0.005 and f[2] == pytest.approx(0.0, abs=1e-3)  # touched down near its end
    lift = ControllerParams().step_reflex.lift_m
    for leg, (t_back, _f) in first_held.items():
        own = [(t, z) for t, lg, z in liftoffs if lg == leg]
        before = [z for t, z in own if t < t_back][-1]
        after = [z for t, z in own if t > t_back]
        assert after, leg
        assert after[0] - before == pytest.approx(lift, abs=0.02)
