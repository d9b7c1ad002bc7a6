"""The crawl state machine (Fig. 5) on synthetic event sequences: time-driven transitions (body motion,
load/unload ramps), the event-driven end of the swing (haptic touchdown), the gait sequence and IDLE."""

from __future__ import annotations

import pytest

from quadcrawl.planning.state_machine import (
    CrawlStateMachine,
    Phase,
    Transition,
    sequence_for_quadrant,
    travel_quadrant,
)

LF, RF, LH, RH = 0, 1, 2, 3
PAPER_SEQUENCE = (RH, RF, LH, LF)  # the paper's default gait sequence in LEGS order (LF, RF, LH, RH)
T_MB, T_SW, T_LU = 0.5, 0.75, 0.25  # [s] body motion, swing, cumulative load + unload (each ramp 0.125 s)
# (binary fractions: sums of phase times are exact, so "at the threshold" is tested exactly)
RAMP = T_LU / 2


def machine() -> CrawlStateMachine:
    return CrawlStateMachine(PAPER_SEQUENCE, T_MB, T_SW, T_LU)


def in_move_body(t0: float = 0.0) -> CrawlStateMachine:
    sm = machine()
    sm.reset(t0)
    assert sm.update(t0, moving=True) == [Transition(t0, Phase.MOVE_BODY, RH)]
    return sm


def in_swing() -> tuple[CrawlStateMachine, float]:
    sm = in_move_body()
    t = T_MB
    assert sm.update(t) == [Transition(t, Phase.UNLOAD, RH)]
    t += RAMP
    assert sm.update(t) == [Transition(t, Phase.SWING, RH)]
    return sm, t


def test_idle_stays_idle_while_not_moving() -> None:
    sm = machine()
    assert sm.phase is Phase.IDLE
    for k in range(50):
        assert sm.update(0.1 * k, moving=False) == []
        assert sm.phase is Phase.IDLE
    assert sm.load_fraction(5.0) == 1.0


def test_idle_goes_to_move_body_when_moving() -> None:
    sm = machine()
    sm.update(1.0, moving=False)
    trs = sm.update(1.3, moving=True)
    assert trs == [Transition(1.3, Phase.MOVE_BODY, RH)]
    assert sm.phase is Phase.MOVE_BODY
    assert sm.phase_start == 1.3
    assert sm.swing_leg == RH


def test_move_body_to_unload_after_t_move_body_not_before() -> None:
    t0 = 2.0
    sm = in_move_body(t0)
    for t in (t0, t0 + 0.1, t0 + T_MB / 2, t0 + T_MB - 1e-6):
        assert sm.update(t) == []
        assert sm.phase is Phase.MOVE_BODY
    t = t0 + T_MB
    assert sm.update(t) == [Transition(t, Phase.UNLOAD, RH)]
    assert sm.phase is Phase.UNLOAD


def test_move_body_uses_the_current_duration() -> None:
    """A duration changed mid-phase (time rescheduling) takes effect in the running phase."""
    sm = in_move_body()
    sm.t_move_body = 1.5
    assert sm.update(T_MB + 0.125) == []
    assert sm.update(1.5) == [Transition(1.5, Phase.UNLOAD, RH)]


def test_unload_to_swing_after_half_the_load_unload_time() -> None:
    sm = in_move_body()
    sm.update(T_MB)
    assert sm.update(T_MB + RAMP - 1e-6) == []
    assert sm.phase is Phase.UNLOAD
    t = T_MB + RAMP
    assert sm.update(t) == [Transition(t, Phase.SWING, RH)]


def test_swing_waits_for_touchdown_time_alone_does_not_end_it() -> None:
    sm, t_lo = in_swing()
    # far beyond T_sw (the searching motion continues): still swinging
    for dt in (0.1, T_SW, T_SW + 0.01, 3 * T_SW, 50.0):
        assert sm.update(t_lo + dt) == []
        assert sm.phase is Phase.SWING
    # moving=False does not end a swing either: the foot must come down first
    assert sm.update(t_lo + 51.0, moving=False) == []
    assert sm.phase is Phase.SWING
    t_td = t_lo + 52.0
    assert sm.update(t_td, touchdown=True) == [Transition(t_td, Phase.LOAD, RH)]
    assert sm.phase is Phase.LOAD


def test_touchdown_is_ignored_outside_swing() -> None:
    sm = in_move_body()
    assert sm.update(0.1, touchdown=True) == []
    assert sm.phase is Phase.MOVE_BODY
    sm.update(T_MB)
    assert sm.update(T_MB + 0.01, touchdown=True) == []
    assert sm.phase is Phase.UNLOAD


def test_load_to_next_legs_move_body_after_the_ramp() -> None:
    sm, t = in_swing()
    t += 0.25
    sm.update(t, touchdown=True)
    assert sm.update(t + RAMP - 1e-6) == []
    assert sm.phase is Phase.LOAD
    assert sm.swing_leg == RH  # still the leg that touched down
    assert sm.update(t + RAMP) == [Transition(t + RAMP, Phase.MOVE_BODY, RF)]
    assert sm.swing_leg == RF


def test_load_to_idle_when_not_moving_then_resumes_with_next_leg() -> None:
    sm, t = in_swing()
    sm.update(t + 0.25, touchdown=True)
    t_end = t + 0.25 + RAMP
    assert sm.update(t_end, moving=False) == [Transition(t_end, Phase.IDLE, RF)]
    assert sm.phase is Phase.IDLE
    assert sm.update(t_end + 5.0, moving=False) == []
    assert sm.update(t_end + 6.0, moving=True) == [Transition(t_end + 6.0, Phase.MOVE_BODY, RF)]


def test_moving_false_does_not_interrupt_body_motion() -> None:
    """The machine rests only at the next body-motion start; an active move-body phase finishes."""
    sm = in_move_body()
    assert sm.update(T_MB, moving=False) == [Transition(T_MB, Phase.UNLOAD, RH)]


@pytest.mark.parametrize("phase_to_test", [Phase.UNLOAD, Phase.LOAD])
def test_load_fraction_ramps_linearly(phase_to_test: Phase) -> None:
    if phase_to_test is Phase.UNLOAD:
        sm = in_move_body()
        t0 = T_MB
        sm.update(t0)
    else:
        sm, t_sw = in_swing()
        t0 = t_sw + 0.25
        sm.update(t0, touchdown=True)
    assert sm.phase is phase_to_test
    for s in (0.0, 0.25, 0.5, 0.75, 1.0):
        assert sm.load_fraction(t0 + s * RAMP) == pytest.approx(s, abs=1e-12)
    assert sm.load_fraction(t0 + 2 * RAMP) == 1.0  # clamped
    assert sm.load_fraction(t0 - 1.0) == 0.0  # clamped


def test_load_fraction_is_one_outside_the_ramps() -> None:
    sm = in_move_body()
    assert sm.load_fraction(0.3) == 1.0
    sm, t = in_swing()
    assert sm.load_fraction(t + 0.05) == 1.0


def test_full_cycles_follow_the_sequence_and_wrap() -> None:
    """Two cycles of four legs with scripted touchdowns at 0.4 s of swing, stepped at 1 ms."""
    sm = machine()
    sm.reset(0.0)
    dt = 1e-3
    t_td_after = 0.4  # [s] of swing
    trs: list[Transition] = []
    swing_start = None
    k = 0
    while len(trs) < 1 + 2 * 4 * 4 and k < 100_000:
        t = k * dt
        td = sm.phase is Phase.SWING and swing_start is not None and t - swing_start >= t_td_after - 1e-9
        new = sm.update(t, touchdown=td, moving=True)
        for tr in new:
            if tr.to is Phase.SWING:
                swing_start = tr.t
        trs.extend(new)
        k += 1
    got = [(tr.to, tr.leg) for tr in trs]
    expected = [(Phase.MOVE_BODY, RH)]
    order = [RH, RF, LH, LF, RH, RF, LH, LF, RH]
    for leg, nxt in zip(order[:-1], order[1:], strict=True):
        expected += [(Phase.UNLOAD, leg), (Phase.SWING, leg), (Phase.LOAD, leg), (Phase.MOVE_BODY, nxt)]
    assert got == expected
    # timing of one leg's turn: MOVE_BODY -> UNLOAD after T_mb, UNLOAD -> SWING after T_lu/2, swing 0.4 s,
    # LOAD -> MOVE_BODY after T_lu/2 (1 ms ticks)
    times = [tr.t for tr in trs]
    durations = [b - a for a, b in zip(times[:-1], times[1:], strict=True)]
    per_leg = [T_MB, RAMP, t_td_after, RAMP]
    for i, d in enumerate(durations):
        assert d == pytest.approx(per_leg[i % 4], abs=1.5 * dt), (i, d)
    # at most one transition per call
    assert len(times) == len(set(times))


def test_custom_sequence_is_followed() -> None:
    seq = (LF, RH, RF, LH)
    sm = CrawlStateMachine(seq, T_MB, T_SW, T_LU)
    legs = []
    t = 0.0
    sm.update(t)
    for _ in range(5):
        legs.append(sm.swing_leg)
        for kw in ({}, {}, {"touchdown": True}, {}):
            t += 1.0
            sm.update(t, **kw)
    assert legs == [LF, RH, RF, LH, LF]


def test_reset_directly_in_move_body() -> None:
    sm = machine()
    sm.reset(3.0, idle=False)
    assert sm.phase is Phase.MOVE_BODY
    assert sm.swing_leg == RH
    assert sm.elapsed(3.5) == pytest.approx(0.5)
    assert sm.update(3.0 + T_MB) == [Transition(3.0 + T_MB, Phase.UNLOAD, RH)]


@pytest.mark.parametrize("sequence", [(0, 1, 2), (0, 1, 2, 2), (0, 1, 2, 4), (3, 1, 2, 0, 1), (), (-1, 1, 2, 3)])
def test_invalid_sequences_raise(sequence: tuple[int, ...]) -> None:
    with pytest.raises(ValueError, match="sequence"):
        CrawlStateMachine(sequence, T_MB, T_SW, T_LU)


# -- the sequence turned with the direction of travel ------------------------------------------------------------
def test_paper_sequence_turned_to_each_quadrant() -> None:
    """Each leg replaced by the leg a quarter turn counter-clockwise from it (forward -> left -> backward ->
    right): LF -> LH -> RH -> RF -> LF."""
    assert sequence_for_quadrant(PAPER_SEQUENCE, 0) == (RH, RF, LH, LF)
    assert sequence_for_quadrant(PAPER_SEQUENCE, 1) == (RF, LF, RH, LH)
    assert sequence_for_quadrant(PAPER_SEQUENCE, 2) == (LF, LH, RF, RH)
    assert sequence_for_quadrant(PAPER_SEQUENCE, 3) == (LH, RH, LF, RF)
    assert sequence_for_quadrant(PAPER_SEQUENCE, 4) == PAPER_SEQUENCE


def _cycle(seq: tuple[int, ...]) -> set[tuple[int, ...]]:
    return {seq[i:] + seq[:i] for i in range(4)}


def test_backward_sequence_is_the_paper_one_with_front_and_hind_swapped() -> None:
    """The half turn and the front-hind mirror give the same cycle: each hind leg (in the direction of travel, a
    front leg of the robot) before the other leg of its side."""
    mirror = {LF: LH, LH: LF, RF: RH, RH: RF}
    assert sequence_for_quadrant(PAPER_SEQUENCE, 2) in _cycle(tuple(mirror[leg] for leg in PAPER_SEQUENCE))


@pytest.mark.parametrize(
    ("vx", "vy", "current", "expected"),
    [
        (0.1, 0.0, 0, 0),
        (0.0, 0.1, 0, 1),
        (-0.1, 0.0, 0, 2),
        (0.0, -0.1, 0, 3),
        (0.1, 0.05, 1, 0),  # 26.6 deg: forward, whatever the current quadrant
        (0.1, 0.1, 0, 0),  # on the 45 deg line: the current quadrant stays
        (0.1, 0.1, 1, 1),
        (0.1, 0.13, 0, 0),  # 52.4 deg: within the 10 deg hysteresis
        (0.1, 0.15, 0, 1),  # 56.3 deg: past it
        (-0.1, -0.001, 0, 2),  # backward, just below the x axis (the angle wraps)
        (-0.1, 0.001, 3, 2),
        (0.0, 0.0, 2, 2),  # turning in place or standing: no direction
        (0.0005, 0.0, 2, 2),  # slower than 1 mm/s
    ],
)
def test_travel_quadrant_with_hysteresis(vx: float, vy: float, current: int, expected: int) -> None:
    assert travel_quadrant(vx, vy, current) == expected


def test_change_sequence_goes_on_after_the_leg_that_swung_last() -> None:
    sm = in_move_body()  # RH is due
    t = T_MB
    for kw in ({}, {}, {"touchdown": True}, {}):  # RH unloads, swings, lands, loads: RF is due
        t += 1.0
        sm.update(t, **kw)
    assert sm.phase is Phase.MOVE_BODY and sm.swing_leg == RF
    backward = sequence_for_quadrant(PAPER_SEQUENCE, 2)  # LF, LH, RF, RH
    sm.change_sequence(backward)
    assert sm.sequence == backward and sm.swing_leg == LF  # the leg after RH (the last to swing) in the new order
    legs = []
    for _ in range(4):
        legs.append(sm.swing_leg)
        for kw in ({}, {}, {"touchdown": True}, {}):
            t += 1.0
            sm.update(t, **kw)
    assert legs == [LF, LH, RF, RH]


def test_change_sequence_keeps_the_turn_of_a_swinging_leg() -> None:
    sm, t = in_swing()  # RH swings
    sm.change_sequence(sequence_for_quadrant(PAPER_SEQUENCE, 1))  # RF, LF, RH, LH
    assert sm.swing_leg == RH
    assert sm.update(t + 0.1, touchdown=True) == [Transition(t + 0.1, Phase.LOAD, RH)]
    assert sm.update(t + 0.1 + RAMP) == [Transition(t + 0.1 + RAMP, Phase.MOVE_BODY, LH)]  # after RH: LH
    with pytest.raises(ValueError, match="sequence"):
        sm.change_sequence((LF, LF, RH, RF))
