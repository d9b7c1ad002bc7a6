"""The elements of a scenario's ``terrain``, ``disturbance`` and ``faults`` arrays: one schema class per ``type``.

Positions and lengths in metres, angles in degrees (keys ending in ``_deg``), forces in newtons, masses in
kilograms, times in seconds; vectors ``*_in_base`` in the base frame, forces and torques in the world frame.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

from quadcrawl.errors import ScenarioError
from quadcrawl.estimation.sensor_check import SIGNALS as READING_SIGNALS
from quadcrawl.schema import Schema, format_number, param

__all__ = [
    "DEFAULT_FRICTION",
    "Box",
    "Bricks",
    "Cart",
    "CourseElement",
    "Disturbance",
    "FAULT_SIGNALS",
    "FreezeFault",
    "NanFault",
    "Pulley",
    "Push",
    "Ramp",
    "RandomSteps",
    "SensorFault",
    "Stairs",
    "Step",
    "Stones",
    "TerrainElement",
    "Wrench",
    "course_elements",
    "element_end_x",
    "element_rise",
]

DEFAULT_FRICTION = 0.8  # sliding friction coefficient of the world where an element gives none [-]
MAX_RAMP_ANGLE_DEG = 60.0  # |angle_deg| must stay strictly below this [deg]
MAX_TURN_DEG = 180.0  # |turn_deg| of a stair flight may not exceed this [deg]
ZERO3 = (0.0, 0.0, 0.0)
ROPE_ATTACH_IN_BASE = (-0.6, 0.0, 0.08)  # [m] behind and above the base origin, where HyQ's rope is tied


# Field declarations several element types share.
def _x() -> Any:
    return param(unit="m", doc="where it starts along the course (world x)")


def _friction() -> Any:
    return param(None, gt=0.0, doc=f"sliding friction coefficient; unset: the world's {DEFAULT_FRICTION:g}")


def _point_in_base(default: tuple[float, float, float] = ZERO3) -> Any:
    return param(default, unit="m", doc="where it acts, in the base frame")


class _Element(Schema, error=ScenarioError):
    """A terrain or disturbance element (``TYPE`` is its ``type`` key)."""

    TYPE: ClassVar[str]


# --------------------------------------------------------------------------------------------------------
# Terrain
# --------------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Ramp(_Element):
    """A slope of constant inclination."""

    TYPE: ClassVar[str] = "ramp"
    x: float = _x()
    length: float = param(unit="m", gt=0.0, doc="horizontal extent along x")
    angle_deg: float = param(
        unit="deg", gt=-MAX_RAMP_ANGLE_DEG, lt=MAX_RAMP_ANGLE_DEG, doc="inclination, positive rising along +x"
    )
    width: float = param(20.0, unit="m", gt=0.0, doc="extent along y, centred on y = 0")
    friction: float | None = _friction()


@dataclass(frozen=True)
class Step(_Element):
    """A vertical step; zero length along the course."""

    TYPE: ClassVar[str] = "step"
    x: float = _x()
    height: float = param(unit="m", doc="rise of the ground; negative steps down")
    friction: float | None = _friction()


@dataclass(frozen=True)
class _Scattered(_Element):
    """Objects scattered at random over [x, x + length] x [-width/2, width/2], on the course's ground."""

    x: float = _x()
    length: float = param(unit="m", gt=0.0, doc="extent along x")
    width: float = param(unit="m", gt=0.0, doc="extent along y, centred on y = 0")
    count: int = param(ge=0, doc="how many, placed at random from the scenario's seed")
    movable: bool = param(False, doc="free bodies that roll and slide (else fixed)")
    friction: float | None = _friction()


@dataclass(frozen=True, kw_only=True)
class Stones(_Scattered):
    """Spheres scattered over [x, x + length] x [-width/2, width/2], on the course's ground."""

    TYPE: ClassVar[str] = "stones"
    diameter: tuple[float, float] = param(unit="m", gt=0.0, ordered=True, doc="diameters drawn uniformly in it")


@dataclass(frozen=True)
class Bricks(_Scattered):
    """Boxes at a random yaw scattered over [x, x + length] x [-width/2, width/2], on the course's ground."""

    TYPE: ClassVar[str] = "bricks"
    size: tuple[float, float, float] = param((0.20, 0.10, 0.06), unit="m", gt=0.0, doc="full extents")


@dataclass(frozen=True)
class Box(_Element):
    """A static box (e.g. a pallet) standing on the ground where it is put; not part of the course."""

    TYPE: ClassVar[str] = "box"
    position: tuple[float, float] = param(unit="m", doc="centre (x, y), world")
    size: tuple[float, float, float] = param(unit="m", gt=0.0, doc="full extents")
    yaw_deg: float = param(0.0, unit="deg", doc="heading about +z")
    friction: float | None = _friction()


@dataclass(frozen=True)
class Stairs(_Element):
    """A flight of steps; with ``turn_deg`` its centre line is an arc (then it must be the last course
    element)."""

    TYPE: ClassVar[str] = "stairs"
    x: float = _x()
    rise: float = param(unit="m", gt=0.0, doc="height of each step")
    tread: float = param(unit="m", gt=0.0, doc="depth of each step")
    count: int = param(ge=1, doc="number of steps")
    direction: str = param("up", choices=("up", "down"), doc="up or down along the course")
    turn_deg: float = param(
        0.0, unit="deg", ge=-MAX_TURN_DEG, le=MAX_TURN_DEG, doc="total turn of the flight (positive: left)"
    )
    width: float = param(1.5, unit="m", gt=0.0, doc="width of the flight")
    friction: float | None = _friction()


TerrainElement = Ramp | Step | Stones | Bricks | Box | Stairs
CourseElement = Ramp | Step | Stones | Bricks | Stairs


def element_end_x(element: CourseElement) -> float:
    """Return the x [m] where a course element ends (its start ``x`` plus its length along the course)."""
    if isinstance(element, Step):
        return element.x
    if isinstance(element, Stairs):
        return element.x + element.count * element.tread
    return element.x + element.length


def element_rise(element: CourseElement) -> float:
    """Return how much [m] a course element changes the ground height from its start to its end (the course
    rule of the scenario format: a ramp by length * tan(angle), a step by its height, stairs by count * rise
    up or down; stones and bricks lie on the ground and change nothing)."""
    if isinstance(element, Ramp):
        return element.length * math.tan(math.radians(element.angle_deg))
    if isinstance(element, Step):
        return element.height
    if isinstance(element, Stairs):
        return (1.0 if element.direction == "up" else -1.0) * element.count * element.rise
    return 0.0


def course_elements(terrain: Sequence[TerrainElement]) -> tuple[CourseElement, ...]:
    """Return the elements that form the course along +x (all but those with a ``position``), in order."""
    return tuple(e for e in terrain if not isinstance(e, Box))


# --------------------------------------------------------------------------------------------------------
# Disturbances
# --------------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Wrench(_Element):
    """A constant force and torque."""

    TYPE: ClassVar[str] = "wrench"
    point_in_base: tuple[float, float, float] = _point_in_base()
    force: tuple[float, float, float] = param(ZERO3, unit="N", doc="force, world frame")
    torque: tuple[float, float, float] = param(ZERO3, unit="N m", doc="torque, world frame")


@dataclass(frozen=True)
class RandomSteps(_Element):
    """A piecewise-constant force along ``direction``, each level held a random time, plus white noise."""

    TYPE: ClassVar[str] = "random_steps"
    magnitude_n: tuple[float, float] = param(unit="N", ge=0.0, ordered=True, doc="each level's magnitude, uniform")
    hold_s: tuple[float, float] = param(unit="s", gt=0.0, ordered=True, doc="each level's duration, uniform")
    point_in_base: tuple[float, float, float] = _point_in_base()
    noise_std_n: float = param(0.0, unit="N", ge=0.0, doc="white noise along the direction")
    direction: tuple[float, float, float] = param((-1.0, 0.0, 0.0), doc="world direction of the force (non-zero)")

    def __post_init__(self) -> None:
        super().__post_init__()
        if math.hypot(*self.direction) < 1e-9:
            self.fail("direction", "must be a non-zero vector")


@dataclass(frozen=True)
class Push(_Element):
    """A force active for t in [t, t + duration_s)."""

    TYPE: ClassVar[str] = "push"
    t: float = param(unit="s", ge=0.0, doc="when it starts")
    duration_s: float = param(unit="s", gt=0.0, doc="how long it lasts")
    force: tuple[float, float, float] = param(unit="N", doc="force, world frame")
    point_in_base: tuple[float, float, float] = _point_in_base()


@dataclass(frozen=True)
class Cart(_Element):
    """A wheeled cart on the course behind the robot, pulled by a rope that only pulls (a MuJoCo body:
    :mod:`quadcrawl.sim.bodies`), with loads dropped into it at given times."""

    TYPE: ClassVar[str] = "cart"
    mass_kg: float = param(unit="kg", gt=0.0, doc="mass of the empty cart")
    loads: tuple[tuple[float, float], ...] = param(
        (), layout="[t, kg]", doc="rows: at time t [s] a load of kg [kg] is dropped into the cart"
    )
    attach_in_base: tuple[float, float, float] = param(
        ROPE_ATTACH_IN_BASE, unit="m", doc="where the rope is tied (inside the trunk's bounding box)"
    )
    rope_length_m: float = param(1.0, unit="m", gt=0.0, doc="length of the rope")

    def __post_init__(self) -> None:
        super().__post_init__()
        for i, (t_load, kg) in enumerate(self.loads):
            if not t_load >= 0.0:
                self.fail(f"loads[{i}][0]", f"time must be >= 0, got {format_number(t_load)}")
            if not kg > 0.0:
                self.fail(f"loads[{i}][1]", f"mass must be > 0, got {format_number(kg)}")


@dataclass(frozen=True)
class Pulley(_Element):
    """A load hanging from a moving pulley, its rope led horizontally back to the robot: up to m g / 2 pulling
    backwards (a MuJoCo body: :mod:`quadcrawl.sim.bodies`)."""

    TYPE: ClassVar[str] = "pulley"
    mass_kg: float = param(unit="kg", gt=0.0, doc="the hanging mass")
    attach_in_base: tuple[float, float, float] = param(
        ROPE_ATTACH_IN_BASE, unit="m", doc="where the rope is tied (inside the trunk's bounding box)"
    )
    slack_m: float = param(0.02, unit="m", ge=0.0, doc="rope slack at the start, before the load lifts")


Disturbance = Wrench | RandomSteps | Push | Cart | Pulley


# --------------------------------------------------------------------------------------------------------
# Sensor faults
# --------------------------------------------------------------------------------------------------------
# The readings a fault may hit: the controller's own signal names (quadcrawl.estimation.sensor_check) and the
# height map (nan: every cell NaN; freeze: the last map repeats, its scan time with it).
FAULT_SIGNALS = (*READING_SIGNALS, "height_map")


@dataclass(frozen=True)
class _Fault(_Element):
    """A sensor fault: one signal's readings are wrong for t in [t, t + duration_s)."""

    signal: str = param(choices=FAULT_SIGNALS, doc="which readings (height_map: needs perception vision or auto)")
    t: float = param(unit="s", ge=0.0, doc="when it starts")
    duration_s: float = param(unit="s", gt=0.0, doc="how long it lasts")


@dataclass(frozen=True)
class NanFault(_Fault):
    """The signal's readings are NaN (a driver that reports garbage) for ``duration_s``."""

    TYPE: ClassVar[str] = "nan"


@dataclass(frozen=True)
class FreezeFault(_Fault):
    """The signal's last reading before ``t`` repeats (a stale driver) for ``duration_s``."""

    TYPE: ClassVar[str] = "freeze"


SensorFault = NanFault | FreezeFault
