"""The scenario's schema: its top-level keys and tables, parsed, checked and turned back into a table."""

from __future__ import annotations

import types
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from quadcrawl.config import ControllerParams, canonical_table
from quadcrawl.errors import ScenarioError
from quadcrawl.robot.robots import UserRobot, robot_names
from quadcrawl.schema import ErrorFactory, Schema, format_number, from_table, param, to_dict
from quadcrawl.sim.scenario.elements import (
    Box,
    Bricks,
    CourseElement,
    Disturbance,
    SensorFault,
    Stairs,
    Stones,
    TerrainElement,
    element_end_x,
)

__all__ = [
    "CommandSchedule",
    "Goal",
    "PERCEPTION_MODES",
    "Perception",
    "ROBOTS",
    "Scenario",
    "SensorNoise",
    "Start",
    "parse_scenario",
    "scenario_error",
    "scenario_to_dict",
]

PERCEPTION_MODES = ("blind", "vision", "auto")
ROBOTS = robot_names()


def scenario_error(source: str) -> ErrorFactory:
    """The error factory of a scenario from ``source``: ``scenario 'foo.toml': <message>``."""
    return lambda message: ScenarioError(f"scenario {source!r}: {message}")


class _Table(Schema, error=ScenarioError):
    """A table of the scenario."""


@dataclass(frozen=True)
class Start(_Table, path="start"):
    """Initial trunk placement."""

    position: tuple[float, float] = param((0.0, 0.0), unit="m", doc="trunk (x, y), world")
    yaw_deg: float = param(0.0, unit="deg", doc="heading")


@dataclass(frozen=True)
class Goal(_Table, path="goal"):
    """What success means beyond not falling: passing a world x, or reaching a position (one of the two)."""

    x_m: float | None = param(None, unit="m", doc="success: the trunk passes this world x; unset: survive the duration")
    position: tuple[float, float] | None = param(
        None, unit="m", doc="success: the trunk's (x, y) comes within radius_m of this world (x, y) (instead of x_m)"
    )
    radius_m: float | None = param(None, unit="m", gt=0.0, doc="how near position counts as reached (with position)")

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.position is not None and self.x_m is not None:
            self.fail("position", "give either x_m or position, not both")
        if self.position is not None and self.radius_m is None:
            self.fail("radius_m", "is needed with position")
        if self.position is None and self.radius_m is not None:
            self.fail("radius_m", "has no meaning without position")

    @property
    def defined(self) -> bool:
        """Whether there is a goal (else: survive the duration)."""
        return self.x_m is not None or self.position is not None


@dataclass(frozen=True)
class CommandSchedule(_Table, path="command"):
    """The user's set-point in the base's heading frame, constant or piecewise constant in time.

    ``schedule`` rows are ``(t [s], vx [m/s], vy [m/s], yaw_rate [rad/s])`` with strictly increasing ``t``:
    the last row whose ``t <= now`` holds, and before the first row the constant ``vx, vy, yaw_rate``.
    """

    vx: float = param(0.0, unit="m/s", doc="forward speed")
    vy: float = param(0.0, unit="m/s", doc="lateral speed (left positive)")
    yaw_rate: float = param(0.0, unit="rad/s", doc="turning rate (left positive)")
    schedule: tuple[tuple[float, float, float, float], ...] = param(
        (), layout="[t, vx, vy, yaw_rate]", doc="rows: from time t [s] on, that set-point; times increasing"
    )
    waypoints: tuple[tuple[float, float], ...] = param(
        (),
        layout="[x, y]",
        doc="heading follower (planning/navigation.py): the heading points at the next waypoint (world, m), passed "
        "within 0.3 m; yaw rate 0.5 1/s x heading error, at most 0.1 rad/s; after the last the heading holds; "
        "not with yaw_rate or schedule",
    )

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.waypoints and self.schedule:
            self.fail("waypoints", "cannot be combined with schedule (the follower sets the yaw rate)")
        if self.waypoints and self.yaw_rate != 0.0:
            self.fail("waypoints", "cannot be combined with yaw_rate (the follower sets the yaw rate)")
        previous = None
        for i, (t_row, *_) in enumerate(self.schedule):
            if t_row < 0.0:
                self.fail(f"schedule[{i}][0]", f"time must be >= 0, got {format_number(t_row)}")
            if previous is not None and t_row <= previous:
                self.fail(
                    f"schedule[{i}][0]",
                    f"times must be increasing, got {format_number(t_row)} after {format_number(previous)}",
                )
            previous = t_row

    def at(self, t: float) -> tuple[float, float, float]:
        """Return ``(vx [m/s], vy [m/s], yaw_rate [rad/s])`` commanded at time ``t`` [s]."""
        current = (self.vx, self.vy, self.yaw_rate)
        for t_row, vx, vy, yaw_rate in self.schedule:
            if t_row <= t:
                current = (vx, vy, yaw_rate)
            else:
                break
        return current


@dataclass(frozen=True)
class Perception(_Table, path="perception"):
    """Which terrain knowledge the controller has, the height map's grid and how the map degrades.

    The map is a 2.5D grid of ``resolution_m`` cells, ``size_m`` x ``size_m`` around the robot, scanned from
    the world ``rate_hz`` times a second (sim/perception_sim.py); the degradation keys act on it in that order:
    white noise per cell, vertical and horizontal registration drift (a random walk of one step per touchdown),
    a constant offset, dropped cells, a latency. In a blind run they have no effect (metrics ``warnings`` says so).
    """

    mode: str = param(
        "blind",
        choices=PERCEPTION_MODES,
        doc="blind: haptic only (IV-A); vision: the full map (IV-B, IV-C); auto: its use set by its measured quality",
    )
    resolution_m: float = param(0.04, unit="m", gt=0.0, le=0.5, doc="height map cell size (must divide size_m)")
    size_m: float = param(3.0, unit="m", gt=0.0, le=10.0, doc="side of the square height map around the robot")
    rate_hz: float = param(10.0, unit="Hz", gt=0.0, le=250.0, doc="map scans per second (at most the trunk rate)")
    # the degradation of the height map: no effect in a blind run
    noise_std_m: float = param(0.0, unit="m", ge=0.0, doc="white noise on map heights, per cell and scan")
    drift_m_per_step: float = param(
        0.0, unit="m", ge=0.0, doc="vertical map drift: +- this much (random sign) at every touchdown"
    )
    xy_drift_m_per_step: float = param(
        0.0, unit="m", ge=0.0, doc="horizontal map drift: this much in a random direction at every touchdown"
    )
    offset_m: float = param(0.0, unit="m", doc="constant vertical map error")
    dropout: float = param(0.0, ge=0.0, lt=1.0, doc="fraction of cells lost (NaN), per cell and scan")
    latency_s: float = param(0.0, unit="s", ge=0.0, le=5.0, doc="the planner sees the map of this long ago")

    def __post_init__(self) -> None:
        super().__post_init__()
        cells = self.size_m / self.resolution_m
        if abs(cells - round(cells)) > 1e-6 * max(cells, 1.0):
            self.fail(
                "resolution_m",
                f"{format_number(self.resolution_m)} m does not divide size_m = {format_number(self.size_m)} m "
                f"into whole cells ({cells:.3f})",
            )
        if round(cells) < 3 or round(cells) > 500:
            self.fail(
                "resolution_m",
                f"size_m / resolution_m = {round(cells)} cells per side; must be 3 to 500",
            )

    @property
    def map_age_s(self) -> float:
        """[s] how old a healthy map can be when it is read: the latency plus one scan period."""
        return self.latency_s + 1.0 / self.rate_hz

    @property
    def degradation_keys_set(self) -> tuple[str, ...]:
        """The degradation keys that differ from their no-effect defaults."""
        names = ("noise_std_m", "drift_m_per_step", "xy_drift_m_per_step", "offset_m", "dropout", "latency_s")
        return tuple(n for n in names if getattr(self, n) != 0.0)


@dataclass(frozen=True)
class SensorNoise(_Table, path="sensors"):
    """Noise and bias on the readings the controller gets (the ``sensors`` table, an extension of DESIGN.md).

    Shin contact sensors are on by default: Section V-D needs the contact location "with a dedicated sensor
    or an estimation algorithm"; we model the sensor.
    """

    base_pos_noise_std_m: float = param(0.0, unit="m", ge=0.0, doc="white noise on the base position")
    base_vel_noise_std_mps: float = param(0.0, unit="m/s", ge=0.0, doc="white noise on the base velocity")
    base_ori_noise_std_rad: float = param(0.0, unit="rad", ge=0.0, doc="white noise on the base orientation")
    gyro_noise_std_radps: float = param(0.0, unit="rad/s", ge=0.0, doc="white noise on the gyro")
    joint_pos_noise_std_rad: float = param(0.0, unit="rad", ge=0.0, doc="white noise on the joint positions")
    joint_vel_noise_std_radps: float = param(0.0, unit="rad/s", ge=0.0, doc="white noise on the joint velocities")
    joint_torque_noise_std_nm: float = param(0.0, unit="N m", ge=0.0, doc="white noise on the joint torques")
    base_pos_bias_m: tuple[float, float, float] = param((0.0, 0.0, 0.0), unit="m", doc="bias of the base position")
    base_vel_bias_mps: tuple[float, float, float] = param((0.0, 0.0, 0.0), unit="m/s", doc="bias of the base velocity")
    gyro_bias_radps: tuple[float, float, float] = param((0.0, 0.0, 0.0), unit="rad/s", doc="bias of the gyro")
    foot_force_sensors: bool = param(False, doc="whether foot contact sensors exist")
    shin_contact_sensors: bool = param(True, doc="whether shin contact sensors report where a shin touches")


def _freeze(value: Any) -> Any:
    if isinstance(value, Mapping):
        return types.MappingProxyType({k: _freeze(v) for k, v in value.items()})
    if isinstance(value, list | tuple):
        return tuple(_freeze(v) for v in value)
    return value


def _controller_table(value: Any, path: str, error: ErrorFactory) -> Mapping[str, Any]:
    """The ``controller`` table, validated by ControllerParams' own schema, kept with the old flat keys in
    their nested places (read-only)."""
    table = canonical_table(value, path=path, error=error)
    ControllerParams.from_table(table, path=path, error=error)
    return _freeze(table)


@dataclass(frozen=True, kw_only=True)
class Scenario(_Table, path=""):
    """A validated scenario. ``controller`` is the ``controller`` table as written, the old flat keys moved
    to their nested places (read-only; :attr:`controller_params` builds it); ``source`` is the file or built-in
    name it came from (for messages)."""

    name: str = param(doc="the scenario's name (not empty)")
    description: str = param("", doc="what it shows; its first line is listed by `quadcrawl list`")
    duration_s: float = param(unit="s", gt=0.0, doc="stop after this much simulated time")
    robot: str | UserRobot = param(
        "hyq",
        choices=ROBOTS,
        doc="a built-in robot by name, or a table for a user's own (robot.* below; README, 'Other robots')",
    )
    seed: int = param(0, ge=0, doc="seed of every random draw (stones, bricks, noise, disturbances)")
    start: Start = param(Start(), doc="initial placement")
    goal: Goal = param(Goal(), doc="success criterion")
    command: CommandSchedule = param(CommandSchedule(), doc="the user's set-point")
    perception: Perception = param(Perception(), doc="terrain knowledge")
    controller: Mapping[str, Any] = param(
        types.MappingProxyType({}),
        parse=_controller_table,
        doc="controller parameters by name (docs/parameters.md)",
    )
    sensors: SensorNoise = param(SensorNoise(), doc="sensor noise and biases")
    terrain: tuple[TerrainElement, ...] = param((), doc="terrain elements, by type (below)")
    disturbance: tuple[Disturbance, ...] = param((), doc="external forces, by type (below)")
    faults: tuple[SensorFault, ...] = param((), doc="sensor faults, by type (below)")
    source: str = field(default="")

    def __post_init__(self) -> None:
        super().__post_init__()
        if not self.name.strip():
            self.fail("name", "must not be empty")
        self._check_course()
        self._check_faults()
        self._check_stair_mode()
        self._check_disturbances()

    def _check_stair_mode(self) -> None:
        """The stair mode (Section VII-B) works on top of vision stepping: "on" in a blind run is an error
        ("auto" does nothing there)."""
        if self.perception.mode == "blind" and self.controller.get("stair_mode") == "on":
            self.fail(
                "controller.stair_mode",
                "'on' needs a height map (perception.mode 'vision' or 'auto'), and perception.mode is 'blind'",
            )

    def _check_disturbances(self) -> None:
        for i, item in enumerate(self.disturbance):
            for j, (t_load, _kg) in enumerate(getattr(item, "loads", ())):
                if t_load > self.duration_s:
                    self.fail(
                        f"disturbance[{i}].loads[{j}][0]",
                        f"time {format_number(t_load)} s is after the run's end (duration_s = "
                        f"{format_number(self.duration_s)} s)",
                    )

    def _check_faults(self) -> None:
        for i, fault in enumerate(self.faults):
            if fault.signal == "height_map" and self.perception.mode == "blind":
                self.fail(
                    f"faults[{i}].signal",
                    "'height_map' needs a height map to fail, and perception.mode is 'blind' (use vision or auto)",
                )
            if fault.signal == "foot_forces" and not self.sensors.foot_force_sensors:
                self.fail(
                    f"faults[{i}].signal",
                    "'foot_forces' needs foot force sensors to fail, and sensors.foot_force_sensors is false",
                )

    def _check_course(self) -> None:
        previous: tuple[int, CourseElement] | None = None
        for i, element in enumerate(self.terrain):
            if isinstance(element, Box | Stones | Bricks):
                continue  # boxes stand where they are put; stones and bricks lie on the course, over any element
            if previous is not None:
                j, prev = previous
                if isinstance(prev, Stairs) and prev.turn_deg != 0.0:
                    self.fail(
                        f"terrain[{j}].turn_deg",
                        f"stairs that turn must be the last course element, but terrain[{i}] ({element.TYPE}) follows",
                    )
                if element.x < prev.x:
                    self.fail(
                        f"terrain[{i}].x",
                        f"course elements must have non-decreasing x, got {format_number(element.x)} after "
                        f"terrain[{j}].x = {format_number(prev.x)}",
                    )
                end = element_end_x(prev)
                if element.x < end - 1e-9:
                    self.fail(
                        f"terrain[{i}].x",
                        f"overlaps terrain[{j}] ({prev.TYPE}), which ends at x = {format_number(end)} "
                        f"(must be x >= {format_number(end)})",
                    )
            previous = (i, element)

    @property
    def controller_params(self) -> ControllerParams:
        """The controller's parameters for HyQ: the defaults overridden by the ``controller`` table (another
        robot's are its scaled defaults overridden so: :func:`quadcrawl.robot.gait.controller_params`)."""
        return ControllerParams.from_table(self.controller, error=scenario_error(self.source))


def parse_scenario(data: Mapping[str, Any], source: str) -> Scenario:
    """Validate a scenario table (as read by ``tomllib``) and return the :class:`Scenario`.

    ``source`` names the file or built-in scenario in error messages. Raises ``ScenarioError``; the input is
    not changed.
    """
    return from_table(Scenario, data, "", error=scenario_error(source), extra={"source": source})


def scenario_to_dict(scenario: Scenario) -> dict[str, Any]:
    """Return the scenario as a plain table (defaults filled in) that :func:`parse_scenario` accepts."""
    return to_dict(scenario, drop_none=True)
