"""Scenario files: the strictly validated schema of DESIGN.md's "Scenario TOML" section.

A scenario says which robot runs for how long, where it starts, what success means, what the user commands,
what the robot perceives, how the controller is tuned, which terrain it crosses and which disturbances act
on it. :func:`load_scenario` reads a built-in name or a TOML path; :func:`parse_scenario` validates a table
already read; :func:`apply_overrides` applies the command line's ``--seed``, ``--duration``, ``--perception``
and ``--set key=value`` options and re-validates the whole scenario.

Every problem raises :class:`~quadcrawl.errors.ScenarioError` with one line that names the source, the field
path and what is wrong, e.g.::

    scenario 'foo.toml': terrain[2].diameter: range [0.12, 0.04] is upside down (must be [min, max] ...)

Units are SI throughout: metres, seconds, newtons, kilograms; angles in degrees where the key ends in
``_deg``, rates in rad/s.
"""

from __future__ import annotations

import math
import tomllib
import types
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, fields
from importlib import resources
from pathlib import Path
from typing import Any, ClassVar, NoReturn

from quadcrawl.config import canonical_key, canonical_table
from quadcrawl.errors import ScenarioError
from quadcrawl.schema import describe_value as _type_name

__all__ = [
    "DEFAULT_FRICTION",
    "Box",
    "Bricks",
    "Cart",
    "Command",
    "CourseElement",
    "Disturbance",
    "Goal",
    "Perception",
    "PERCEPTION_MODES",
    "Pulley",
    "Push",
    "Ramp",
    "RandomSteps",
    "Scenario",
    "SensorNoise",
    "Start",
    "Stairs",
    "Step",
    "Stones",
    "TerrainElement",
    "Wrench",
    "apply_overrides",
    "builtin_scenarios",
    "course_elements",
    "element_end_x",
    "load_scenario",
    "parse_scenario",
    "scenario_to_dict",
]

DEFAULT_FRICTION = 0.8  # sliding friction coefficient of the world where an element gives none [-]
PERCEPTION_MODES = ("blind", "vision", "auto")
ROBOTS = ("hyq",)
_MAX_RAMP_ANGLE_DEG = 60.0  # |angle_deg| must stay strictly below this [deg]
_MAX_TURN_DEG = 180.0  # |turn_deg| of a stair flight may not exceed this [deg]
_SCENARIO_PACKAGE = "quadcrawl"
_SCENARIO_FOLDER = "scenarios"


# --------------------------------------------------------------------------------------------------------
# Schema dataclasses
# --------------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Start:
    """Initial trunk placement: ``position`` (x, y) in world [m], heading ``yaw_deg`` [deg]."""

    position: tuple[float, float] = (0.0, 0.0)
    yaw_deg: float = 0.0


@dataclass(frozen=True)
class Goal:
    """Success: the trunk passes world ``x_m`` [m]; ``None`` means no goal (survive the duration)."""

    x_m: float | None = None


@dataclass(frozen=True)
class Command:
    """The user's set-point: forward and lateral speed [m/s] and yaw rate [rad/s] in the base's heading frame.

    ``schedule`` rows are ``(t [s], vx [m/s], vy [m/s], yaw_rate [rad/s])`` with strictly increasing ``t``;
    the command is piecewise constant: the last row whose ``t <= now`` holds, and before the first row the
    constant ``vx, vy, yaw_rate``.
    """

    vx: float = 0.0
    vy: float = 0.0
    yaw_rate: float = 0.0
    schedule: tuple[tuple[float, float, float, float], ...] = ()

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
class Perception:
    """Which terrain knowledge the controller has, and how the height map degrades.

    ``mode``: "blind" (haptic only), "vision" (height map), "auto"; ``noise_std_m`` white noise on map heights
    [m]; ``drift_m_per_step`` map drift per step [m]; ``offset_m`` constant map offset [m]; ``dropout``
    fraction of cells lost [0, 1]; ``latency_s`` delay of the map [s].
    """

    mode: str = "blind"
    noise_std_m: float = 0.0
    drift_m_per_step: float = 0.0
    offset_m: float = 0.0
    dropout: float = 0.0
    latency_s: float = 0.0


@dataclass(frozen=True)
class SensorNoise:
    """Noise and bias on the readings the controller gets (the ``sensors`` table, an extension of DESIGN.md).

    Standard deviations of white noise: base position [m], base velocity [m/s], base orientation [rad], gyro
    [rad/s], joint position [rad], joint velocity [rad/s], joint torque [N m]; constant biases (3,) on base
    position [m], base velocity [m/s], gyro [rad/s]; ``foot_force_sensors``: whether foot contact sensors
    exist; ``shin_contact_sensors``: whether shin contact sensors report where a shin touches (on by default:
    Section V-D needs the contact location "with a dedicated sensor or an estimation algorithm"; we model
    the sensor).
    """

    base_pos_noise_std_m: float = 0.0
    base_vel_noise_std_mps: float = 0.0
    base_ori_noise_std_rad: float = 0.0
    gyro_noise_std_radps: float = 0.0
    joint_pos_noise_std_rad: float = 0.0
    joint_vel_noise_std_radps: float = 0.0
    joint_torque_noise_std_nm: float = 0.0
    base_pos_bias_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    base_vel_bias_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gyro_bias_radps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    foot_force_sensors: bool = False
    shin_contact_sensors: bool = True


@dataclass(frozen=True)
class Ramp:
    """A slope starting at ``x`` [m], ``length`` [m] horizontal, ``width`` [m], rising ``angle_deg`` [deg]."""

    TYPE: ClassVar[str] = "ramp"
    x: float
    length: float
    angle_deg: float
    width: float = 20.0
    friction: float | None = None


@dataclass(frozen=True)
class Step:
    """A vertical step of ``height`` [m] at ``x`` [m] (negative steps down); zero length along the course."""

    TYPE: ClassVar[str] = "step"
    x: float
    height: float
    friction: float | None = None


@dataclass(frozen=True)
class Stones:
    """``count`` spheres of diameter uniform in ``diameter`` [m] over [x, x+length] x [-width/2, width/2]."""

    TYPE: ClassVar[str] = "stones"
    x: float
    length: float
    width: float
    count: int
    diameter: tuple[float, float]
    movable: bool = False
    friction: float | None = None


@dataclass(frozen=True)
class Bricks:
    """``count`` boxes of full extents ``size`` [m], random yaw, over [x, x+length] x [-width/2, width/2]."""

    TYPE: ClassVar[str] = "bricks"
    x: float
    length: float
    width: float
    count: int
    movable: bool = False
    friction: float | None = None
    size: tuple[float, float, float] = (0.20, 0.10, 0.06)


@dataclass(frozen=True)
class Box:
    """A static box (e.g. a pallet) of full extents ``size`` [m] centred at ``position`` (x, y) [m], on the
    ground there, yawed by ``yaw_deg`` [deg]. Not part of the course."""

    TYPE: ClassVar[str] = "box"
    position: tuple[float, float]
    size: tuple[float, float, float]
    yaw_deg: float = 0.0
    friction: float | None = None


@dataclass(frozen=True)
class Stairs:
    """``count`` steps of ``rise`` [m] and ``tread`` [m] from ``x`` [m], going ``direction`` "up" or "down".

    With ``turn_deg`` != 0 [deg] the flight's centre line is an arc turning that much in total (then it must
    be the last course element); ``width`` [m] is the flight's width.
    """

    TYPE: ClassVar[str] = "stairs"
    x: float
    rise: float
    tread: float
    count: int
    direction: str = "up"
    turn_deg: float = 0.0
    width: float = 1.5
    friction: float | None = None


@dataclass(frozen=True)
class Wrench:
    """A constant ``force`` [N] at ``point_in_base`` [m] and ``torque`` [N m], both in the world frame."""

    TYPE: ClassVar[str] = "wrench"
    point_in_base: tuple[float, float, float] = (0.0, 0.0, 0.0)
    force: tuple[float, float, float] = (0.0, 0.0, 0.0)
    torque: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class RandomSteps:
    """A piecewise-constant force along world ``direction``: each level has a magnitude uniform in
    ``magnitude_n`` [N] and is held for a time uniform in ``hold_s`` [s]; plus white noise of
    ``noise_std_n`` [N] along the direction. Applied at ``point_in_base`` [m]."""

    TYPE: ClassVar[str] = "random_steps"
    magnitude_n: tuple[float, float]
    hold_s: tuple[float, float]
    point_in_base: tuple[float, float, float] = (0.0, 0.0, 0.0)
    noise_std_n: float = 0.0
    direction: tuple[float, float, float] = (-1.0, 0.0, 0.0)


@dataclass(frozen=True)
class Push:
    """A ``force`` [N, world] at ``point_in_base`` [m] active for t in [``t``, ``t`` + ``duration_s``) [s]."""

    TYPE: ClassVar[str] = "push"
    t: float
    duration_s: float
    force: tuple[float, float, float]
    point_in_base: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Cart:
    """A cart of ``mass_kg`` [kg] pulled on a rope of ``rope_length_m`` [m] tied at ``attach_in_base`` [m]."""

    TYPE: ClassVar[str] = "cart"
    mass_kg: float
    attach_in_base: tuple[float, float, float] = (-0.6, 0.0, 0.08)
    rope_length_m: float = 1.0


@dataclass(frozen=True)
class Pulley:
    """A mass of ``mass_kg`` [kg] hanging from a rope over a pulley, tied at ``attach_in_base`` [m]."""

    TYPE: ClassVar[str] = "pulley"
    mass_kg: float
    attach_in_base: tuple[float, float, float] = (-0.6, 0.0, 0.08)


TerrainElement = Ramp | Step | Stones | Bricks | Box | Stairs
CourseElement = Ramp | Step | Stones | Bricks | Stairs
Disturbance = Wrench | RandomSteps | Push | Cart | Pulley


@dataclass(frozen=True)
class Scenario:
    """A validated scenario. ``controller`` is the raw, read-only ``controller`` table (validated by the
    controller's configuration); ``source`` is the file or built-in name it came from (for messages)."""

    name: str
    duration_s: float
    robot: str
    seed: int
    start: Start
    goal: Goal
    command: Command
    perception: Perception
    controller: Mapping[str, Any]
    sensors: SensorNoise
    terrain: tuple[TerrainElement, ...]
    disturbance: tuple[Disturbance, ...]
    source: str
    description: str = field(default="")


def element_end_x(element: CourseElement) -> float:
    """Return the x [m] where a course element ends (its start ``x`` plus its length along the course)."""
    if isinstance(element, Step):
        return element.x
    if isinstance(element, Stairs):
        return element.x + element.count * element.tread
    return element.x + element.length


def course_elements(terrain: Sequence[TerrainElement]) -> tuple[CourseElement, ...]:
    """Return the elements that form the course along +x (all but those with a ``position``), in order."""
    return tuple(e for e in terrain if not isinstance(e, Box))


# --------------------------------------------------------------------------------------------------------
# Validation helpers
# --------------------------------------------------------------------------------------------------------
_REQUIRED = object()


def _fmt(value: float) -> str:
    return f"{value:g}"


class _Table:
    """Reads one TOML table: rejects unknown keys and checks each value's type and range on access."""

    def __init__(self, source: str, path: str, data: Any, allowed: Sequence[str]) -> None:
        self.source = source
        self.path = path
        if not isinstance(data, dict):
            self.fail_at(path, f"must be a table, got {_type_name(data)}")
        self.data: dict[str, Any] = data
        unknown = [key for key in data if key not in allowed]
        if unknown:
            self.fail_at(self.sub(unknown[0]), f"unknown key (allowed: {', '.join(allowed)})")

    def sub(self, key: str) -> str:
        return f"{self.path}.{key}" if self.path else key

    def fail_at(self, path: str, problem: str) -> NoReturn:
        raise ScenarioError(f"scenario {self.source!r}: {path or '(top level)'}: {problem}")

    def get(self, key: str, default: Any) -> Any:
        if key in self.data:
            return self.data[key]
        if default is _REQUIRED:
            self.fail_at(self.sub(key), "required key is missing")
        return default

    def _as_number(self, path: str, value: Any) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            self.fail_at(path, f"must be a number, got {_type_name(value)}")
        if not math.isfinite(value):
            self.fail_at(path, f"must be a finite number, got {value!r}")
        return float(value)

    def _check_bounds(
        self,
        path: str,
        value: float,
        gt: float | None,
        ge: float | None,
        lt: float | None,
        le: float | None,
    ) -> None:
        if gt is not None and not value > gt:
            self.fail_at(path, f"must be > {_fmt(gt)}, got {_fmt(value)}")
        if ge is not None and not value >= ge:
            self.fail_at(path, f"must be >= {_fmt(ge)}, got {_fmt(value)}")
        if lt is not None and not value < lt:
            self.fail_at(path, f"must be < {_fmt(lt)}, got {_fmt(value)}")
        if le is not None and not value <= le:
            self.fail_at(path, f"must be <= {_fmt(le)}, got {_fmt(value)}")

    def number(
        self,
        key: str,
        default: Any = _REQUIRED,
        *,
        gt: float | None = None,
        ge: float | None = None,
        lt: float | None = None,
        le: float | None = None,
    ) -> Any:
        value = self.get(key, default)
        if value is None and default is None and key not in self.data:
            return None
        number = self._as_number(self.sub(key), value)
        self._check_bounds(self.sub(key), number, gt, ge, lt, le)
        return number

    def integer(self, key: str, default: Any = _REQUIRED, *, ge: int | None = None) -> int:
        value = self.get(key, default)
        if isinstance(value, bool) or not isinstance(value, int):
            self.fail_at(self.sub(key), f"must be an integer, got {_type_name(value)}")
        if ge is not None and value < ge:
            self.fail_at(self.sub(key), f"must be >= {ge}, got {value}")
        return int(value)

    def string(self, key: str, default: Any = _REQUIRED, *, choices: Sequence[str] | None = None) -> str:
        value = self.get(key, default)
        if not isinstance(value, str):
            self.fail_at(self.sub(key), f"must be a string, got {_type_name(value)}")
        if choices is not None and value not in choices:
            allowed = ", ".join(repr(c) for c in choices)
            self.fail_at(self.sub(key), f"unknown value {value!r} (allowed: {allowed})")
        return value

    def boolean(self, key: str, default: Any = _REQUIRED) -> bool:
        value = self.get(key, default)
        if not isinstance(value, bool):
            self.fail_at(self.sub(key), f"must be true or false, got {_type_name(value)}")
        return value

    def vector(self, key: str, n: int, default: Any = _REQUIRED) -> tuple[float, ...]:
        value = self.get(key, default)
        path = self.sub(key)
        if not isinstance(value, list | tuple) or len(value) != n:
            got = f"{len(value)} elements" if isinstance(value, list | tuple) else _type_name(value)
            self.fail_at(path, f"must be an array of {n} numbers, got {got}")
        return tuple(self._as_number(f"{path}[{i}]", v) for i, v in enumerate(value))

    def positive_vector(self, key: str, n: int, default: Any = _REQUIRED) -> tuple[float, ...]:
        vec = self.vector(key, n, default)
        for i, v in enumerate(vec):
            if not v > 0.0:
                self.fail_at(f"{self.sub(key)}[{i}]", f"must be > 0, got {_fmt(v)}")
        return vec

    def range2(self, key: str, default: Any = _REQUIRED, *, allow_zero_min: bool = False) -> tuple[float, float]:
        lo, hi = self.vector(key, 2, default)
        low_ok = lo >= 0.0 if allow_zero_min else lo > 0.0
        rule = "0 <= min <= max" if allow_zero_min else "0 < min <= max"
        if hi < lo:
            self.fail_at(
                self.sub(key),
                f"range [{_fmt(lo)}, {_fmt(hi)}] is upside down (must be [min, max] with {rule})",
            )
        if not low_ok:
            self.fail_at(self.sub(key), f"range [{_fmt(lo)}, {_fmt(hi)}] must be [min, max] with {rule}")
        return (lo, hi)


def _allowed(cls: type) -> tuple[str, ...]:
    return ("type", *(f.name for f in fields(cls)))


def _friction(t: _Table) -> float | None:
    return t.number("friction", None, gt=0.0)


def _parse_ramp(t: _Table) -> Ramp:
    return Ramp(
        x=t.number("x"),
        length=t.number("length", gt=0.0),
        angle_deg=t.number("angle_deg", gt=-_MAX_RAMP_ANGLE_DEG, lt=_MAX_RAMP_ANGLE_DEG),
        width=t.number("width", 20.0, gt=0.0),
        friction=_friction(t),
    )


def _parse_step(t: _Table) -> Step:
    return Step(x=t.number("x"), height=t.number("height"), friction=_friction(t))


def _parse_stones(t: _Table) -> Stones:
    return Stones(
        x=t.number("x"),
        length=t.number("length", gt=0.0),
        width=t.number("width", gt=0.0),
        count=t.integer("count", ge=0),
        diameter=t.range2("diameter"),
        movable=t.boolean("movable", False),
        friction=_friction(t),
    )


def _parse_bricks(t: _Table) -> Bricks:
    return Bricks(
        x=t.number("x"),
        length=t.number("length", gt=0.0),
        width=t.number("width", gt=0.0),
        count=t.integer("count", ge=0),
        movable=t.boolean("movable", False),
        friction=_friction(t),
        size=t.positive_vector("size", 3, [0.20, 0.10, 0.06]),
    )


def _parse_box(t: _Table) -> Box:
    return Box(
        position=t.vector("position", 2),
        size=t.positive_vector("size", 3),
        yaw_deg=t.number("yaw_deg", 0.0),
        friction=_friction(t),
    )


def _parse_stairs(t: _Table) -> Stairs:
    return Stairs(
        x=t.number("x"),
        rise=t.number("rise", gt=0.0),
        tread=t.number("tread", gt=0.0),
        count=t.integer("count", ge=1),
        direction=t.string("direction", "up", choices=("up", "down")),
        turn_deg=t.number("turn_deg", 0.0, ge=-_MAX_TURN_DEG, le=_MAX_TURN_DEG),
        width=t.number("width", 1.5, gt=0.0),
        friction=_friction(t),
    )


def _parse_wrench(t: _Table) -> Wrench:
    zero = [0.0, 0.0, 0.0]
    return Wrench(
        point_in_base=t.vector("point_in_base", 3, zero),
        force=t.vector("force", 3, zero),
        torque=t.vector("torque", 3, zero),
    )


def _parse_random_steps(t: _Table) -> RandomSteps:
    direction = t.vector("direction", 3, [-1.0, 0.0, 0.0])
    if math.hypot(*direction) < 1e-9:
        t.fail_at(t.sub("direction"), "must be a non-zero vector")
    return RandomSteps(
        magnitude_n=t.range2("magnitude_n", allow_zero_min=True),
        hold_s=t.range2("hold_s"),
        point_in_base=t.vector("point_in_base", 3, [0.0, 0.0, 0.0]),
        noise_std_n=t.number("noise_std_n", 0.0, ge=0.0),
        direction=direction,
    )


def _parse_push(t: _Table) -> Push:
    return Push(
        t=t.number("t", ge=0.0),
        duration_s=t.number("duration_s", gt=0.0),
        force=t.vector("force", 3),
        point_in_base=t.vector("point_in_base", 3, [0.0, 0.0, 0.0]),
    )


def _parse_cart(t: _Table) -> Cart:
    return Cart(
        mass_kg=t.number("mass_kg", gt=0.0),
        attach_in_base=t.vector("attach_in_base", 3, [-0.6, 0.0, 0.08]),
        rope_length_m=t.number("rope_length_m", 1.0, gt=0.0),
    )


def _parse_pulley(t: _Table) -> Pulley:
    return Pulley(
        mass_kg=t.number("mass_kg", gt=0.0),
        attach_in_base=t.vector("attach_in_base", 3, [-0.6, 0.0, 0.08]),
    )


_TERRAIN_TYPES: dict[str, tuple[type, Callable[[_Table], Any]]] = {
    "ramp": (Ramp, _parse_ramp),
    "step": (Step, _parse_step),
    "stones": (Stones, _parse_stones),
    "bricks": (Bricks, _parse_bricks),
    "box": (Box, _parse_box),
    "stairs": (Stairs, _parse_stairs),
}
_DISTURBANCE_TYPES: dict[str, tuple[type, Callable[[_Table], Any]]] = {
    "wrench": (Wrench, _parse_wrench),
    "random_steps": (RandomSteps, _parse_random_steps),
    "push": (Push, _parse_push),
    "cart": (Cart, _parse_cart),
    "pulley": (Pulley, _parse_pulley),
}


def _parse_list(
    source: str, key: str, value: Any, kinds: dict[str, tuple[type, Callable[[_Table], Any]]]
) -> tuple[Any, ...]:
    def fail(path: str, problem: str) -> NoReturn:
        raise ScenarioError(f"scenario {source!r}: {path}: {problem}")

    if not isinstance(value, list):
        fail(key, f"must be an array of tables, got {_type_name(value)}")
    items = []
    for i, raw in enumerate(value):
        path = f"{key}[{i}]"
        if not isinstance(raw, dict):
            fail(path, f"must be a table, got {_type_name(raw)}")
        if "type" not in raw:
            fail(f"{path}.type", f"required key is missing (one of: {', '.join(kinds)})")
        kind = raw["type"]
        if not isinstance(kind, str) or kind not in kinds:
            shown = repr(kind) if isinstance(kind, str) else _type_name(kind)
            fail(f"{path}.type", f"unknown type {shown} (allowed: {', '.join(kinds)})")
        cls, parse = kinds[kind]
        items.append(parse(_Table(source, path, raw, _allowed(cls))))
    return tuple(items)


def _check_course(source: str, terrain: tuple[TerrainElement, ...]) -> None:
    previous: tuple[int, CourseElement] | None = None
    for i, element in enumerate(terrain):
        if isinstance(element, Box | Stones | Bricks):
            continue  # boxes stand where they are put; stones and bricks lie on the course, over any element
        if previous is not None:
            j, prev = previous
            where = f"scenario {source!r}: terrain[{i}].x"
            if isinstance(prev, Stairs) and prev.turn_deg != 0.0:
                raise ScenarioError(
                    f"scenario {source!r}: terrain[{j}].turn_deg: stairs that turn must be the last course "
                    f"element, but terrain[{i}] ({element.TYPE}) follows"
                )
            if element.x < prev.x:
                raise ScenarioError(
                    f"{where}: course elements must have non-decreasing x, got {_fmt(element.x)} after "
                    f"terrain[{j}].x = {_fmt(prev.x)}"
                )
            end = element_end_x(prev)
            if element.x < end - 1e-9:
                raise ScenarioError(
                    f"{where}: overlaps terrain[{j}] ({prev.TYPE}), which ends at x = {_fmt(end)} "
                    f"(must be x >= {_fmt(end)})"
                )
        previous = (i, element)


def _freeze(value: Any) -> Any:
    if isinstance(value, dict):
        return types.MappingProxyType({k: _freeze(v) for k, v in value.items()})
    if isinstance(value, list):
        return [_freeze(v) for v in value]
    return value


_TOP_KEYS = (
    "name",
    "description",
    "duration_s",
    "robot",
    "seed",
    "start",
    "goal",
    "command",
    "perception",
    "controller",
    "sensors",
    "terrain",
    "disturbance",
)


def parse_scenario(data: Mapping[str, Any], source: str) -> Scenario:
    """Validate a scenario table (as read by ``tomllib``) and return the :class:`Scenario`.

    ``source`` names the file or built-in scenario in error messages. Raises ``ScenarioError``.
    """
    top = _Table(source, "", dict(data) if isinstance(data, Mapping) else data, _TOP_KEYS)

    name = top.string("name")
    if not name.strip():
        top.fail_at("name", "must not be empty")
    description = top.string("description", "")
    duration_s = top.number("duration_s", gt=0.0)
    robot = top.string("robot", "hyq", choices=ROBOTS)
    seed = top.integer("seed", 0, ge=0)

    s = _Table(source, "start", top.get("start", {}), ("position", "yaw_deg"))
    start = Start(position=s.vector("position", 2, [0.0, 0.0]), yaw_deg=s.number("yaw_deg", 0.0))

    g = _Table(source, "goal", top.get("goal", {}), ("x_m",))
    goal = Goal(x_m=g.number("x_m", None))

    c = _Table(source, "command", top.get("command", {}), ("vx", "vy", "yaw_rate", "schedule"))
    schedule_raw = c.get("schedule", [])
    if not isinstance(schedule_raw, list):
        c.fail_at(
            "command.schedule",
            f"must be an array of [t, vx, vy, yaw_rate] rows, got {_type_name(schedule_raw)}",
        )
    rows: list[tuple[float, float, float, float]] = []
    for i, row in enumerate(schedule_raw):
        path = f"command.schedule[{i}]"
        if not isinstance(row, list) or len(row) != 4:
            got = f"{len(row)} elements" if isinstance(row, list) else _type_name(row)
            c.fail_at(path, f"must be a row of 4 numbers [t, vx, vy, yaw_rate], got {got}")
        t_row, vx_row, vy_row, wz_row = (c._as_number(f"{path}[{k}]", v) for k, v in enumerate(row))
        if t_row < 0.0:
            c.fail_at(f"{path}[0]", f"time must be >= 0, got {_fmt(t_row)}")
        if rows and t_row <= rows[-1][0]:
            c.fail_at(f"{path}[0]", f"times must be increasing, got {_fmt(t_row)} after {_fmt(rows[-1][0])}")
        rows.append((t_row, vx_row, vy_row, wz_row))
    command = Command(
        vx=c.number("vx", 0.0),
        vy=c.number("vy", 0.0),
        yaw_rate=c.number("yaw_rate", 0.0),
        schedule=tuple(rows),
    )

    p = _Table(source, "perception", top.get("perception", {}), tuple(f.name for f in fields(Perception)))
    perception = Perception(
        mode=p.string("mode", "blind", choices=PERCEPTION_MODES),
        noise_std_m=p.number("noise_std_m", 0.0, ge=0.0),
        drift_m_per_step=p.number("drift_m_per_step", 0.0),
        offset_m=p.number("offset_m", 0.0),
        dropout=p.number("dropout", 0.0, ge=0.0, le=1.0),
        latency_s=p.number("latency_s", 0.0, ge=0.0),
    )

    controller_raw = top.get("controller", {})
    if not isinstance(controller_raw, dict):
        top.fail_at("controller", f"must be a table, got {_type_name(controller_raw)}")
    controller = _freeze(controller_raw)

    n = _Table(source, "sensors", top.get("sensors", {}), tuple(f.name for f in fields(SensorNoise)))
    sensor_values: dict[str, Any] = {}
    for f in fields(SensorNoise):
        if f.name in ("foot_force_sensors", "shin_contact_sensors"):
            sensor_values[f.name] = n.boolean(f.name, f.default)
        elif f.name.endswith("_std_m") or "_noise_std_" in f.name:
            sensor_values[f.name] = n.number(f.name, 0.0, ge=0.0)
        else:
            sensor_values[f.name] = n.vector(f.name, 3, [0.0, 0.0, 0.0])
    sensors = SensorNoise(**sensor_values)

    terrain = _parse_list(source, "terrain", top.get("terrain", []), _TERRAIN_TYPES)
    _check_course(source, terrain)
    disturbance = _parse_list(source, "disturbance", top.get("disturbance", []), _DISTURBANCE_TYPES)

    return Scenario(
        name=name,
        duration_s=duration_s,
        robot=robot,
        seed=seed,
        start=start,
        goal=goal,
        command=command,
        perception=perception,
        controller=controller,
        sensors=sensors,
        terrain=terrain,
        disturbance=disturbance,
        source=source,
        description=description,
    )


# --------------------------------------------------------------------------------------------------------
# Loading, listing, overrides
# --------------------------------------------------------------------------------------------------------
def _scenario_dir() -> Any:
    return resources.files(_SCENARIO_PACKAGE).joinpath(_SCENARIO_FOLDER)


def _builtin_files() -> dict[str, Any]:
    folder = _scenario_dir()
    found = {}
    for entry in folder.iterdir():
        if entry.name.endswith(".toml") and entry.is_file():
            found[entry.name[: -len(".toml")]] = entry
    return dict(sorted(found.items()))


def _parse_toml(text: str, source: str) -> dict[str, Any]:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"scenario {source!r}: malformed TOML: {exc}") from None


def builtin_scenarios() -> dict[str, str]:
    """Return the built-in scenarios: name -> one-line description (its ``description`` key)."""
    out = {}
    for name, entry in _builtin_files().items():
        data = _parse_toml(entry.read_text(encoding="utf-8"), name)
        description = data.get("description", "")
        out[name] = description.strip().splitlines()[0] if isinstance(description, str) and description else ""
    return out


def load_scenario(name_or_path: str) -> Scenario:
    """Load a built-in scenario by name, or a scenario TOML file by path. Raises ``ScenarioError``."""
    looks_like_path = name_or_path.endswith(".toml") or "/" in name_or_path or "\\" in name_or_path
    path = Path(name_or_path)
    if looks_like_path or path.is_file():
        if not path.is_file():
            what = "is not a file" if path.exists() else "file not found"
            raise ScenarioError(f"scenario {name_or_path!r}: {what}")
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise ScenarioError(f"scenario {name_or_path!r}: cannot read the file: {exc}") from None
        return parse_scenario(_parse_toml(text, name_or_path), name_or_path)
    builtins = _builtin_files()
    if name_or_path not in builtins:
        raise ScenarioError(
            f"scenario {name_or_path!r}: no built-in scenario of that name and no such file "
            f"(built-in: {', '.join(builtins) or 'none'})"
        )
    text = builtins[name_or_path].read_text(encoding="utf-8")
    return parse_scenario(_parse_toml(text, name_or_path), name_or_path)


def _to_plain(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {k: _to_plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_to_plain(v) for v in value]
    return value


def _dataclass_to_dict(obj: Any, with_type: bool = False) -> dict[str, Any]:
    out: dict[str, Any] = {"type": obj.TYPE} if with_type else {}
    for f in fields(obj):
        value = getattr(obj, f.name)
        if value is None:
            continue
        out[f.name] = _to_plain(value)
    return out


def scenario_to_dict(scenario: Scenario) -> dict[str, Any]:
    """Return the scenario as a plain table (defaults filled in) that :func:`parse_scenario` accepts."""
    data: dict[str, Any] = {
        "name": scenario.name,
        "duration_s": scenario.duration_s,
        "robot": scenario.robot,
        "seed": scenario.seed,
        "start": _dataclass_to_dict(scenario.start),
        "goal": _dataclass_to_dict(scenario.goal),
        "command": _dataclass_to_dict(scenario.command),
        "perception": _dataclass_to_dict(scenario.perception),
        "controller": _to_plain(scenario.controller),
        "sensors": _dataclass_to_dict(scenario.sensors),
        "terrain": [_dataclass_to_dict(e, with_type=True) for e in scenario.terrain],
        "disturbance": [_dataclass_to_dict(d, with_type=True) for d in scenario.disturbance],
    }
    if scenario.description:
        data["description"] = scenario.description
    return data


def _parse_value(text: str) -> Any:
    """Parse ``text`` as a TOML value; a bare word that is no TOML value is taken as a string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text.strip()


def _split_key(key: str) -> list[str | int]:
    """Split ``a.b[2].c`` or ``a.b.2.c`` into ``["a", "b", 2, "c"]``."""
    parts: list[str | int] = []
    for piece in key.replace("[", ".").replace("]", "").split("."):
        if piece == "":
            raise ValueError("empty key part")
        parts.append(int(piece) if piece.isdigit() else piece)
    return parts


def _set_path(data: dict[str, Any], parts: list[str | int], value: Any) -> None:
    node: Any = data
    for depth, part in enumerate(parts[:-1]):
        shown = ".".join(str(p) for p in parts[: depth + 1])
        if isinstance(part, int):
            if not isinstance(node, list) or not 0 <= part < len(node):
                size = len(node) if isinstance(node, list) else 0
                raise ValueError(f"{shown}: no element {part} (there are {size})")
            node = node[part]
        else:
            if not isinstance(node, dict):
                raise ValueError(f"{shown}: the parent is not a table")
            if part not in node:
                node[part] = {}
            node = node[part]
            if not isinstance(node, dict | list):
                raise ValueError(f"{shown}: is a value, not a table")
    last = parts[-1]
    if isinstance(last, int):
        if not isinstance(node, list) or not 0 <= last < len(node):
            raise ValueError(f"no element {last} to set")
        node[last] = value
    else:
        if not isinstance(node, dict):
            raise ValueError("the parent is not a table")
        node[last] = value


def apply_overrides(
    scenario: Scenario,
    *,
    seed: int | None = None,
    duration_s: float | None = None,
    perception_mode: str | None = None,
    sets: Sequence[str] = (),
) -> Scenario:
    """Return ``scenario`` with the command line's overrides applied, re-validated as a whole.

    ``seed``, ``duration_s`` [s] and ``perception_mode`` replace those fields; each ``sets`` item is
    ``key=value`` with a dotted key (``command.vx=0.2``, ``controller.kp_joint=300``,
    ``terrain.0.friction=0.5`` or ``terrain[0].friction=0.5``) and a TOML value
    (bare words are strings). Raises ``ScenarioError``.
    """
    data = scenario_to_dict(scenario)
    data["controller"] = canonical_table(
        data["controller"], error=lambda message: ScenarioError(f"scenario {scenario.source!r}: {message}")
    )
    if seed is not None:
        data["seed"] = seed
    if duration_s is not None:
        data["duration_s"] = duration_s
    if perception_mode is not None:
        data["perception"]["mode"] = perception_mode
    for item in sets:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ScenarioError(f"scenario {scenario.source!r}: --set {item!r}: must be key=value")
        try:
            parts = _split_key(key)
            value = _parse_value(text)
            if len(parts) == 2 and parts[0] == "controller" and isinstance(parts[1], str):
                parts = ["controller", *canonical_key(parts[1:], value)]  # an old flat key's nested place
            _set_path(data, parts, value)
        except ValueError as exc:
            raise ScenarioError(f"scenario {scenario.source!r}: --set {item!r}: {exc}") from None
    return parse_scenario(data, scenario.source)
