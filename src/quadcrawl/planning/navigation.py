"""A navigation layer above the controller: a heading follower through waypoints (``command.waypoints``).

The paper's user "provides only a reference speed and heading"; this layer turns a list of (x, y) waypoints
[m] (world) into that: the heading set-point points from the robot to the next waypoint, and the yaw rate of the
:class:`~quadcrawl.interface.Command` closes the heading error with a proportional gain and a limit:

    psi_sp = atan2(y_wp - y, x_wp - x),   yaw_rate = clip(K_psi * wrap(psi_sp - psi), -r_max, r_max)

with psi the robot's yaw. A waypoint is passed when the trunk's (x, y) comes within ``pass_radius_m`` of it
(then the next one is the target, on the same tick); after the last one the heading set-point holds the value
it had when that waypoint was passed (the robot goes on straight along the last leg). vx, vy are the user's,
unchanged, in the heading frame as always.

The follower is fed the controller's own state estimate (``RobotState.base_pos`` and ``R_WB``), never the
simulator's truth: it is what a navigation computer beside the controller would see. It imports nothing from
the simulator.

Parameters (our choices; the paper gives none):

- ``pass_radius_m`` = 0.3 m (:data:`PASS_RADIUS_M`, DESIGN.md's contract);
- ``heading_gain`` K_psi = 0.5 1/s (:data:`HEADING_GAIN_PER_S`): a 0.2 rad error asks 0.1 rad/s;
- ``max_yaw_rate`` r_max = 0.1 rad/s (:data:`MAX_YAW_RATE_RADPS`): the crawl's turning stays within its
  heading step limit (``heading_step_max_rad`` = 0.3 rad per cycle) at the default cycle of about 2-3 s.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from quadcrawl.interface import Command
from quadcrawl.mathx.rotations import wrap_angle, yaw_of

__all__ = [
    "HEADING_GAIN_PER_S",
    "MAX_YAW_RATE_RADPS",
    "PASS_RADIUS_M",
    "WaypointFollower",
    "wrap_angle",
]

PASS_RADIUS_M = 0.3  # [m] a waypoint is passed within this distance of the trunk's (x, y)
HEADING_GAIN_PER_S = 0.5  # [1/s] K_psi: yaw rate per radian of heading error
MAX_YAW_RATE_RADPS = 0.1  # [rad/s] |yaw_rate| limit


class WaypointFollower:
    """Heading follower through ``waypoints`` ((N, 2) world (x, y) [m], N >= 1) at the user's ``vx``, ``vy``
    [m/s]. :meth:`update` takes the estimated pose and returns the :class:`Command`; ``index`` is the next
    waypoint's (N once all are passed), ``heading_sp`` the heading set-point [rad] (None before the first
    update)."""

    def __init__(
        self,
        waypoints: Sequence[Sequence[float]],
        vx: float,
        vy: float = 0.0,
        pass_radius_m: float = PASS_RADIUS_M,
        heading_gain: float = HEADING_GAIN_PER_S,
        max_yaw_rate: float = MAX_YAW_RATE_RADPS,
    ) -> None:
        wp = np.asarray(waypoints, dtype=float).reshape(-1, 2)
        if wp.shape[0] == 0:
            raise ValueError("WaypointFollower: at least one waypoint is needed")
        if not (pass_radius_m > 0 and heading_gain > 0 and max_yaw_rate > 0):
            raise ValueError("WaypointFollower: pass_radius_m, heading_gain and max_yaw_rate must be > 0")
        self.waypoints = wp
        self.vx, self.vy = float(vx), float(vy)
        self.pass_radius_m = float(pass_radius_m)
        self.heading_gain = float(heading_gain)
        self.max_yaw_rate = float(max_yaw_rate)
        self.reset()

    def reset(self) -> None:
        """Back to the first waypoint, no set-point yet."""
        self.index = 0
        self.heading_sp: float | None = None

    @property
    def done(self) -> bool:
        """Whether every waypoint has been passed."""
        return self.index >= len(self.waypoints)

    def heading_error(self, xy: Sequence[float], yaw: float) -> float:
        """Advance past the waypoints within reach of ``xy`` and return wrap(psi_sp - yaw) [rad]."""
        x, y = float(xy[0]), float(xy[1])
        wp = self.waypoints
        while self.index < len(wp) and math.hypot(wp[self.index, 0] - x, wp[self.index, 1] - y) <= self.pass_radius_m:
            self.index += 1
        if self.index < len(wp):
            self.heading_sp = math.atan2(wp[self.index, 1] - y, wp[self.index, 0] - x)
        elif self.heading_sp is None:  # already within the last waypoint at the first update: hold the heading
            self.heading_sp = float(yaw)
        return wrap_angle(self.heading_sp - float(yaw))

    def update(self, xy: Sequence[float], yaw: float) -> Command:
        """The command for the robot at ``xy`` (2,) [m] with heading ``yaw`` [rad] (estimated)."""
        error = self.heading_error(xy, yaw)
        rate = min(max(self.heading_gain * error, -self.max_yaw_rate), self.max_yaw_rate)
        return Command(self.vx, self.vy, rate)

    def update_from_rotation(self, base_pos: np.ndarray, R_WB: np.ndarray) -> Command:
        """:meth:`update` from an estimated base position (3,) [m] and orientation (3, 3) (its yaw: the heading
        of the base's x axis projected on the ground)."""
        return self.update(base_pos[:2], yaw_of(R_WB))
