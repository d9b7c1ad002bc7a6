"""The crawl state machine (Fig. 5): body motion with four feet down, then for the next leg of the
sequence an unload ramp, the swing (three feet down) ended by haptic touchdown (or the workspace limit),
and a load ramp, after which the next body motion starts. Transitions by time and by events.

The sequence is given for forward travel (the paper's RH, RF, LH, LF: each hind leg before the front leg of its
side). Travel in another direction uses that sequence's image under the quarter turn that takes forward to
the direction (:func:`travel_quadrant`, :func:`sequence_for_quadrant`; ours: the paper leaves the sequence to
the user, and the forward sequence walked backwards or sideways puts the CoM targets of Fig. 6 near an edge of
the support triangle: on flat ground at -0.1 m/s the front feet carried 6-50 N while a front leg swung, and
HyQ fell after 12 s).

The machine only keeps time and phase; what happens at each transition (targets from the actual state,
footholds, ...) is the planner's job, driven by the :class:`Transition` values :meth:`update` returns.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

__all__ = ["CrawlStateMachine", "Phase", "Transition", "sequence_for_quadrant", "travel_quadrant"]

# The legs' places about the trunk's centre, (sign of x, sign of y), in quadcrawl's LEGS order (LF, RF, LH, RH).
_LEG_SIGNS = ((1, 1), (1, -1), (-1, 1), (-1, -1))
TRAVEL_HYSTERESIS_RAD = math.radians(10.0)
"""A set-point's direction must be this far past the 45 deg line between two quadrants to change quadrant (the
sequence does not flip back and forth on a diagonal set-point)."""
TRAVEL_MIN_SPEED_MPS = 1e-3
"""[m/s] a set-point slower than this (turning in place, standing) has no direction: the quadrant stays."""


def travel_quadrant(vx: float, vy: float, current: int) -> int:
    """The quadrant of the direction of travel (vx, vy) [m/s] (horizontal frame): 0 forward, 1 left, 2 backward,
    3 right (quarter turns counter-clockwise from forward). ``current`` is kept while the direction lies within
    45 deg plus :data:`TRAVEL_HYSTERESIS_RAD` of its centre, or the set-point is slower than
    :data:`TRAVEL_MIN_SPEED_MPS`."""
    if math.hypot(vx, vy) < TRAVEL_MIN_SPEED_MPS:
        return current
    angle = math.atan2(vy, vx)
    off = (angle - current * 0.5 * math.pi + math.pi) % (2.0 * math.pi) - math.pi  # from current's centre
    if abs(off) <= 0.25 * math.pi + TRAVEL_HYSTERESIS_RAD:
        return current
    return round(angle / (0.5 * math.pi)) % 4


def sequence_for_quadrant(sequence: tuple[int, ...], quadrant: int) -> tuple[int, ...]:
    """The forward-travel ``sequence`` (leg indices) turned by ``quadrant`` quarter turns counter-clockwise: each
    leg replaced by the leg at its place turned (for backward travel, 2, the same cycle as the front and hind
    legs swapped; the paper's RH, RF, LH, LF gives RF, LF, RH, LH to the left, LH, RH, LF, RF to the right)."""

    def turn(leg: int) -> int:
        x, y = _LEG_SIGNS[leg]
        for _ in range(quadrant % 4):
            x, y = -y, x
        return _LEG_SIGNS.index((x, y))

    return tuple(turn(leg) for leg in sequence)


class Phase(Enum):
    """The phases of one leg's turn in the crawl."""

    IDLE = "idle"  # four feet down, trunk still, waiting for a non-zero set-point
    MOVE_BODY = "move_body"  # four feet down, the CoM moves into the next support triangle
    UNLOAD = "unload"  # the next swing leg's share of the weight ramps to zero
    SWING = "swing"  # three feet down, the swing leg steps (and searches)
    LOAD = "load"  # the leg that touched down takes its share of the weight back


@dataclass(frozen=True)
class Transition:
    """A phase change at time t [s]: ``to`` is the new phase, ``leg`` the leg concerned (the next swing leg
    for IDLE/MOVE_BODY/UNLOAD/SWING, the leg that touched down for LOAD)."""

    t: float
    to: Phase
    leg: int


class CrawlStateMachine:
    """Phase bookkeeping: durations are set by the planner (and may change mid-phase: time rescheduling).

    ``sequence`` holds leg indices (quadcrawl's LEGS order); the default of the paper is RH, RF, LH, LF.
    """

    def __init__(self, sequence: tuple[int, ...], t_move_body: float, t_swing: float, t_load_unload: float) -> None:
        if sorted(sequence) != [0, 1, 2, 3]:
            raise ValueError(f"sequence {sequence} must hold each of the four legs once")
        self.sequence = tuple(sequence)
        self.t_move_body = t_move_body
        self.t_swing = t_swing
        self.t_load_unload = t_load_unload  # cumulative load + unload time T_lu: each ramp takes T_lu / 2
        self.reset(0.0)

    def reset(self, t: float, idle: bool = True) -> None:
        """Start at time t [s] in IDLE (or directly in MOVE_BODY) before the first leg of the sequence."""
        self.phase = Phase.IDLE if idle else Phase.MOVE_BODY
        self.phase_start = t
        self.index = 0  # position in the sequence of the next (or current) swing leg
        self._held: float | None = None  # [s] duration of the active body motion when it keeps its own

    def hold_phase(self, duration: float) -> None:
        """The active body motion lasts ``duration`` [s] from its start, whatever ``t_move_body`` says (a time
        rescheduling refused late in the phase: it finishes as planned); the next phases take ``t_move_body``
        again."""
        self._held = duration

    @property
    def move_body_time(self) -> float:
        """[s] duration of the active (or next) body motion."""
        return self.t_move_body if self._held is None else self._held

    @property
    def swing_leg(self) -> int:
        """The leg that swings next (or now)."""
        return self.sequence[self.index]

    def elapsed(self, t: float) -> float:
        """Time spent in the current phase [s]."""
        return t - self.phase_start

    def _go(self, t: float, to: Phase, leg: int) -> Transition:
        self._held = None
        self.phase = to
        self.phase_start = t
        return Transition(t, to, leg)

    def update(self, t: float, *, touchdown: bool = False, moving: bool = True) -> list[Transition]:
        """Advance to time t [s]. ``touchdown``: the swing leg's haptic touchdown (or workspace limit) was
        detected; ``moving``: the set-point asks for motion (False makes the machine rest in IDLE at the
        next body-motion start). Returns the transitions taken (at most one per call)."""
        dt = self.elapsed(t)
        ramp = 0.5 * self.t_load_unload
        if self.phase is Phase.IDLE:
            if moving:
                return [self._go(t, Phase.MOVE_BODY, self.swing_leg)]
        elif self.phase is Phase.MOVE_BODY:
            if dt >= self.move_body_time:
                return [self._go(t, Phase.UNLOAD, self.swing_leg)]
        elif self.phase is Phase.UNLOAD:
            if dt >= ramp:
                return [self._go(t, Phase.SWING, self.swing_leg)]
        elif self.phase is Phase.SWING:
            if touchdown:
                return [self._go(t, Phase.LOAD, self.swing_leg)]
        elif self.phase is Phase.LOAD:
            if dt >= ramp:
                self.index = (self.index + 1) % 4
                to = Phase.MOVE_BODY if moving else Phase.IDLE
                return [self._go(t, to, self.swing_leg)]
        return []

    def restep(self, t: float, leg: int) -> Transition:
        """Gait-sequence rescheduling: make ``leg`` the next swing leg now and restart the body motion (a stance
        foot was lost and must be placed again); the sequence continues after it."""
        self.index = self.sequence.index(leg)
        return self._go(t, Phase.MOVE_BODY, leg)

    def swing_again(self) -> bool:
        """While a leg loads: make it the next swing leg as well (the sequence goes on after it once it has swung
        again). Returns whether it was loading."""
        if self.phase is not Phase.LOAD:
            return False
        self.index = (self.index - 1) % 4  # LOAD's end advances the index to this leg again
        return True

    def change_sequence(self, sequence: tuple[int, ...]) -> None:
        """Go on in ``sequence`` from where the gait is: a leg unloading, swinging or loading keeps its turn;
        otherwise the next leg is the one after the leg that swung last, in the new order."""
        sequence = tuple(sequence)
        if sorted(sequence) != [0, 1, 2, 3]:
            raise ValueError(f"sequence {sequence} must hold each of the four legs once")
        if self.phase in (Phase.UNLOAD, Phase.SWING, Phase.LOAD):
            self.index = sequence.index(self.sequence[self.index])
        else:
            self.index = (sequence.index(self.sequence[self.index - 1]) + 1) % 4
        self.sequence = sequence

    def swap_next(self, leg: int) -> bool:
        """Gait resequencing of the stair mode (Section VII-B 1): ``leg`` swings next, trading its place in the
        sequence with the leg that was due (every leg still steps once per cycle; the new order holds for the
        cycles after, until the next swap). Returns whether the sequence changed."""
        seq = list(self.sequence)
        i, j = (self.index + 1) % 4, seq.index(leg)
        if i == j or j == self.index:
            return False
        seq[i], seq[j] = seq[j], seq[i]
        self.sequence = tuple(seq)
        return True

    def load_fraction(self, t: float) -> float:
        """Linear ramp (0 -> 1) of the current UNLOAD or LOAD phase; 1 in other phases."""
        if self.phase in (Phase.UNLOAD, Phase.LOAD) and self.t_load_unload > 0:
            return min(max(self.elapsed(t) / (0.5 * self.t_load_unload), 0.0), 1.0)
        return 1.0
