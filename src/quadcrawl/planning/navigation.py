"""A navigation layer above the controller: a heading follower along waypoints (``command.waypoints``).

The paper's user "provides only a reference speed and heading"; this layer turns a list of (x, y) waypoints
[m] (world) into that. The path is the polyline from the trunk's position at the first update through the
waypoints; the heading set-point points at the path's point ``lookahead_m`` ahead (along the path) of the
robot's projection on it (pure pursuit, ours), and the yaw rate of the :class:`~quadcrawl.interface.Command`
closes the heading error with a proportional gain and a limit:

    c = path(s_q + L),   o = q + max(|p - q| - b, 0) (p - q) / |p - q|,   psi_path = atan2(c_y - q_y, c_x - q_x),
    psi_sp = psi_path + clip(wrap(atan2(c_y - o_y, c_x - o_x) - psi_path), -pull_max, pull_max),
    yaw_rate = clip(K_psi * wrap(psi_sp - psi), -r_max, r_max)

with p the trunk's (x, y), psi its yaw, q its projection on the path (the closest point, searched on the current
segment and the next: the projection never goes back a segment, so a robot that slides back on a flight keeps
its place on the path), s_q the arc length there, and o the point the aim is taken from: the trunk's position
with an offset from the path of up to ``sway_band_m`` (b) removed; the pull back to the path is at most
``max_pull_deg`` (pull_max). Beyond the path's end c is the last waypoint (projected there: the aim is straight
at it). A waypoint is passed when the trunk's (x, y) comes within ``pass_radius_m`` of it or when the
projection has gone past it onto the next segment (the last one only within the radius); after the last one the
heading set-point holds the value it had when that waypoint was passed (the robot goes on straight along the
last leg). vx, vy are the user's, unchanged, in the heading frame as always.

Why a point on the path and not the next waypoint (the follower of the first version): a robot that drifts
sideways was steered at the waypoint, not back to the line between the waypoints, and the turn at a waypoint
started only when the trunk came within 0.3 m of it. On a turning flight whose waypoints are the middle of every
second tread (benchmarks/stairs_courses.py) the trunk then met the turned treads late and at an angle: seed 34
(-71 deg over 3 treads) fell 0.69 m to the outer side, seed 45 (76 deg) fell to the outer side after turning
late. With the lookahead the turn starts L before the waypoint and a drift e to the side is pulled back by
atan((e - b) / L), at most pull_max: on a flight a trunk steered far across the treads' direction walks at an
angle to the risers (with no limit, seed 246 fell 0.65 m to the outer side of a flight turning 83 deg, yawed
89 deg).

Why the band: the crawl's body motion sways the trunk sideways by about +-7 cm every cycle (the CoM goes over
each support triangle). Aimed from the trunk itself, the set-point swung with it by up to +-14 deg at L = 0.5 m,
the yaw rate followed, and the trunk came to the first riser of a left-turning flight yawed 6 deg to the right
(seeds 25, 33, 205, 225 fell with the band 0, all four climbed with 0.08 m).

The follower is fed the controller's own state estimate (``RobotState.base_pos`` and ``R_WB``), never the
simulator's truth: it is what a navigation computer beside the controller would see. It imports nothing from
the simulator.

Parameters (our choices; the paper gives none):

- ``pass_radius_m`` = 0.3 m (:data:`PASS_RADIUS_M`, DESIGN.md's contract);
- ``lookahead_m`` L = 0.5 m (:data:`LOOKAHEAD_M`): about the distance from HyQ's CoM to its front feet plus a
  tread's half, so the set-point turns as the front feet reach a turned tread;
- ``sway_band_m`` b = 0.08 m (:data:`SWAY_BAND_M`): a little more than the crawl's sideways sway;
- ``max_pull_deg`` pull_max = 15 deg (:data:`MAX_PULL_DEG`): the pull of a 0.27 m offset;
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
    "LOOKAHEAD_M",
    "MAX_PULL_DEG",
    "MAX_YAW_RATE_RADPS",
    "PASS_RADIUS_M",
    "SWAY_BAND_M",
    "WaypointFollower",
    "wrap_angle",
]

PASS_RADIUS_M = 0.3  # [m] a waypoint is passed within this distance of the trunk's (x, y)
HEADING_GAIN_PER_S = 0.5  # [1/s] K_psi: yaw rate per radian of heading error
MAX_YAW_RATE_RADPS = 0.1  # [rad/s] |yaw_rate| limit
LOOKAHEAD_M = 0.5  # [m] the heading points at the path this far ahead of the trunk's projection on it
SWAY_BAND_M = 0.08  # [m] an offset from the path within this is taken for the crawl's sideways sway
MAX_PULL_DEG = 15.0  # [deg] the set-point differs from the path's direction by at most this


class WaypointFollower:
    """Heading follower along the path through ``waypoints`` ((N, 2) world (x, y) [m], N >= 1) at the user's
    ``vx``, ``vy`` [m/s]. :meth:`update` takes the estimated pose and returns the :class:`Command`; ``index`` is
    the next waypoint's (N once all are passed), ``heading_sp`` the heading set-point [rad] (None before the
    first update), ``path`` the polyline (N + 1, 2) [m] from the first update's position through the waypoints
    (None before it)."""

    def __init__(
        self,
        waypoints: Sequence[Sequence[float]],
        vx: float,
        vy: float = 0.0,
        pass_radius_m: float = PASS_RADIUS_M,
        heading_gain: float = HEADING_GAIN_PER_S,
        max_yaw_rate: float = MAX_YAW_RATE_RADPS,
        lookahead_m: float = LOOKAHEAD_M,
        sway_band_m: float = SWAY_BAND_M,
        max_pull_deg: float = MAX_PULL_DEG,
    ) -> None:
        wp = np.asarray(waypoints, dtype=float).reshape(-1, 2)
        if wp.shape[0] == 0:
            raise ValueError("WaypointFollower: at least one waypoint is needed")
        if not (pass_radius_m > 0 and heading_gain > 0 and max_yaw_rate > 0 and lookahead_m > 0):
            raise ValueError("WaypointFollower: pass_radius_m, heading_gain, max_yaw_rate and lookahead_m must be > 0")
        self.waypoints = wp
        self.vx, self.vy = float(vx), float(vy)
        self.pass_radius_m = float(pass_radius_m)
        self.heading_gain = float(heading_gain)
        self.max_yaw_rate = float(max_yaw_rate)
        self.lookahead_m = float(lookahead_m)
        if not sway_band_m >= 0:
            raise ValueError("WaypointFollower: sway_band_m must be >= 0")
        self.sway_band_m = float(sway_band_m)
        if not 0 < max_pull_deg <= 90:
            raise ValueError("WaypointFollower: max_pull_deg must be in (0, 90]")
        self.max_pull = math.radians(max_pull_deg)  # [rad]
        self.reset()

    def reset(self) -> None:
        """Back to the first waypoint, no set-point and no path yet."""
        self.index = 0
        self.heading_sp: float | None = None
        self.path: np.ndarray | None = None
        self._segment = 0  # the path segment the trunk was last projected on

    @property
    def done(self) -> bool:
        """Whether every waypoint has been passed."""
        return self.index >= len(self.waypoints)

    def _start_path(self, x: float, y: float) -> None:
        self.path = np.vstack([[x, y], self.waypoints])
        d = np.diff(self.path, axis=0)
        self._lengths = np.hypot(d[:, 0], d[:, 1])  # (N,) [m] the segments' lengths
        self._s_vertex = np.concatenate([[0.0], np.cumsum(self._lengths)])  # (N + 1,) [m] arc length at each vertex

    def _project(self, x: float, y: float) -> tuple[int, float]:
        """The segment and the along-segment parameter (unclamped: < 0 before its start, > 1 past its end) of
        the point of the current or the next segment closest to (x, y); the segment never goes back."""
        best = (math.inf, self._segment, 0.0)
        for j in range(self._segment, min(self._segment + 2, len(self._lengths))):
            a, b = self.path[j], self.path[j + 1]
            L = self._lengths[j]
            u = 0.0 if L == 0.0 else ((x - a[0]) * (b[0] - a[0]) + (y - a[1]) * (b[1] - a[1])) / (L * L)
            uc = min(max(u, 0.0), 1.0)
            dist = math.hypot(a[0] + uc * (b[0] - a[0]) - x, a[1] + uc * (b[1] - a[1]) - y)
            if dist < best[0] - 1e-12:
                best = (dist, j, u)
        self._segment = best[1]
        return best[1], best[2]

    def _point_at(self, s: float) -> tuple[float, float]:
        """The path's point at arc length s [m] (its last vertex beyond its end)."""
        if s >= self._s_vertex[-1]:
            return float(self.path[-1, 0]), float(self.path[-1, 1])
        j = max(int(np.searchsorted(self._s_vertex, s, side="right")) - 1, 0)
        L = self._lengths[j]
        u = 0.0 if L == 0.0 else (s - self._s_vertex[j]) / L
        a, b = self.path[j], self.path[j + 1]
        return float(a[0] + u * (b[0] - a[0])), float(a[1] + u * (b[1] - a[1]))

    def heading_error(self, xy: Sequence[float], yaw: float) -> float:
        """Advance past the waypoints within reach of ``xy`` (or gone past) and return wrap(psi_sp - yaw) [rad]."""
        x, y = float(xy[0]), float(xy[1])
        if self.path is None:
            self._start_path(x, y)
        wp = self.waypoints
        seg, u = self._project(x, y)
        # waypoint i ends segment i: passed once the projection is on a later segment or past its end (the last
        # one only within pass_radius_m: the heading holds after it, and a robot beside it would walk on past)
        passed = seg if u <= 1.0 else seg + 1
        self.index = max(self.index, min(passed, len(wp) - 1))
        while self.index < len(wp) and math.hypot(wp[self.index, 0] - x, wp[self.index, 1] - y) <= self.pass_radius_m:
            self.index += 1
        if self.index < len(wp):
            s = self._s_vertex[seg] + min(max(u, 0.0), 1.0) * self._lengths[seg]
            # the aim is taken from the trunk's position with its sway removed: its projection on the path, moved
            # toward the trunk by what its distance from the path exceeds sway_band_m
            qx, qy = self._point_at(s)
            off = math.hypot(x - qx, y - qy)
            keep = max(off - self.sway_band_m, 0.0) / off if off > 0.0 else 0.0
            ox, oy = qx + keep * (x - qx), qy + keep * (y - qy)
            # never behind the next waypoint's segment start (a waypoint passed within its radius stays passed)
            s = max(s, self._s_vertex[self.index]) if self.index > seg else s
            cx, cy = self._point_at(s + self.lookahead_m)
            if math.hypot(cx - qx, cy - qy) > 1e-9:  # the path's direction, and the pull back to it, limited
                along = math.atan2(cy - qy, cx - qx)
                pull = wrap_angle(math.atan2(cy - oy, cx - ox) - along)
                self.heading_sp = along + min(max(pull, -self.max_pull), self.max_pull)
            elif math.hypot(cx - ox, cy - oy) > 1e-9:  # projected on the last waypoint: aim at it
                self.heading_sp = math.atan2(cy - oy, cx - ox)
            elif self.heading_sp is None:
                self.heading_sp = float(yaw)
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
