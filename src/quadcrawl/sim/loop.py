"""The closed loop, written once: the world and the controller stepped together at 1 kHz, watched by observers.

Each tick the controller reads what it asks for (``controller.needs_full_sensors``): the full
:class:`~quadcrawl.interface.Sensors` on trunk ticks (250 Hz), the joint encoders alone
(:class:`~quadcrawl.interface.JointReadings`) on the impedance-only ticks between them. The user's set-point
comes from a command source, a callable ``t [s] -> Command``, read on trunk ticks (the only ticks that use it).
The loop times the controller on trunk ticks and on impedance ticks separately, and the physics step.
The scenario's sensor faults (:mod:`quadcrawl.sim.faults`) are applied to the readings on their way to the
controller; without faults the readings go straight through.

Observers (:class:`Observer`) watch: ``on_start`` before the first tick, ``on_tick`` after every tick (the
physics step done), ``on_end`` after the last. ``on_tick`` returns None to go on, or a reason (a string) to
stop: every observer still sees that tick, then the loop stops. `run`, `view`, `bench` and the experiments
all run this loop; metrics, fall and goal checks, video, the viewer and progress bars are observers.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable
from typing import Protocol

import numpy as np

from quadcrawl.config import SIM_DT
from quadcrawl.controller import Controller
from quadcrawl.errors import QuadcrawlError
from quadcrawl.interface import STAND_STILL, Command
from quadcrawl.planning.navigation import WaypointFollower
from quadcrawl.sim.faults import FaultInjector
from quadcrawl.sim.world import World

__all__ = ["ClosedLoop", "CommandSource", "FallCheck", "GoalCheck", "Observer", "Progress", "scenario_commands"]

CommandSource = Callable[[float], Command]  # time [s] -> the user's set-point then


def scenario_commands(scenario, controller: Controller | None = None) -> CommandSource:
    """The command source of a scenario: its ``command`` table (constant or scheduled) at time t [s].

    With ``command.waypoints`` it is the heading follower (:class:`~quadcrawl.planning.navigation.WaypointFollower`)
    fed with ``controller``'s own state estimate (``controller.state``: never the simulator's truth); before
    the controller's first estimate it asks vx, vy with no turn. Waypoints need the controller.
    """
    cmd = scenario.command
    if cmd.waypoints:
        if controller is None:
            raise QuadcrawlError("command.waypoints: the heading follower needs the controller's state estimate")
        follower = WaypointFollower(cmd.waypoints, cmd.vx, cmd.vy)
        straight = Command(cmd.vx, cmd.vy, 0.0)

        def follow(t: float) -> Command:
            state = controller.state
            if state is None:
                return straight
            return follower.update_from_rotation(state.base_pos, state.R_WB)

        follow.follower = follower  # type: ignore[attr-defined]
        return follow
    at = scenario.command.at
    last: list = [None, STAND_STILL]  # the last (vx, vy, yaw_rate) row and its Command: built once per change

    def command(t: float) -> Command:
        row = at(t)
        if row != last[0]:
            last[0], last[1] = row, Command(*row)
        return last[1]

    return command


class Observer(Protocol):
    """Watches a :class:`ClosedLoop` run. Subclass it for the no-op defaults and override what you need.

    The loop's attributes tell an observer where the run stands: ``world``, ``controller``, ``tick`` (index
    of the tick just run, from 0), ``trunk`` (whether it was a trunk tick), ``tau`` (its torques (12,) [Nm]),
    ``command`` (the set-point in force), ``n_ticks`` (the ticks asked for).
    """

    def on_start(self, loop: ClosedLoop) -> None:
        """Before the first tick."""

    def on_tick(self, loop: ClosedLoop) -> str | None:
        """After every tick (controller and physics stepped); a reason (str) asks the loop to stop."""
        return None

    def on_end(self, loop: ClosedLoop) -> None:
        """After the last tick (also when the run ends by an exception)."""


class ClosedLoop:
    """``world`` driven by ``controller`` at the simulator's rate, the set-point from ``commands``.

    After :meth:`run`: ``trunk_tick_s``, ``impedance_tick_s`` (controller steps on trunk and impedance-only
    ticks) and ``physics_s`` (physics steps), lists of durations [s]; ``wall_s`` [s] the wall time of the
    run; ``stop_reason`` (None when it ran all its ticks). ``faults`` is the injector of the world's
    scenario's sensor faults (None without any).
    """

    def __init__(self, world: World, controller: Controller, commands: CommandSource | None = None) -> None:
        self.world = world
        self.controller = controller
        self.commands = commands if commands is not None else (lambda t: STAND_STILL)
        self.command: Command = STAND_STILL
        self.tick = -1
        self.trunk = False
        self.tau = np.zeros(12)
        self.n_ticks = 0
        self.trunk_tick_s: list[float] = []
        self.impedance_tick_s: list[float] = []
        self.physics_s: list[float] = []
        self.wall_s = 0.0
        self.stop_reason: str | None = None
        faults = world.scenario.faults
        self.faults: FaultInjector | None = FaultInjector(faults) if faults else None

    @property
    def time(self) -> float:
        """Simulated time [s]."""
        return self.world.time

    def run(self, duration_s: float, observers: Iterable[Observer] = ()) -> str | None:
        """Step for ``duration_s`` [s] of simulated time (rounded to whole ticks) or until an observer asks to
        stop; returns that observer's reason, or None."""
        if not duration_s > 0:  # also refuses NaN
            raise QuadcrawlError(f"closed loop: duration {duration_s} s must be > 0")
        observers = tuple(observers)
        world, ctrl, commands = self.world, self.controller, self.commands
        self.n_ticks = n_ticks = int(round(duration_s / SIM_DT))
        self.trunk_tick_s, self.impedance_tick_s, self.physics_s = trunk_s, imp_s, phys_s = [], [], []
        self.stop_reason = reason = None
        add_trunk, add_imp, add_phys = trunk_s.append, imp_s.append, phys_s.append
        clock = time.perf_counter
        on_tick = [o.on_tick for o in observers]
        for o in observers:
            o.on_start(self)
        command = self.command
        read_sensors, read_joints = world.sensors, world.joint_readings
        inj = self.faults
        if inj is not None:  # bound here: a run without faults reads the world directly

            def read_sensors():
                return inj.sensors(world.sensors())

            def read_joints():
                return inj.joints(world.joint_readings())

        wall0 = clock()
        try:
            for k in range(n_ticks):
                self.tick = k
                if ctrl.needs_full_sensors:
                    readings = read_sensors()
                    self.command = command = commands(world.time)
                    t0 = clock()
                    tau = ctrl.step(readings, command)
                    add_trunk(clock() - t0)
                    self.trunk = True
                else:
                    readings = read_joints()
                    t0 = clock()
                    tau = ctrl.step(readings, command)
                    add_imp(clock() - t0)
                    self.trunk = False
                self.tau = tau
                t0 = clock()
                world.step(tau)
                add_phys(clock() - t0)
                for f in on_tick:
                    why = f(self)
                    if why is not None and reason is None:
                        reason = why
                if reason is not None:
                    break
        finally:
            self.wall_s = clock() - wall0
            self.stop_reason = reason
            for o in observers:
                o.on_end(self)
        return reason


class FallCheck(Observer):
    """Stops the run when the robot falls (:meth:`World.fall_check`, on trunk ticks); ``reason`` says why."""

    def __init__(self) -> None:
        self.reason: str | None = None
        self.time_s: float | None = None  # [s] when it fell

    @property
    def fell(self) -> bool:
        """Whether the robot fell."""
        return self.reason is not None

    def on_start(self, loop: ClosedLoop) -> None:
        self.reason = self.time_s = None

    def on_tick(self, loop: ClosedLoop) -> str | None:
        if not loop.trunk:
            return None
        why = loop.world.fall_check()
        if why is not None:
            self.reason, self.time_s = why, loop.world.time
            return f"fell: {why}"
        return None


class GoalCheck(Observer):
    """Notes when the trunk's base first reaches the goal (on trunk ticks) in ``time_s`` [s], and stops the
    run there when ``stop``: passing world ``x_m`` [m], or, with ``position`` (x, y) [m], its (x, y) within
    ``radius_m`` [m] of it. No goal (both None): never reached. :meth:`of` builds it from a scenario's goal."""

    def __init__(
        self,
        x_m: float | None,
        stop: bool = True,
        position: tuple[float, float] | None = None,
        radius_m: float | None = None,
    ) -> None:
        if position is not None and (radius_m is None or x_m is not None):
            raise ValueError("GoalCheck: a position goal needs radius_m and no x_m")
        self.x_m = x_m
        self.position = None if position is None else (float(position[0]), float(position[1]))
        self.radius_m = radius_m
        self.stop = stop
        self.time_s: float | None = None

    @classmethod
    def of(cls, goal, stop: bool = True) -> GoalCheck:
        """The check of a scenario's :class:`~quadcrawl.sim.scenario.Goal`."""
        return cls(goal.x_m, stop=stop, position=goal.position, radius_m=goal.radius_m)

    @property
    def defined(self) -> bool:
        """Whether there is a goal."""
        return self.x_m is not None or self.position is not None

    @property
    def reached(self) -> bool:
        """Whether the goal was reached."""
        return self.time_s is not None

    def reached_before(self, fall: FallCheck) -> bool:
        """Whether the goal was reached before any fall (a fall on the same tick counts as first)."""
        return self.time_s is not None and (fall.time_s is None or self.time_s < fall.time_s)

    def on_start(self, loop: ClosedLoop) -> None:
        self.time_s = None

    def on_tick(self, loop: ClosedLoop) -> str | None:
        if not self.defined or not loop.trunk or self.time_s is not None:
            return None
        base = loop.world.base_pos_in_world()
        if self.position is not None:
            there = math.hypot(base[0] - self.position[0], base[1] - self.position[1]) <= self.radius_m
        else:
            there = base[0] >= self.x_m
        if there:
            self.time_s = loop.world.time
            return "goal reached" if self.stop else None
        return None


class Progress(Observer):
    """Calls ``report(fraction done)`` about 200 times over a run, and with 1.0 at its end."""

    def __init__(self, report: Callable[[float], None]) -> None:
        self.report = report
        self._every = 1

    def on_start(self, loop: ClosedLoop) -> None:
        self._every = max(1, loop.n_ticks // 200)

    def on_tick(self, loop: ClosedLoop) -> str | None:
        k = loop.tick
        if k % self._every == 0:
            self.report(k / loop.n_ticks)
        return None

    def on_end(self, loop: ClosedLoop) -> None:
        self.report(1.0)
