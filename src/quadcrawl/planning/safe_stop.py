"""The safe stop: the planner that takes over from the crawl when a sensor fault outlasts
``controller.fault_timeout_s`` (:mod:`quadcrawl.estimation.sensor_check`), and keeps the robot standing for the
rest of the run (the controller latches it).

What it does, from the last references the crawl gave (its :class:`~quadcrawl.interface.PlannerOutput`), so
that nothing jumps:

- no new swing. The feet that are down stay down: their references stay where the crawl held them, and a
  leg that was being unloaded or loaded is loaded fully again over the load/unload time ``T_lu``.
- a leg in swing is brought down: a quintic from its reference position and velocity to the point below
  where it would have stopped (its horizontal velocity braked over the descent, at most ``LANDING_REACH_M``
  on), ``LANDING_DEPTH_M`` below the plane through the stance feet (or below its own reference, where it is
  already lower: a foot searching down a step), in ``LANDING_TIME_S``, then on downwards at the searching
  speed (``touchdown.search_speed_mps``, at most ``SEARCH_DEPTH_M``) until it finds ground. It stays out of the trunk
  controller's contacts, so the trunk stands on the other three feet; once it is down and the contact
  estimate (when it rests on good readings) sees it pressed on the ground
  (``controller.safe_stop_join_force_n``), it joins them with a load ramp over ``T_lu``.
- the trunk is brought to rest over the support polygon: its CoM reference goes, by a quintic from the
  reference's position, velocity and acceleration, to the centroid of the stance feet (three or four, their
  vertices' mean: inside the polygon), its height shifted by the rise of the stance feet's plane over the
  move, in ``SETTLE_TIME_S``; the orientation reference holds the last one. The trunk controller and the
  joint impedance then hold it there.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

import numpy as np

from quadcrawl.config import ControllerParams
from quadcrawl.interface import Command, MapView, Planner, PlannerOutput, PlannerStatus, RobotState, TrunkReference
from quadcrawl.mathx.quintic import Quintic
from quadcrawl.mathx.rotations import rpy_to_matrix_zyx

__all__ = ["LANDING_DEPTH_M", "LANDING_REACH_M", "LANDING_TIME_S", "SETTLE_TIME_S", "SafeStopPlanner", "stance_plane"]

SETTLE_TIME_S = 1.0  # [s] the CoM reference's move to the centroid of the stance feet
LANDING_TIME_S = 0.4  # [s] a swinging foot's descent
LANDING_DEPTH_M = 0.02  # [m] the descent ends this far below the stance feet's plane (the foot finds ground)
LANDING_REACH_M = 0.08  # [m] farthest a swinging foot goes on horizontally while it is brought down
CONTACT_TICKS = 3  # trunk ticks of contact after the descent that let a landed foot join the stance
SEARCH_DEPTH_M = 0.10  # [m] a foot that found no ground at the end of its descent searches this much deeper


def stance_plane(feet: np.ndarray) -> tuple[float, float, float]:
    """The plane z = a + b x + c y (a [m], b and c [-]) through the feet (n, 3) [m], n >= 3, in least squares;
    a horizontal plane at their mean height where they are collinear or fewer."""
    feet = np.asarray(feet, dtype=float)
    if len(feet) >= 3:
        A = np.column_stack([np.ones(len(feet)), feet[:, 0], feet[:, 1]])
        sol, _, rank, _ = np.linalg.lstsq(A, feet[:, 2], rcond=None)
        if rank == 3:
            return float(sol[0]), float(sol[1]), float(sol[2])
    return float(feet[:, 2].mean()) if len(feet) else 0.0, 0.0, 0.0


class SafeStopPlanner:
    """Stops the robot standing from the last references ``plan`` of the ``previous`` planner at time ``t``
    [s] (see the module docstring). ``contacts_trusted`` says, each tick, whether the contact estimate rests
    on good readings (a landed foot joins the stance only then). ``status`` is the previous planner's
    counters with the phase ``"safe_stop"``."""

    def __init__(
        self,
        previous: Planner,
        t: float,
        plan: PlannerOutput,
        params: ControllerParams,
        contacts_trusted: Callable[[], bool] = lambda: True,
    ) -> None:
        self.previous = previous
        self.contacts_trusted = contacts_trusted
        self.t0 = float(t)
        self.t_lu = max(params.stepping.load_unload_time_s, 1e-3)
        self.search_speed = params.touchdown.search_speed_mps
        self.join_force_n = params.safe_stop_join_force_n  # [N] a landed foot's normal force that joins it
        self._stop(plan)

    def _stop(self, plan: PlannerOutput) -> None:
        self.stance0 = np.array(plan.stance, dtype=bool)
        self.load0 = np.where(self.stance0, np.asarray(plan.load_scale, dtype=float), 0.0)
        self.feet = np.array(plan.feet_pos, dtype=float)
        self.normals = np.array(plan.normals, dtype=float)
        self.mu = None if plan.mu is None else np.array(plan.mu, dtype=float)
        stance_feet = self.feet[self.stance0]
        a, b, c = stance_plane(stance_feet)
        # the swinging legs' descents
        self.landing: dict[int, Quintic] = {}
        for leg in np.flatnonzero(~self.stance0).tolist():
            p0, v0 = self.feet[leg], np.asarray(plan.feet_vel[leg], dtype=float)
            brake = 0.5 * v0[:2] * LANDING_TIME_S  # braked at a constant rate over the descent ...
            n = float(np.hypot(*brake))
            if n > LANDING_REACH_M:  # ... but no farther than this (a fast swing stops short of its foothold)
                brake *= LANDING_REACH_M / n
            xy = p0[:2] + brake
            z = min(a + b * xy[0] + c * xy[1], p0[2]) - LANDING_DEPTH_M
            self.landing[leg] = Quintic.from_boundary(p0, v0, 0.0, np.array([*xy, z]), 0.0, 0.0, LANDING_TIME_S)
        self.joined: dict[int, float] = {}  # landed leg -> when it joined the stance [s, since t0]
        self._contact_ticks = dict.fromkeys(self.landing, 0)
        # the trunk: to the centroid of the stance feet, at rest
        tr = plan.trunk
        com0 = np.asarray(tr.com_pos, dtype=float)
        if len(stance_feet):
            target_xy = stance_feet[:, :2].mean(axis=0)
        else:  # no foot down (never in a crawl): stay where the reference is
            target_xy = com0[:2]
        dz = b * (target_xy[0] - com0[0]) + c * (target_xy[1] - com0[1])
        self.com_target = np.array([*target_xy, com0[2] + dz])
        self.com = Quintic.from_boundary(com0, tr.com_vel, tr.com_acc, self.com_target, 0.0, 0.0, SETTLE_TIME_S)
        self.R_des = np.array(tr.R_des, dtype=float)

    # -- the Planner protocol -----------------------------------------------------------------------------
    def reset(self, com_pos: np.ndarray, yaw: float, feet_pos: np.ndarray) -> None:
        """Stand at the CoM (3,) [m] and feet (4, 3) [m], all four down (a stopped robot started again)."""
        zeros = np.zeros(3)
        trunk = TrunkReference(np.asarray(com_pos, float), zeros, zeros, rpy_to_matrix_zyx(0.0, 0.0, yaw), zeros, zeros)
        feet = np.asarray(feet_pos, dtype=float)
        self._stop(
            PlannerOutput(trunk, feet, np.zeros((4, 3)), np.ones(4, bool), np.ones(4), np.tile([0.0, 0.0, 1.0], (4, 1)))
        )

    def update(self, t: float, state: RobotState, command: Command, map_view: MapView | None = None) -> PlannerOutput:
        """References at time t [s]; the command is ignored (stopped)."""
        ts = t - self.t0
        c, cd, cdd = self.com.eval(ts)
        zeros = np.zeros(3)
        trunk = TrunkReference(
            com_pos=c, com_vel=cd, com_acc=cdd, R_des=self.R_des.copy(), omega=zeros, omega_dot=zeros
        )
        feet = self.feet.copy()
        feet_vel = np.zeros((4, 3))
        stance = self.stance0.copy()
        ramp = min(ts / self.t_lu, 1.0)
        load = np.where(stance, self.load0 + (1.0 - self.load0) * ramp, 0.0)
        trusted = self.contacts_trusted()
        for leg, q in self.landing.items():
            if leg in self.joined:  # held where it found the ground
                stance[leg] = True
                load[leg] = min((ts - self.joined[leg]) / self.t_lu, 1.0)
                continue
            p, v, _ = q.eval(ts)
            if ts > q.duration:  # no ground yet: search on downwards
                depth = min((ts - q.duration) * self.search_speed, SEARCH_DEPTH_M)
                p = p - np.array([0.0, 0.0, depth])
                v = np.array([0.0, 0.0, -self.search_speed if depth < SEARCH_DEPTH_M else 0.0])
            feet[leg], feet_vel[leg] = p, v
            # pressed on the ground by the impedance alone (out of the QP), a landed foot carries tens of
            # newtons, under the crawl's contact threshold: its estimated force along the normal decides
            down = ts >= q.duration and trusted and float(state.grf[leg] @ self.normals[leg]) > self.join_force_n
            self._contact_ticks[leg] = self._contact_ticks[leg] + 1 if down else 0
            if self._contact_ticks[leg] >= CONTACT_TICKS:
                self.joined[leg] = ts
                self.feet[leg] = p  # its reference from now on: where it found the ground
                stance[leg] = True
                load[leg] = 0.0
        return PlannerOutput(
            trunk=trunk,
            feet_pos=feet,
            feet_vel=feet_vel,
            stance=stance,
            load_scale=load,
            normals=self.normals.copy(),
            mu=None if self.mu is None else self.mu.copy(),
        )

    @property
    def status(self) -> PlannerStatus:
        """The previous planner's counters, in the phase ``safe_stop``."""
        return replace(self.previous.status, phase="safe_stop")

    @property
    def settled_at(self) -> float:
        """[s] when the references come to rest (the CoM's move and every descent done)."""
        return self.t0 + max([SETTLE_TIME_S, *(q.duration for q in self.landing.values())])
