"""The line of travel held (ours, planning/line_hold.py): the line's geometry, the shift of a foothold back to it,
and the planner holding it over many cycles against a foot that slides at every touchdown."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadcrawl.config import ControllerParams, LineHoldParams
from quadcrawl.errors import QuadcrawlError
from quadcrawl.interface import Command
from quadcrawl.planning.crawl import CrawlPlanner
from quadcrawl.planning.line_hold import LineHold
from quadcrawl.sim.scenario import apply_overrides, load_scenario
from test_crawl_planner import DT, HIPS, SyntheticCrawl

SQUARE = np.array([[0.4, 0.3], [0.4, -0.3], [-0.4, 0.3], [-0.4, -0.3]])  # feet (x, y) [m], centroid at 0


def test_a_straight_set_point_draws_its_line_through_the_feet_centroid_along_its_direction() -> None:
    """Sideways to the left at a heading of 90 deg the travel is world -x: the line runs through the centroid
    along x, and a point 7 cm towards +y lies on the travel's right (negative distance)."""
    hold = LineHold(0.05, 0.5, 0.03)
    assert hold.shift((0.0, 0.1, 0.0), math.pi / 2, SQUARE + [1.0, 2.0]) == (0.0, 0.0)  # the line is drawn
    assert hold.origin == pytest.approx((1.0, 2.0))
    assert hold.normal == pytest.approx((0.0, -1.0), abs=1e-12)  # left of a travel along -x
    assert hold.distance(SQUARE + [1.0, 2.07]) == pytest.approx(-0.07)
    assert hold.distance(SQUARE + [-5.0, 2.0]) == pytest.approx(0.0, abs=1e-12)  # along the line: on it


def test_the_shift_takes_back_its_share_of_the_distance_beyond_the_deadband_at_most_its_cap() -> None:
    hold = LineHold(0.05, 0.5, 0.03)
    cmd = (0.1, 0.0, 0.0)
    hold.shift(cmd, 0.0, SQUARE)  # the line: the x axis, left of it +y
    assert hold.shift(cmd, 0.0, SQUARE + [0.3, 0.049]) == (0.0, 0.0)  # within the deadband
    dx, dy = hold.shift(cmd, 0.0, SQUARE + [0.3, 0.08])  # 3 cm beyond it: half of that back
    assert (dx, dy) == pytest.approx((0.0, -0.015))
    dx, dy = hold.shift(cmd, 0.0, SQUARE + [0.6, -0.2])  # 15 cm beyond on the right: the 3 cm cap, to the left
    assert (dx, dy) == pytest.approx((0.0, 0.03))
    assert hold.shifts == 2


def test_a_new_set_point_draws_a_new_line_and_a_turn_or_standing_still_draws_none() -> None:
    hold = LineHold(0.0, 1.0, 1.0)
    hold.shift((0.1, 0.0, 0.0), 0.0, SQUARE)
    assert hold.shift((0.1, 0.0, 0.0), 0.0, SQUARE + [0.0, 0.02]) == pytest.approx((0.0, -0.02))
    assert hold.shift((0.05, 0.0, 0.0), 0.0, SQUARE + [0.0, 0.02]) == (0.0, 0.0)  # new speed: a new line there
    assert hold.origin == pytest.approx((0.0, 0.02))
    assert hold.shift((0.05, 0.0, 0.0), 0.1, SQUARE + [0.0, 0.02]) == (0.0, 0.0)  # a new heading: again
    for cmd in ((0.1, 0.0, 0.2), (0.0, 0.0, 0.0)):
        assert hold.shift(cmd, 0.1, SQUARE + [0.0, 0.5]) == (0.0, 0.0)
        assert hold.origin is None and hold.distance(SQUARE) is None


class SlidingCrawl(SyntheticCrawl):
    """The synthetic crawl whose feet slide by ``slide`` (2,) [m] (world) as they touch down: the touchdown
    slide that made HyQ creep backwards when it crawled sideways (planning/line_hold.py)."""

    def __init__(self, params: ControllerParams, slide: tuple[float, float]) -> None:
        super().__init__(params)
        self.slide = np.array([slide[0], slide[1], 0.0])

    def crawl(self, until_t: float, command: Command) -> list[np.ndarray]:
        """Run to ``until_t`` [s]; the feet's centroid (2,) [m] at every touchdown."""
        centroids = []
        while self.t < until_t:
            n = len(self.touchdowns_at)
            self.run(self.t + DT / 2, command)  # one tick
            if len(self.touchdowns_at) > n:
                leg = self.touchdowns_at[-1][0]
                self.feet[leg] += self.slide
                centroids.append(self.feet[:, :2].mean(axis=0).copy())
        return centroids


@pytest.mark.parametrize(
    ("command", "slide"),
    [(Command(0.0, 0.1), (-0.01, 0.0)), (Command(0.1), (0.0, 0.01)), (Command(-0.1), (0.0, -0.01))],
    ids=["left, slides backwards", "forward, slides left", "backward, slides right"],
)
def test_every_lift_off_takes_a_sliding_crawl_back_to_its_line(command: Command, slide: tuple) -> None:
    """A foot that slides 1 cm across the travel at every touchdown: with the hold off, the feet's centroid creeps
    by half of it a touchdown (over 70-90 touchdowns: the body motion after it takes the CoM half way after the
    foot, and the next footholds are planned from the CoM); with it, the lift-offs take it back every time it
    leaves the deadband, and it never stands farther from its start line than where a lift-off takes back as much
    as a touchdown slides: the deadband and the slide / gain (7 cm; with the plan's own jitter of ~1 mm)."""
    p = ControllerParams()
    off = SlidingCrawl(ControllerParams.from_table({"line_hold": {"enabled": False}}), slide)
    on = SlidingCrawl(p, slide)
    across = np.array([-command.vy, command.vx]) / math.hypot(command.vx, command.vy)  # left of the travel
    drift_off = [float(c @ across) for c in off.crawl(60.0, command)]
    drift_on = [float(c @ across) for c in on.crawl(60.0, command)]
    s = float(np.array(slide) @ across)
    assert len(drift_off) >= 60 and len(drift_on) >= 60
    assert abs(drift_off[-1]) > 0.3 * 0.01 * len(drift_off)  # creeps with the touchdowns
    deadband = p.line_hold.deadband_m
    assert max(abs(d) for d in drift_on) < deadband + abs(s) / p.line_hold.gain + 0.003
    assert on.planner.line_hold.shifts > 40  # many times
    assert np.sign(drift_on[-1]) in (0.0, np.sign(s))  # it holds at the deadband's edge on the slide's side


def test_line_hold_parameters_are_checked_and_reach_the_planner() -> None:
    assert ControllerParams().line_hold == LineHoldParams()
    hold = CrawlPlanner(ControllerParams.from_table({"line_hold": {"gain": 0.25, "deadband_m": 0.02}}), HIPS).line_hold
    assert (hold.gain, hold.deadband_m, hold.max_shift_m) == (0.25, 0.02, LineHoldParams().max_shift_m)
    assert CrawlPlanner(ControllerParams.from_table({"line_hold": {"enabled": False}}), HIPS).line_hold is None
    scn = apply_overrides(load_scenario("flat"), sets=["controller.line_hold.gain=0.25"])
    assert scn.controller["line_hold"]["gain"] == 0.25
    with pytest.raises(QuadcrawlError, match="line_hold.gain"):
        apply_overrides(load_scenario("flat"), sets=["controller.line_hold.gain=1.5"])


@pytest.mark.slow
def test_a_flight_crossed_sideways_stays_on_it() -> None:
    """benchmarks/stairs_courses.py's course 1420 crossed to the left (`--travel left`: five rises of 13.1 cm up
    and down, a 1.6 m wide flight, full map, 0.062 m/s): at 45a2291 the feet crept 30 cm backwards over the climb
    and the descent and the robot walked off the flight's side at 92 s. Holding its line it reaches the goal
    (132.7 s measured)."""
    from seeded_runs import run_table, travelled
    from stairs_courses import stairs_course

    m = run_table(travelled(stairs_course(1420), "left"))
    assert m["success"] is True and m["fell"] is False, m["warnings"]
