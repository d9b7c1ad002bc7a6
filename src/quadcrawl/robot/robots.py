"""The robots quadcrawl drives: the built-in table and a user's own robot.

A robot is its URDF plus the few facts a URDF does not say. Everything else is derived from the URDF
(:mod:`quadcrawl.robot.legs`): the legs (the four chains of three moving joints from the trunk, named LF, RF,
LH, RH by where their hips are), the foot links and their collision spheres, masses, joint and torque limits;
and from those the posture, body height and gait (:mod:`quadcrawl.robot.gait`).

What cannot be derived, per robot, is kept in :data:`BUILTIN_ROBOTS`:

- ``knees``: which way the knees point, ``(front, hind)``, each "forward" or "backward", where the URDF's
  knee limits allow both bends (ANYmal's and HyQ's do; Unitree's limits allow one: derived);
- ``foot_radius`` [m], where the foot has no collision sphere (a mesh foot).

A user's robot is a scenario table (:class:`UserRobot`): ``robot = { urdf = "path", ... }``; a key that is
missing and cannot be derived is an error naming it.
"""

from __future__ import annotations

import functools
import importlib.metadata
from dataclasses import dataclass
from pathlib import Path

from quadcrawl.errors import ConfigError
from quadcrawl.schema import Schema, param

__all__ = [
    "BUILTIN_ROBOTS",
    "KNEE_DIRECTIONS",
    "BuiltinRobot",
    "RobotSpec",
    "UserRobot",
    "builtin_spec",
    "example_robot_data_file",
    "robot_names",
    "robot_spec",
]

KNEE_DIRECTIONS = ("forward", "backward")
_LEGS = ("LF", "RF", "LH", "RH")


@dataclass(frozen=True)
class BuiltinRobot:
    """A row of the built-in table: the URDF inside example-robot-data and what it does not say."""

    urdf: str  # path inside the installed example-robot-data distribution (its ending)
    knees: tuple[str, str] | None = None  # (front, hind) where the knee limits allow both bends
    foot_radius: float | None = None  # [m] where the feet have no collision sphere


# The 3-DoF-leg quadrupeds of example-robot-data. HyQ: front knees backward, hind knees forward (its
# standing posture, the paper's); ANYmal C likewise (its SRDF's "standing": LF_KFE -1, LH_KFE +1).
BUILTIN_ROBOTS: dict[str, BuiltinRobot] = {
    "hyq": BuiltinRobot("hyq_description/robots/hyq_no_sensors.urdf", knees=("backward", "forward")),
    "anymal_c": BuiltinRobot("anymal_c_simple_description/urdf/anymal.urdf", knees=("backward", "forward")),
    "a1": BuiltinRobot("a1_description/urdf/a1.urdf"),
    "go1": BuiltinRobot("go1_description/urdf/go1.urdf"),
    "laikago": BuiltinRobot("laikago_description/urdf/laikago.urdf"),
}


def robot_names() -> tuple[str, ...]:
    """The built-in robots' names (a scenario's ``robot = "NAME"``)."""
    return tuple(BUILTIN_ROBOTS)


@functools.cache
def example_robot_data_file(ending: str, robot: str) -> Path:
    """The file whose path ends with ``ending`` inside the installed example-robot-data distribution."""
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError as exc:
        raise ConfigError(f"robot {robot!r}: the package example-robot-data is not installed") from exc
    for f in dist.files or ():
        if str(f).endswith(ending):
            path = Path(dist.locate_file(f))
            if path.is_file():
                return path
    raise ConfigError(f"robot {robot!r}: {Path(ending).name} not found in example-robot-data")


@dataclass(frozen=True)
class RobotSpec:
    """A robot to load: its URDF and the facts the URDF does not say (None: derive them from the URDF).

    ``feet``: (leg, foot link) pairs in LEGS order; ``knees``: (front, hind) directions; ``package_dirs``:
    folders that hold the URDF's ``package://`` packages (meshes). Hashable, so descriptions are cached.
    """

    name: str
    urdf: Path
    feet: tuple[tuple[str, str], ...] | None = None
    foot_radius: float | None = None
    knees: tuple[str, str] | None = None
    package_dirs: tuple[Path, ...] = ()
    where: str = "robot"  # how messages name the robot's table (a scenario's ``robot``)


def builtin_spec(name: str) -> RobotSpec:
    """The spec of the built-in robot ``name`` (a ConfigError naming the choices when there is none)."""
    row = BUILTIN_ROBOTS.get(name)
    if row is None:
        raise ConfigError(f"robot {name!r}: unknown (available: {', '.join(BUILTIN_ROBOTS)}, or a table with a urdf)")
    path = example_robot_data_file(row.urdf, name)
    # the URDF lies at <robots>/<x>_description/<dir>/<file>.urdf: its packages are in <robots>
    return RobotSpec(name, path, None, row.foot_radius, row.knees, (path.parent.parent.parent,))


@dataclass(frozen=True)
class Feet(Schema, path="robot.feet"):
    """The foot link of each leg (links of the URDF)."""

    LF: str = param(doc="left front foot link")
    RF: str = param(doc="right front foot link")
    LH: str = param(doc="left hind foot link")
    RH: str = param(doc="right hind foot link")


@dataclass(frozen=True)
class Knees(Schema, path="robot.knees"):
    """Which way the knees point (seen from the side, the knee ahead of or behind the hip-foot line)."""

    front: str = param(choices=KNEE_DIRECTIONS, doc="front knees")
    hind: str = param(choices=KNEE_DIRECTIONS, doc="hind knees")


@dataclass(frozen=True)
class UserRobot(Schema, path="robot"):
    """A user's own robot: a URDF of a quadruped with three moving joints per leg (HAA, HFE, KFE).

    The legs, hips, limits, masses and the foot radius are read from the URDF; give ``feet`` where the
    foot links cannot be told (the leaf of each leg, the one with a collision sphere), ``foot_radius`` where
    the feet have no collision sphere, ``knees`` where the knee limits allow both bends."""

    urdf: str = param(doc="path of the URDF (relative: to the scenario file's folder, else the working folder)")
    name: str = param("", doc="the robot's name in the metrics (default: the URDF's file name)")
    package_dirs: tuple[str, ...] = param((), doc="folders holding the URDF's package:// packages (meshes)")
    feet: Feet | None = param(
        None, doc="foot links, { LF = ..., RF = ..., LH = ..., RH = ... } (default: derived from the legs' chains)"
    )
    foot_radius_m: float | None = param(
        None, unit="m", gt=0.0, doc="foot radius (default: the foot link's collision sphere)"
    )
    knees: Knees | None = param(
        None,
        doc="{ front = 'forward'|'backward', hind = ... }: where the knees point (default: from the knee limits)",
    )

    def spec(self, base_dir: Path | None = None) -> RobotSpec:
        """The :class:`RobotSpec` (paths relative to ``base_dir`` where it is given and they exist there)."""
        path = _resolve(self.urdf, base_dir)
        if not path.is_file():
            self.fail("urdf", f"no such file: {str(path)!r}")
        feet = tuple((leg, getattr(self.feet, leg)) for leg in _LEGS) if self.feet is not None else None
        knees = (self.knees.front, self.knees.hind) if self.knees is not None else None
        dirs = tuple(_resolve(d, base_dir) for d in self.package_dirs)
        return RobotSpec(self.name or path.stem, path, feet, self.foot_radius_m, knees, dirs)


def _resolve(text: str, base_dir: Path | None) -> Path:
    p = Path(text).expanduser()
    if not p.is_absolute() and base_dir is not None and (base_dir / p).exists():
        return (base_dir / p).resolve()
    return p.resolve()


def robot_spec(robot: str | UserRobot | RobotSpec, base_dir: Path | None = None) -> RobotSpec:
    """The spec of a scenario's ``robot``: a built-in name, a :class:`UserRobot` table or a spec itself."""
    if isinstance(robot, RobotSpec):
        return robot
    if isinstance(robot, UserRobot):
        return robot.spec(base_dir)
    return builtin_spec(robot)
