"""The crawl planner on synthetic state histories: the step reflex every time it is due (V-C), the missed reflex
scheduled for the leg's next swing, the durations after a refused time rescheduling (IV-D), and the blind
foothold's height by eq. (13). Each of these failed on 6b3c848."""

from __future__ import annotations

import numpy as np
import pytest

from quadcrawl.config import ControllerParams, StepReflexParams
from quadcrawl.interface import Command, PlannerOutput
from quadcrawl.planning.crawl import CrawlPlanner, integrate_heading
from quadcrawl.planning.state_machine import Phase
from quadcrawl.planning.stepping import default_step, phase_durations
from quadcrawl.planning.swing import StepReflexTrajectory, SwingTrajectory
from synthetic import synthetic_state

LF, RF, LH, RH = range(4)
HIPS = np.array([[0.37, 0.21, 0.0], [0.37, -0.21, 0.0], [-0.37, 0.21, 0.0], [-0.37, -0.21, 0.0]])
FEET0 = np.array([[0.37, 0.33, 0.0], [0.37, -0.33, 0.0], [-0.37, 0.33, 0.0], [-0.37, -0.33, 0.0]])
COM0 = np.array([0.0, 0.0, 0.52])
DT = 1.0 / 250.0  # the trunk controller's period [s]
WEIGHT_N = 200.0  # [N] vertical force on each stance foot


class SyntheticCrawl:
    """The planner in a loop where the trunk follows its CoM reference and the swing foot its reference, except
    where ``impact(planner, leg, ts)`` says the foot is blocked by an obstacle in front: then the foot makes no
    headway, scrapes up the riser at 0.35 m/s (too fast for a touchdown) and feels a force pushing it back."""

    def __init__(self, params: ControllerParams | None = None, feet: np.ndarray = FEET0) -> None:
        self.planner = CrawlPlanner(params or ControllerParams(), HIPS)
        self.feet = np.array(feet, dtype=float)
        self.planner.reset(COM0, 0.0, self.feet)
        self.com = COM0.copy()
        self.vel = np.zeros((4, 3))
        self.t = 0.0
        self.out: PlannerOutput | None = None
        self.liftoffs: list[tuple[float, int, object]] = []  # (t, leg, swing) at every lift-off
        self.impacts = 0  # ticks on which a foot was blocked
        self.impact_force_n = 150.0  # [N] the riser's push on a blocked foot
        self.impact_dir = np.array([-1.0, 0.0, 0.0])  # the push's direction: against forward travel
        # True: a foot once blocked stays where it was stopped for the rest of its swing (set down there)
        self.set_down_where_blocked = False
        self._stopped: object | None = None  # the swing whose foot was stopped (set_down_where_blocked)
        self.touchdowns_at: list[tuple[int, object, np.ndarray]] = []  # (leg, swing, foot) at every touchdown

    def run(self, until_t: float, command: Command, impact=None) -> None:
        while self.t < until_t:
            grf = np.tile([0.0, 0.0, WEIGHT_N], (4, 1))
            pl = self.planner
            blocked = held = None
            if pl.phase is Phase.SWING and pl.swing is not None and impact is not None:
                leg = pl.sm.swing_leg
                if impact(pl, leg, self.t - pl.swing_t0):
                    blocked = leg
                    self.vel[leg] = [0.0, 0.0, 0.35]
                    grf[leg] = self.impact_force_n * self.impact_dir  # the riser pushes the foot straight back
                    self.impacts += 1
                    if self.set_down_where_blocked:
                        self._stopped = pl.swing
                elif self.set_down_where_blocked and pl.swing is self._stopped:
                    held = leg  # stays where it was stopped, on the ground
            swing_before, leg_before = pl.swing, pl.sm.swing_leg
            self.out = pl.update(self.t, synthetic_state(self.t, self.feet, self.vel, grf, self.com), command)
            if swing_before is None and pl.swing is not None:
                self.liftoffs.append((self.t, pl.sm.swing_leg, pl.swing))
            if swing_before is not None and pl.swing is None:
                self.touchdowns_at.append((leg_before, swing_before, self.feet[leg_before].copy()))
            # the world: the trunk follows its reference, free feet follow theirs, blocked feet stay
            self.com = self.out.trunk.com_pos.copy()
            if blocked is not None:
                self.feet[blocked] += self.vel[blocked] * DT
            self.vel[:] = 0.0
            if pl.phase is Phase.SWING and pl.sm.swing_leg not in (blocked, held):
                leg = pl.sm.swing_leg
                self.feet[leg] = self.out.feet_pos[leg]
                self.vel[leg] = self.out.feet_vel[leg]
            self.t += DT


def _in_swing_up(pl: CrawlPlanner, leg: int, ts: float) -> bool:
    """A riser in front of the rising foot: blocked from 30 % to 45 % of a nominal swing (before the apex)."""
    sw = pl.swing
    return isinstance(sw, SwingTrajectory) and 0.3 * sw.duration <= ts <= 0.45 * sw.duration


def test_the_step_reflex_fires_at_every_impact_in_swing_up() -> None:
    """Every swing hits an obstacle while rising: every swing gets its reflex (6b3c848: only the first)."""
    crawl = SyntheticCrawl()
    crawl.run(24.0, Command(0.1), impact=_in_swing_up)  # T_rfx >= 0.6 s
    swings = crawl.planner.touchdowns
    assert swings >= 16
    # each impact answered: the reflex replaced the swing (no second one in the reflex itself)
    assert crawl.planner.reflexes["step"] >= swings - 1
    assert crawl.planner.status.reflexes["step"] == crawl.planner.reflexes["step"]


@pytest.mark.parametrize(
    ("command", "travel"),
    [(Command(-0.1), (-1.0, 0.0)), (Command(0.0, 0.1), (0.0, 1.0)), (Command(0.0, -0.1), (0.0, -1.0))],
    ids=["backward", "left", "right"],
)
def test_the_step_reflex_answers_impacts_against_any_direction_of_travel(command: Command, travel: tuple) -> None:
    """V-C's remark: the reflex is omni-directional, along the swing plane. Walking backwards or sideways, every
    swing meets an obstacle pushing the rising foot against the travel: every swing gets its reflex, and the
    reflex retracts the foot against the travel (away from the riser). With the blind swing frame's X along the
    base's X whatever the travel (main at 6e70be0), none was answered: 0 reflexes in 27-34 swings."""
    crawl = SyntheticCrawl()
    crawl.impact_dir = -np.array([travel[0], travel[1], 0.0])
    crawl.run(24.0, command, impact=_in_swing_up)
    pl = crawl.planner
    assert pl.touchdowns >= 12
    assert pl.reflexes["step"] >= pl.touchdowns - 1
    reflex_axes = [sw.R[:, 0] for _, _, sw in crawl.liftoffs if isinstance(sw, SwingTrajectory)]
    assert reflex_axes and all(float(x[:2] @ np.array(travel)) > 0.99 for x in reflex_axes)


def test_an_obstacle_that_never_gives_way_gets_at_most_max_per_swing_reflexes() -> None:
    """The foot stays blocked through the reflexes' own swings too (a leg caught at the end of its range looked
    like this to the detector: on the 22 deg descent each reflex from the blocked foot started the next, 220 of
    them, and the crawl stalled): each swing gets at most ``step_reflex.max_per_swing`` reflexes, and the crawl
    goes on."""
    params = ControllerParams()
    crawl = SyntheticCrawl(params)

    def always_in_front(pl: CrawlPlanner, leg: int, ts: float) -> bool:
        return ts >= 0.3 * pl.sm.t_swing

    crawl.run(20.0, Command(0.1), impact=always_in_front)
    pl = crawl.planner
    assert pl.touchdowns >= 4
    assert 1 <= pl.reflexes["step"] <= params.step_reflex.max_per_swing * (pl.touchdowns + 1)


def test_no_step_reflex_while_the_swing_leg_is_at_a_joint_limit() -> None:
    """A foot held back by its own leg's range (the synthetic encoders read 0 rad: put a limit there) is not an
    obstacle when the force it feels is what the impedance pushing into a limit gives (100 N, and 160 N, the
    most measured, above the 120 N that the rule once allowed: no reflex); a foot that feels a riser's push
    (500 N) gets its reflexes, joint limit or not."""
    params = ControllerParams()
    free = (np.full(12, -1.0), np.full(12, 1.0))
    at_limit = (np.full(12, -1.0), np.full(12, 0.02))  # q = 0 is 0.02 rad from an upper limit (margin 0.05)
    counts = {}
    cases = (
        ("free", free, 100.0),
        ("limit", at_limit, 100.0),
        ("limit 160", at_limit, 160.0),
        ("riser", at_limit, 500.0),
    )
    for name, joint_limits, force in cases:
        crawl = SyntheticCrawl(params)
        crawl.planner = CrawlPlanner(params, HIPS, joint_limits=joint_limits)
        crawl.planner.reset(COM0, 0.0, crawl.feet)
        crawl.impact_force_n = force
        crawl.run(8.0, Command(0.1), impact=_in_swing_up)
        counts[name] = crawl.planner.reflexes["step"]
    assert counts["free"] >= 3 and counts["limit"] == counts["limit 160"] == 0 and counts["riser"] >= 3, counts


def test_a_reflex_at_a_joint_limit_raises_the_trunk_until_the_next_body_motion() -> None:
    """A foot that hits a riser (500 N) while a joint of its leg is at a limit cannot follow its retraction (blind
    stairs: a front foot wedged at the riser, its HFE at the upper limit): the trunk's height reference rises by
    step_reflex.lift_m at lift_speed_mps during the reflex, and the next body motion starts from there. A leg
    clear of its limits gets the reflex and no rise."""
    params = ControllerParams()
    p = params.step_reflex
    free = (np.full(12, -1.0), np.full(12, 1.0))
    at_limit = (np.full(12, -1.0), np.full(12, 0.02))  # q = 0 is 0.02 rad from an upper limit (margin 0.05)
    rises = {}
    for name, joint_limits in (("free", free), ("limit", at_limit)):
        crawl = SyntheticCrawl(params)
        crawl.planner = pl = CrawlPlanner(params, HIPS, joint_limits=joint_limits)
        pl.reset(COM0, 0.0, crawl.feet)
        crawl.impact_force_n = 500.0
        first: list[float] = []
        check = pl._check_step_reflex

        def checked(t, st, leg, check=check, pl=pl, first=first):
            count = pl.step_reflex.count
            check(t, st, leg)
            if pl.step_reflex.count > count and not first:
                first.append(t)

        pl._check_step_reflex = checked
        z: list[tuple[float, float, str]] = []
        while crawl.t < 8.0:
            crawl.run(crawl.t + DT, Command(0.1), impact=_in_swing_up)
            z.append((crawl.t, float(crawl.out.trunk.com_pos[2]), pl.phase.name))
        assert first, name
        t0 = first[0]
        before = next(zz for t, zz, _ in reversed(z) if t < t0)
        in_reflex = [(t, zz) for t, zz, ph in z if t0 <= t and ph == "SWING"]
        rises[name] = max(zz for _, zz in in_reflex) - before
        if name == "limit":
            assert pl.reflexes["lift"] >= 1
            t_up = t0 + p.lift_m / p.lift_speed_mps
            assert in_reflex[-1][0] > t_up  # the reflex lasts longer than the rise
            # the rise's ramp: lift_speed_mps until lift_m, then held
            at = min(in_reflex, key=lambda e: abs(e[0] - (t0 + 0.1)))
            assert at[1] - before == pytest.approx(p.lift_speed_mps * (at[0] - t0 + DT), abs=0.01)
        else:
            assert "lift" not in pl.reflexes
    assert rises["free"] == pytest.approx(0.0, abs=1e-9)
    assert rises["limit"] == pytest.approx(p.lift_m, abs=1e-6)


def test_no_haptic_touchdown_at_the_apex_of_a_slow_swing() -> None:
    """Turning on the spot at 0.01 rad/s the feet hardly move sideways, so a foot is slow at its apex, where the
    synthetic world (as a leg decelerating there does in the torque-based estimate) shows a force on it: with
    haptic touchdown accepted from half the swing (the apex) the swing ended 13 cm up. Every touchdown must
    find the foot down (ANYmal fell on such a one turning in place)."""
    crawl = SyntheticCrawl(ControllerParams())
    pl = crawl.planner
    heights: list[float] = []
    touchdown = pl._touchdown

    def recorded(st, leg):
        heights.append(float(st.feet_pos[leg][2] - FEET0[leg][2]))
        return touchdown(st, leg)

    pl._touchdown = recorded
    crawl.run(12.0, Command(0.0, 0.0, 0.01))
    assert len(heights) >= 4
    assert max(heights) < 0.02, heights


def test_a_missed_reflex_is_done_at_the_legs_next_swing() -> None:
    """An impact in swing-down (the foot runs into a riser just before touchdown) is not answered at once; the
    leg's next swing starts with the reflex (V-C): up by r_z from the lift-off foot, and back by ``back_min_m``
    (the foot stands where the impact left it, against the riser; ceb34fb lifted it straight up)."""
    params = ControllerParams()
    crawl = SyntheticCrawl(params)

    def rf_first_swing_down(pl: CrawlPlanner, leg: int, ts: float) -> bool:
        first_rf = sum(1 for _, lg, _ in crawl.liftoffs if lg == RF) == 1
        return leg == RF and first_rf and 0.6 * pl.swing.duration <= ts < 0.6 * pl.swing.duration + 12 * DT

    crawl.run(12.0, Command(0.1), impact=rf_first_swing_down)
    assert crawl.impacts > 0, "RF never swung"
    pl = crawl.planner
    assert pl.step_reflex.count >= 1
    reflex_liftoffs = [(t, leg, sw) for t, leg, sw in crawl.liftoffs if isinstance(sw, StepReflexTrajectory)]
    assert reflex_liftoffs and reflex_liftoffs[0][1] == RF
    # the scheduled reflex starts at the lift-off foot and retracts by r_z along the swing frame's Z and by
    # back_min_m against its X (r_x = 0)
    sw = reflex_liftoffs[0][2]
    p_start, _, _ = sw.reference(0.0)
    rfx = params.step_reflex
    assert rfx.back_min_m > 0.0
    np.testing.assert_allclose(sw.p_up - p_start, sw.R @ [-rfx.back_min_m, 0.0, rfx.height_m], atol=1e-12)
    # and it was RF's first swing after the missed impact: the swings of RF are the normal one, then the reflex
    rf_swings = [sw for _, leg, sw in crawl.liftoffs if leg == RF]
    assert isinstance(rf_swings[0], SwingTrajectory) and isinstance(rf_swings[1], StepReflexTrajectory)


@pytest.mark.parametrize(
    ("push", "pushed_down_reflex", "at_once"),
    [((-0.94, 0.0, -0.342), True, True), ((-0.94, 0.0, 0.342), True, False), ((-0.94, 0.0, -0.342), False, False)],
    ids=["down-at-once", "up-scheduled", "down-scheduled-when-off"],
)
def test_a_nose_caught_from_below_after_the_apex_gets_the_reflex_at_once(
    push: tuple, pushed_down_reflex: bool, at_once: bool
) -> None:
    """Past the apex a frontal impact is scheduled for the leg's next swing (V-C), unless its force points into
    the terrain (``step_reflex.pushed_down_reflex``, ours): the ground never pulls a foot down, a riser's nose
    above it does, and the foot cannot land there. Then the reflex starts at once, from the blocked foot, at
    every such impact (here every normal swing meets one at 60 % of its time). The same push 20 deg above the
    horizontal (a riser's face, or the tread's edge under the foot) is the paper's missed reflex: none during the
    impact, one at the leg's next swing; so is the push 20 deg down with the rule off."""
    params = ControllerParams(step_reflex=StepReflexParams(pushed_down_reflex=pushed_down_reflex))
    crawl = SyntheticCrawl(params)
    crawl.impact_force_n = 300.0
    crawl.impact_dir = np.array(push)
    windows: dict[int, tuple[int, float]] = {}  # id of the swing -> (leg, time of its first impact tick)

    def every_swing_down(pl: CrawlPlanner, leg: int, ts: float) -> bool:
        sw = pl.swing
        hit = isinstance(sw, SwingTrajectory) and 0.6 * sw.duration <= ts < 0.6 * sw.duration + 12 * DT
        if hit:
            windows.setdefault(id(sw), (leg, crawl.t))
        return hit

    started: list[tuple[int, float]] = []
    record = crawl.planner.step_reflex.started

    def started_at(leg: int, t: float) -> None:
        started.append((leg, t))
        record(leg, t)

    crawl.planner.step_reflex.started = started_at
    crawl.run(16.0, Command(0.1), impact=every_swing_down)
    assert len(windows) >= 6, "too few swings"
    answered = sum(any(lg == leg and t0 <= t <= t0 + 13 * DT for lg, t in started) for leg, t0 in windows.values())
    if at_once:
        assert answered == len(windows), (answered, len(windows))
    else:
        assert answered == 0 and len(started) >= len(windows) - 4, (answered, started)  # each at a next swing


def _swings_after_a_missed_reflex(fraction: float | None, lands_short: bool) -> tuple[list[int], list[float]]:
    """Every leg's first swing meets an obstacle just past its apex (55 % of its time: V-C's missed reflex,
    pushed back 20 deg above the horizontal) and, with ``lands_short``, is set down where it was stopped;
    otherwise the obstacle gives way and it lands on its foothold. Returns the legs in the order they lifted
    off, and for every touchdown short of its foothold by more than a fifth of its step that share."""
    crawl = SyntheticCrawl(ControllerParams(step_reflex=StepReflexParams(missed_restep_fraction=fraction)))
    crawl.impact_force_n = 300.0
    crawl.impact_dir = np.array([-0.94, 0.0, 0.342])
    crawl.set_down_where_blocked = lands_short

    def first_swing_past_apex(pl: CrawlPlanner, leg: int, ts: float) -> bool:
        sw = pl.swing  # the leg's first swing: every lift-off of the leg so far is this one
        first = isinstance(sw, SwingTrajectory) and all(lg != leg or s is sw for _, lg, s in crawl.liftoffs)
        return first and 0.55 * sw.duration <= ts < 0.55 * sw.duration + 12 * DT

    crawl.run(16.0, Command(0.1), impact=first_swing_past_apex)
    order = [leg for _, leg, _ in crawl.liftoffs]
    short = []
    for _, sw, foot in crawl.touchdowns_at:
        share = np.hypot(*(sw.p_tg[:2] - foot[:2])) / np.hypot(*(sw.p_tg[:2] - sw.p_lo[:2]))
        if share > 0.2:
            short.append(float(share))
    return order, short


@pytest.mark.parametrize(
    ("fraction", "lands_short", "again"),
    [(0.25, True, True), (None, True, False), (0.25, False, False)],
    ids=["short-swings-again", "off-waits-its-turn", "on-its-foothold-waits"],
)
def test_a_swing_short_of_its_foothold_after_a_missed_reflex_swings_again(
    fraction: float | None, lands_short: bool, again: bool
) -> None:
    """V-C schedules a missed reflex (an impact past the apex) for the leg's next swing. Ours
    (``step_reflex.missed_restep_fraction``): when that swing also landed short of its foothold by more than the
    share of its step, the leg swings again at once, with the reflex, instead of standing behind while the other
    three swing (stairs course 1341 fell so). The synthetic feet are set down 43-49 % of their step short, so the
    test takes a share of 0.25 (the default, 0.5, is what the closed loop was measured with). Landed on its
    foothold, or with the rule off, the leg waits its turn."""
    order, short = _swings_after_a_missed_reflex(fraction, lands_short)
    assert len(order) >= 10
    repeats = sum(1 for a, b in zip(order, order[1:], strict=False) if a == b)  # a leg lifting off twice running
    if lands_short:
        assert len(short) == 4 and all(0.35 < x < 0.5 for x in short), short  # each leg's first swing
    else:
        assert not short
    if again:
        assert repeats == 4 and order[:8:2] == order[1:8:2], order  # each short leg swung again at once
    else:
        assert repeats == 0 and sorted(order[:4]) == [0, 1, 2, 3], order


def _durations(v: float, params: ControllerParams) -> tuple[float, float]:
    plan = default_step(np.array([v, 0.0]), 0.0, params.stepping)
    return phase_durations(plan.cycle_time / 4.0, params.stepping)


@pytest.mark.parametrize("late_phase", [Phase.MOVE_BODY, Phase.SWING])
def test_a_refused_rescheduling_leaves_the_later_phases_the_new_timing(late_phase: Phase) -> None:
    """A set-point change too late in a phase to reschedule it (here a faster one, whose shorter phase would
    already be nearly over): that phase finishes as planned, every later phase takes the new set-point's
    durations (6b3c848 wrote the old ones back and kept them until the next change)."""
    params = ControllerParams()
    v_old, v_new = 0.05, 0.1
    T_mb_old, T_sw_old = _durations(v_old, params)
    T_mb_new, T_sw_new = _durations(v_new, params)
    assert T_mb_old - T_mb_new > 0.1 and T_sw_old - T_sw_new > 0.05
    crawl = SyntheticCrawl(params)
    pl = crawl.planner
    crawl.run(3.0, Command(v_old))
    for _ in range(5000):  # on to the late part of the chosen phase
        if pl.phase is late_phase and _late(pl, crawl.t, T_mb_new, T_sw_new):
            break
        crawl.run(crawl.t + DT / 2, Command(v_old))
    else:
        pytest.fail(f"never late in {late_phase}")
    t_change, n_before = crawl.t, pl.reschedules
    crawl.run(crawl.t + 8.0, Command(v_new))
    assert pl.reschedules == n_before  # refused
    trans = pl.transitions
    starts = [k for k, tr in enumerate(trans) if tr.to is Phase.MOVE_BODY and tr.t > t_change]
    mb = [next(tr.t for tr in trans[k + 1 :] if tr.to is Phase.UNLOAD) - trans[k].t for k in starts[:-1]]
    assert len(mb) >= 3
    np.testing.assert_allclose(mb, T_mb_new, atol=1.5 * DT)
    swings = [sw for t, _, sw in crawl.liftoffs if t > t_change]
    assert len(swings) >= 3
    np.testing.assert_allclose([sw.duration for sw in swings], T_sw_new, atol=1e-9)


def _late(pl: CrawlPlanner, t: float, T_mb_new: float, T_sw_new: float) -> bool:
    """Too late in the active phase for the new durations: past 0.6 T_mb_new / 0.8 T_sw_new, not yet over."""
    if pl.phase is Phase.MOVE_BODY:
        tb = t - pl.body_t0
        return 0.6 * T_mb_new <= tb < pl.body.com.duration - 2 * DT
    ts = t - pl.swing_t0
    return pl.swing is not None and 0.8 * T_sw_new < ts < pl.swing.duration - 4 * DT


def test_the_blind_foothold_is_a_step_along_the_plane_from_the_liftoff_foot() -> None:
    """RH stands on a 10 cm pallet: the terrain plane passes between the pallet's top and the ground (h/4 above
    the ground feet on average, Section VI-C). RH's target is a step along that plane from the lift-off foot
    (eq. 13), near the pallet's top, not on the plane far below it (6b3c848)."""
    h = 0.10
    feet = FEET0.copy()
    feet[RH, 2] = h
    crawl = SyntheticCrawl(ControllerParams(), feet)
    while not crawl.liftoffs:
        crawl.run(crawl.t + DT / 2, Command(0.1))
    t, leg, sw = crawl.liftoffs[0]
    assert leg == RH
    plane = crawl.planner.plane
    assert sw.p_lo[2] == pytest.approx(h)
    d = sw.p_tg - sw.p_lo
    assert np.hypot(d[0], d[1]) > 0.1  # a real step
    assert sw.p_tg[2] == pytest.approx(sw.p_lo[2] + plane.rise_along(d[0], d[1]), abs=1e-9)
    assert abs(sw.p_tg[2] - h) < 0.03
    assert sw.p_tg[2] - plane.height_at(sw.p_tg[0], sw.p_tg[1]) > 0.02  # 6b3c848 put it on the plane


def test_the_heading_set_point_does_not_wind_up_ahead_of_a_trunk_that_does_not_turn() -> None:
    """A turn asked of a trunk that does not follow (the synthetic trunk's yaw stays 0): the heading set-point,
    the frame of the footholds, stops at ``heading_lead_max_deg`` ahead of the measured yaw instead of growing
    with the integral of the yaw rate (0.1 rad/s for 12 s would be 69 deg). Without the anti-windup the
    footholds of a turning flight rotated 12 deg ahead of the trunk and a front foot crossed under it."""
    params = ControllerParams()
    crawl = SyntheticCrawl(params)
    crawl.run(12.0, Command(0.05, 0.0, 0.1))
    lead_max = np.radians(params.heading_lead_max_deg)
    assert crawl.planner.yaw_des == pytest.approx(lead_max, abs=1e-9)
    crawl.run(16.0, Command(0.05, 0.0, -0.1))  # turning back: the integral moves at once, to the other bound
    assert crawl.planner.yaw_des == pytest.approx(-lead_max, abs=1e-9)
    for _, leg, sw in crawl.liftoffs:  # every foothold near its hip's place, none crossed under the trunk
        assert np.sign(sw.p_tg[1]) == np.sign(HIPS[leg, 1])


def test_integrate_heading_anti_windup_on_hand_worked_cases() -> None:
    """The set-point integrates the rate while within the lead, stops at the bound, is never dragged back by
    the trunk (a straight walk holds its heading whatever the trunk's sway), and wraps at +-pi."""
    lead = np.radians(5.0)
    assert integrate_heading(0.0, 0.1, 0.5, 0.0, lead) == pytest.approx(0.05)  # 2.9 deg: inside the lead
    assert integrate_heading(0.05, 0.1, 1.0, 0.0, lead) == pytest.approx(lead)  # stopped at the bound
    assert integrate_heading(0.2, 0.1, 0.01, 0.0, lead) == pytest.approx(0.2)  # beyond it: held, not pulled back
    assert integrate_heading(0.2, -0.1, 0.01, 0.0, lead) == pytest.approx(0.199)  # back towards the trunk: free
    assert integrate_heading(0.3, 0.0, 1.0, -0.2, lead) == 0.3  # no rate: the trunk's yaw drags nothing
    assert integrate_heading(0.0, 0.1, 0.01, 0.0, float("inf")) == pytest.approx(0.001)  # unlimited
    # across the wrap: the trunk at 179 deg, the set-point at -179 deg (2 deg ahead, turning left)
    yaw_des = integrate_heading(np.radians(-179.0), 0.1, 1.0, np.radians(179.0), lead)
    assert yaw_des == pytest.approx(np.radians(-179.0 + 3.0))
