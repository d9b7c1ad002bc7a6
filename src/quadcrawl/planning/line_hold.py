"""The line of travel held as the heading is (ours, ``controller.line_hold``).

The planner holds the user's heading by integrating the commanded yaw rate
(:func:`~quadcrawl.planning.crawl.integrate_heading`); nothing held the line the robot travels along. Each foothold
is planned from the actual state, so every error the crawl makes across its travel stays in it, and errors with a
sign add up. Crawling sideways, HyQ's front feet end their steps 1.0-1.9 cm ahead of their footholds and its hind
feet 1.5-2.4 cm behind, most of it sliding as they load at touchdown (the impedance pushing the foot down along the
searching motion has a part along the trunk), and the feet crept backwards: their centroid 5 cm in 40 s at 0.062 m/s
on flat ground, 30 cm over a stairs course crossed sideways, whose 1.6 m wide flight the robot then walked off
(README, "The crawl").

:class:`LineHold` keeps that line: a straight set-point (no yaw rate) draws a line through the feet's centroid along
the set-point's direction in the world (at the user's heading), and each lift-off moves its foothold back towards
the line by ``gain`` times the centroid's distance from it beyond ``deadband_m``, at most ``max_shift_m``. The
feet's centroid is the measure: the CoM sways across the travel between the support triangles, the feet do not. A
new set-point, a yaw rate or standing still draws the line again, so a heading follower's (waypoints') turns and a
user's joystick start a new line each time they change the command.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["LineHold"]


class LineHold:
    """The line of travel of a straight set-point and the foothold shift back to it (module docstring).

    ``deadband_m`` [m] the distance from the line left alone, ``gain`` the share of the distance beyond it
    that each lift-off takes back, ``max_shift_m`` [m] the largest shift of one foothold."""

    def __init__(self, deadband_m: float, gain: float, max_shift_m: float) -> None:
        self.deadband_m = float(deadband_m)
        self.gain = float(gain)
        self.max_shift_m = float(max_shift_m)
        self.reset()

    def reset(self) -> None:
        """No line: the next :meth:`shift` with a straight set-point draws one."""
        self._key: tuple | None = None
        self.origin: tuple[float, float] | None = None  # [m] a point of the line (world)
        self.normal: tuple[float, float] | None = None  # unit, to the left of the travel (world)
        self.shifts = 0  # footholds moved back towards the line

    def distance(self, feet_xy: np.ndarray) -> float | None:
        """[m] the signed distance of the feet's centroid (``feet_xy`` (4, 2) [m], world) from the line, to the
        left of the travel positive; None without a line."""
        if self.origin is None:
            return None
        cx, cy = _centroid(feet_xy)
        return (cx - self.origin[0]) * self.normal[0] + (cy - self.origin[1]) * self.normal[1]

    def shift(self, cmd: tuple[float, float, float], yaw_des: float, feet_xy: np.ndarray) -> tuple[float, float]:
        """(dx, dy) [m] (world) the foothold of a lift-off now moves by, for the set-point ``cmd`` (vx [m/s],
        vy [m/s], yaw rate [rad/s]) in force, the user's heading ``yaw_des`` [rad] and the feet ``feet_xy``
        (4, 2) [m] (world, the lifting foot's included). A set-point other than the line's draws the line
        again through the feet's centroid (no shift then); a turning or zero one draws none."""
        vx, vy, wz = cmd
        speed = math.hypot(vx, vy)
        key = (vx, vy, yaw_des)
        if wz != 0.0 or speed == 0.0:
            self._key = self.origin = self.normal = None
            return 0.0, 0.0
        if key != self._key:
            self._key = key
            c, s = math.cos(yaw_des), math.sin(yaw_des)
            ux, uy = (c * vx - s * vy) / speed, (s * vx + c * vy) / speed  # the travel's direction (world)
            self.origin, self.normal = _centroid(feet_xy), (-uy, ux)
            return 0.0, 0.0
        d = self.distance(feet_xy)
        beyond = abs(d) - self.deadband_m
        if beyond <= 0.0:
            return 0.0, 0.0
        back = -math.copysign(min(self.gain * beyond, self.max_shift_m), d)
        self.shifts += 1
        return back * self.normal[0], back * self.normal[1]


def _centroid(feet_xy: np.ndarray) -> tuple[float, float]:
    """(x, y) [m] the centroid of the feet ``feet_xy`` (4, 2) [m]."""
    cx, cy = np.asarray(feet_xy, dtype=float).mean(axis=0).tolist()
    return cx, cy
