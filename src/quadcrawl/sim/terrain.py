"""Terrain: builds a scenario's ground, course and obstacles into a ``mujoco.MjSpec``.

Course semantics (DESIGN.md): elements without a ``position`` form a course along +x. Before the first
element the ground is at z = 0; each element starts at the height where the previous one ended and leaves
the ground at its own end height (ramp: + length * tan(angle); step: + height at x; stairs: +/- count * rise
over count * tread); flat ground continues at that height after the last one. Stones and bricks lie on the
course ground over their x-range without changing its height; boxes stand on the ground at their position.

Geometry: a plane at the lowest course height and, above it, boxes for every flat stretch that is higher
(20 m wide), a tilted box per ramp (its top face is the slope) over a staircase of fill boxes that makes the
ramp solid, one box per stair (yawed along the arc of a turning flight), spheres for stones and boxes for
bricks (free bodies when movable), and a static box per ``box`` element. Every geom is named ``terrain/...``;
movable bodies are ``terrain/stone_k`` and ``terrain/brick_k``. Random draws come from the given generator
only, so the same seed builds the same world.

For a turning flight of stairs (which is always the last course element) the profile's x beyond the start
of the flight is read as the distance along the flight's centre line.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from quadcrawl.sim.scenario import (
    DEFAULT_FRICTION,
    Box,
    Bricks,
    Ramp,
    Scenario,
    Stairs,
    Step,
    Stones,
    TerrainElement,
    course_elements,
    element_end_x,
    element_rise,
)

__all__ = [
    "COURSE_WIDTH_M",
    "MOVABLE_TERRAIN_GEOM_GROUP",
    "TERRAIN_GEOM_GROUP",
    "GroundProfile",
    "TerrainInfo",
    "build_terrain",
    "ground_profile",
]

COURSE_WIDTH_M = 20.0  # width of flat course stretches and of ramps/steps without a width [m]
GROUND_MARGIN_M = 25.0  # flat ground extends this far before x = 0 / the course start and after its end [m]
STONE_DENSITY = 2500.0  # rock [kg/m^3]
BRICK_DENSITY = 2000.0  # brick [kg/m^3]
RAMP_SLAB_THICKNESS_M = 0.1  # thickness of a ramp's tilted box, normal to the slope [m]
_BURY_M = 0.05  # course boxes reach this far below the plane, so they never leave a seam [m]
_PLACEMENT_TRIES = 30  # draws per stone/brick to find a spot that overlaps no earlier one [-]
_TORSIONAL_FRICTION = 0.005  # MuJoCo's default torsional friction [m]
_ROLLING_FRICTION = 0.0001  # MuJoCo's default rolling friction [m]
# [m] rolling friction of a movable stone: the resisting torque per newton of normal force. MuJoCo's spheres are
# perfectly round, and without it a stone kicked by a foot rolls on for good (seen: 36 of 70 stones still rolling
# at the end of the `stones` course, up to 0.3 m/s, and the physics step 2.3x dearer for it). Natural stones are
# not round and come to rest. In MuJoCo's pyramidal cone the resulting deceleration is 0.35-0.7 of a solid
# sphere's 5/7 g mu_r / r (soft constraints): with 4 mm, a stone set rolling at 0.3 m/s stops after 5 cm
# (4 cm diameter) to 28 cm (12 cm), measured (the test asks 2-40 cm); by the numbers a foot still rolls a loaded
# 12 cm stone with a tangential push of about 2 % of its load.
STONE_ROLLING_FRICTION = 0.004

_RGBA_COURSE = (0.55, 0.58, 0.62, 1.0)
_RGBA_RAMP = (0.45, 0.55, 0.65, 1.0)
_RGBA_STAIRS = (0.62, 0.60, 0.55, 1.0)
_RGBA_STONE = (0.48, 0.42, 0.36, 1.0)
_RGBA_BRICK = (0.66, 0.30, 0.22, 1.0)
_RGBA_BOX = (0.70, 0.55, 0.35, 1.0)


# MuJoCo geom groups of the terrain: what the height map's ray casts see (sim/perception_sim.py). Fixed terrain
# (ground, course, ramps, stairs, boxes, fixed stones and bricks) in one group, movable stones and bricks in
# another (the scanner caches the fixed terrain's heights and casts again only at the movable geoms); the robot
# and any body attached to it stay in group 0. Both are drawn by default (mjvOption shows groups 0-2).
TERRAIN_GEOM_GROUP = 2
MOVABLE_TERRAIN_GEOM_GROUP = 1


@dataclass(frozen=True)
class GroundProfile:
    """The course ground's height [m] as a function of x [m] (no stones, bricks or boxes).

    Piecewise linear: piece i starts at ``starts[i]`` (the first at -inf) with height ``heights[i]`` and
    slope ``slopes[i]`` [m/m]; at a discontinuity (a step) the height after it holds.
    """

    starts: tuple[float, ...]
    heights: tuple[float, ...]
    slopes: tuple[float, ...]

    @property
    def end_height(self) -> float:
        """Height [m] of the flat ground after the last course element."""
        return self.heights[-1]

    @property
    def min_height(self) -> float:
        """Lowest height [m] the course ground reaches (0 or below)."""
        lows = [0.0]
        for i, (h, s) in enumerate(zip(self.heights, self.slopes, strict=True)):
            lows.append(h)
            if s != 0.0 and i + 1 < len(self.starts):
                lows.append(h + s * (self.starts[i + 1] - self.starts[i]))
        return min(lows)

    def height_at(self, x: ArrayLike) -> float | NDArray[np.float64]:
        """Ground height [m] at x [m]: a float for a scalar, an array of x's shape otherwise."""
        if isinstance(x, float | int):  # the per-tick case: a bisection on the piece starts
            i = bisect.bisect_right(self.starts, float(x), lo=1) - 1
            slope = self.slopes[i]
            return self.heights[i] + (slope * (float(x) - self.starts[i]) if slope != 0.0 else 0.0)
        xs = np.asarray(x, dtype=float)
        starts = np.asarray(self.starts[1:], dtype=float)
        idx = np.searchsorted(starts, xs, side="right")  # piece index (piece 0 starts at -inf)
        heights = np.asarray(self.heights)[idx]
        slopes = np.asarray(self.slopes)[idx]
        piece_start = np.concatenate(([0.0], starts))[idx]
        z = heights + np.where(slopes != 0.0, slopes * (xs - piece_start), 0.0)
        return float(z) if z.ndim == 0 else z


@dataclass(frozen=True)
class TerrainInfo:
    """What :func:`build_terrain` made: the course ``profile``, the names of the free bodies it added, and
    ``course_end_x`` [m], where the last course element ends (0 without a course)."""

    profile: GroundProfile
    movable_body_names: tuple[str, ...]
    course_end_x: float

    def ground_height_at(self, x: ArrayLike) -> float | NDArray[np.float64]:
        """Course ground height [m] at x [m] (shorthand for ``profile.height_at``)."""
        return self.profile.height_at(x)


def ground_profile(terrain: Sequence[TerrainElement]) -> GroundProfile:
    """Return the course ground profile of a scenario's terrain elements (boxes, stones, bricks ignored)."""
    starts = [-math.inf]
    heights = [0.0]
    slopes = [0.0]
    h = 0.0

    def piece(x0: float, h0: float, slope: float) -> None:
        starts.append(x0)
        heights.append(h0)
        slopes.append(slope)

    for element in course_elements(terrain):
        rise = element_rise(element)
        if isinstance(element, Ramp):
            piece(element.x, h, math.tan(math.radians(element.angle_deg)))  # rise = length * this slope
            piece(element.x + element.length, h + rise, 0.0)
        elif isinstance(element, Step):
            piece(element.x, h + rise, 0.0)
        elif isinstance(element, Stairs):
            step_rise = math.copysign(element.rise, rise)  # each step's, up or down
            for k in range(element.count):
                piece(element.x + k * element.tread, h + (k + 1) * step_rise, 0.0)
            piece(element_end_x(element), h + rise, 0.0)
        h += rise
    return GroundProfile(tuple(starts), tuple(heights), tuple(slopes))


def _yaw_quat(yaw: float) -> list[float]:
    return [math.cos(yaw / 2.0), 0.0, 0.0, math.sin(yaw / 2.0)]


class _Builder:
    """Adds named, coloured, frictional geoms to a spec's world body."""

    def __init__(self, spec: mujoco.MjSpec, floor_z: float) -> None:
        self.spec = spec
        self.world = spec.worldbody
        self.floor_z = floor_z
        self.counts: dict[str, int] = {}

    def name(self, stem: str) -> str:
        k = self.counts.get(stem, 0)
        self.counts[stem] = k + 1
        return f"terrain/{stem}_{k}"

    @staticmethod
    def style(geom: mujoco.MjsGeom, friction: float | None, rgba: Sequence[float]) -> None:
        geom.group = TERRAIN_GEOM_GROUP
        mu = DEFAULT_FRICTION if friction is None else friction
        geom.friction = [mu, _TORSIONAL_FRICTION, _ROLLING_FRICTION]
        geom.contype = 1
        geom.conaffinity = 1
        geom.rgba = list(rgba)

    def box(
        self,
        stem: str,
        center: Sequence[float],
        half: Sequence[float],
        quat: Sequence[float],
        friction: float | None,
        rgba: Sequence[float],
    ) -> None:
        geom = self.world.add_geom(
            name=self.name(stem),
            type=mujoco.mjtGeom.mjGEOM_BOX,
            pos=list(center),
            size=list(half),
            quat=list(quat),
        )
        self.style(geom, friction, rgba)

    def column(
        self,
        stem: str,
        x0: float,
        x1: float,
        top: float,
        width: float,
        friction: float | None,
        rgba: Sequence[float],
    ) -> None:
        """A box over [x0, x1] x [-width/2, width/2] from just below the plane up to ``top`` [m]."""
        bottom = self.floor_z - _BURY_M
        if x1 <= x0 or top <= self.floor_z + 1e-9:
            return
        center = [(x0 + x1) / 2.0, 0.0, (top + bottom) / 2.0]
        half = [(x1 - x0) / 2.0, width / 2.0, (top - bottom) / 2.0]
        self.box(stem, center, half, [1.0, 0.0, 0.0, 0.0], friction, rgba)


def _add_plane(spec: mujoco.MjSpec, floor_z: float) -> None:
    texture = spec.add_texture(
        name="terrain/grid",
        type=mujoco.mjtTexture.mjTEXTURE_2D,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
        rgb1=[0.32, 0.36, 0.40],
        rgb2=[0.42, 0.46, 0.50],
        width=512,
        height=512,
    )
    texture.mark = mujoco.mjtMark.mjMARK_EDGE
    texture.markrgb = [0.6, 0.6, 0.6]
    material = spec.add_material(name="terrain/grid", texrepeat=[1.0, 1.0], texuniform=True, reflectance=0.1)
    material.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "terrain/grid"
    plane = spec.worldbody.add_geom(
        name="terrain/ground",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        pos=[0.0, 0.0, floor_z],
        size=[0.0, 0.0, 0.05],
        material="terrain/grid",
    )
    _Builder.style(plane, None, (1.0, 1.0, 1.0, 1.0))


def _add_ramp(b: _Builder, ramp: Ramp, h0: float) -> None:
    a = math.radians(ramp.angle_deg)
    slope = math.tan(a)
    length, t = ramp.length, RAMP_SLAB_THICKNESS_M
    # Tilted slab: top face from (x, h0) to (x + length, h0 + length * tan a); centre half a thickness below.
    mid = np.array([ramp.x + length / 2.0, 0.0, h0 + length * slope / 2.0])
    normal = np.array([-math.sin(a), 0.0, math.cos(a)])
    center = mid - normal * t / 2.0
    quat = [math.cos(-a / 2.0), 0.0, math.sin(-a / 2.0), 0.0]  # rotation about +y by -a lifts +x by a
    half = [length / (2.0 * math.cos(a)), ramp.width / 2.0, t / 2.0]
    b.box("ramp", center, half, quat, ramp.friction, _RGBA_RAMP)
    # Fill below the slab: boxes whose tops stay under the slope, each covered by the slab's thickness.
    n_fill = max(1, math.ceil(length * abs(math.sin(a)) / (0.8 * t)))
    dx = length / n_fill
    for k in range(n_fill):
        x0 = ramp.x + k * dx
        top = h0 + min(slope * k * dx, slope * (k + 1) * dx)  # the slope's lowest point over the box
        b.column("ramp_fill", x0, x0 + dx, top, ramp.width, ramp.friction, _RGBA_RAMP)


def _add_stairs(b: _Builder, stairs: Stairs, h0: float) -> None:
    sign = 1.0 if stairs.direction == "up" else -1.0
    turn = math.radians(stairs.turn_deg)
    d_yaw = turn / stairs.count
    # On a turning flight each tread reaches a little into its neighbour (the higher one) to close the
    # wedge the yaw opens at the outer edge.
    extend = stairs.width / 2.0 * abs(math.tan(d_yaw)) + 0.01 if turn != 0.0 else 0.0
    p = np.array([stairs.x, 0.0])
    bottom = b.floor_z - _BURY_M
    for k in range(stairs.count):
        yaw = k * d_yaw
        heading = np.array([math.cos(yaw), math.sin(yaw)])
        top = h0 + sign * (k + 1) * stairs.rise
        s0, s1 = (0.0, stairs.tread + extend) if sign > 0 else (-extend, stairs.tread)
        if top > b.floor_z + 1e-9:  # a tread at the lowest height is the plane itself
            center_xy = p + heading * (s0 + s1) / 2.0
            half = [(s1 - s0) / 2.0, stairs.width / 2.0, (top - bottom) / 2.0]
            center = [center_xy[0], center_xy[1], (top + bottom) / 2.0]
            b.box("stairs", center, half, _yaw_quat(yaw), stairs.friction, _RGBA_STAIRS)
        p = p + heading * stairs.tread
    if turn != 0.0:
        # The landing continues along the final heading, as wide as the flight.
        end_h = h0 + sign * stairs.count * stairs.rise
        if end_h > b.floor_z + 1e-9:
            heading = np.array([math.cos(turn), math.sin(turn)])
            center_xy = p + heading * GROUND_MARGIN_M / 2.0
            half = [GROUND_MARGIN_M / 2.0, stairs.width / 2.0, (end_h - bottom) / 2.0]
            center = [center_xy[0], center_xy[1], (end_h + bottom) / 2.0]
            b.box("landing", center, half, _yaw_quat(turn), stairs.friction, _RGBA_COURSE)


def _place(
    rng: np.random.Generator,
    x0: float,
    length: float,
    width: float,
    radius: float,
    placed: list[tuple[float, float, float]],
) -> tuple[float, float]:
    """Draw a centre uniform over [x0, x0+length] x [-width/2, width/2] that overlaps no placed circle."""
    x = y = 0.0
    for _ in range(_PLACEMENT_TRIES):
        x = float(rng.uniform(x0, x0 + length))
        y = float(rng.uniform(-width / 2.0, width / 2.0))
        if all((x - px) ** 2 + (y - py) ** 2 >= (radius + pr) ** 2 for px, py, pr in placed):
            break
    placed.append((x, y, radius))
    return x, y


def _slope_at(profile: GroundProfile, x: float) -> float:
    """Inclination [rad] of the course ground at x: 0 on flat ground and at a step's discontinuity."""
    eps = 1e-3  # [m]
    dh = float(profile.height_at(x + eps)) - float(profile.height_at(x - eps))
    if abs(dh) > 2 * eps * math.tan(math.radians(60.0)):  # steeper than any ramp: a step edge
        return 0.0
    return math.atan(dh / (2 * eps))


def _slope_yaw_quat(yaw: float, pitch: float) -> list[float]:
    """Quaternion (w, x, y, z) of Ry(pitch) Rz(yaw): yawed about the slope's normal, then tilted with it."""
    cy, sy, cp, sp = math.cos(yaw / 2), math.sin(yaw / 2), math.cos(pitch / 2), math.sin(pitch / 2)
    return [cp * cy, sp * sy, cy * sp, cp * sy]


def _add_stones(
    b: _Builder, stones: Stones, profile: GroundProfile, rng: np.random.Generator, movable: list[str]
) -> None:
    placed: list[tuple[float, float, float]] = []
    for _ in range(stones.count):
        radius = float(rng.uniform(stones.diameter[0], stones.diameter[1])) / 2.0
        x, y = _place(rng, stones.x, stones.length, stones.width, radius, placed)
        slope = _slope_at(profile, x)  # on a ramp the sphere touches the slope, not the vertical below
        pos = [x, y, float(profile.height_at(x)) + radius / math.cos(slope)]
        name = b.name("stone")
        if stones.movable:
            body = b.world.add_body(name=name, pos=pos)
            body.add_freejoint(name=f"{name}/free")
            geom = body.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[radius, 0.0, 0.0])
            geom.density = STONE_DENSITY
            movable.append(name)
        else:
            geom = b.world.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[radius, 0.0, 0.0], pos=pos)
        b.style(geom, stones.friction, _RGBA_STONE)
        if stones.movable:
            geom.group = MOVABLE_TERRAIN_GEOM_GROUP
        if stones.movable:  # torsional and rolling friction in its contacts (MuJoCo's condim 6)
            geom.condim = 6
            geom.friction[2] = STONE_ROLLING_FRICTION


def _add_bricks(
    b: _Builder, bricks: Bricks, profile: GroundProfile, rng: np.random.Generator, movable: list[str]
) -> None:
    placed: list[tuple[float, float, float]] = []
    half = [s / 2.0 for s in bricks.size]
    radius = math.hypot(half[0], half[1])
    for _ in range(bricks.count):
        yaw = float(rng.uniform(0.0, math.pi))
        x, y = _place(rng, bricks.x, bricks.length, bricks.width, radius, placed)
        slope = _slope_at(profile, x)  # a brick on a ramp lies flat on the slope
        pos = [x, y, float(profile.height_at(x)) + half[2] / math.cos(slope)]
        quat = _slope_yaw_quat(yaw, -slope)  # Ry(-slope) lifts +x by the slope, as for the ramp
        name = b.name("brick")
        if bricks.movable:
            body = b.world.add_body(name=name, pos=pos, quat=quat)
            body.add_freejoint(name=f"{name}/free")
            geom = body.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX, size=half)
            geom.density = BRICK_DENSITY
            movable.append(name)
        else:
            geom = b.world.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX, size=half, pos=pos, quat=quat)
        b.style(geom, bricks.friction, _RGBA_BRICK)
        if bricks.movable:
            geom.group = MOVABLE_TERRAIN_GEOM_GROUP


def build_terrain(spec: mujoco.MjSpec, scenario: Scenario, rng: np.random.Generator) -> TerrainInfo:
    """Add the scenario's ground and terrain elements to ``spec.worldbody``; return what was built.

    ``rng`` supplies every random draw (stones, bricks), so the same generator seed gives the same world.
    """
    terrain = scenario.terrain
    profile = ground_profile(terrain)
    floor_z = profile.min_height
    _add_plane(spec, floor_z)
    b = _Builder(spec, floor_z)
    movable: list[str] = []

    course = course_elements(terrain)
    first_x = min([0.0, *(e.x for e in course)])
    cursor = first_x - GROUND_MARGIN_M
    h = 0.0
    end_x = 0.0
    turned = False
    for element in course:
        if isinstance(element, Stones | Bricks):
            continue  # they lie on the flat ground, which goes on under them
        b.column("flat", cursor, element.x, h, COURSE_WIDTH_M, None, _RGBA_COURSE)
        if isinstance(element, Ramp):
            _add_ramp(b, element, h)
        elif isinstance(element, Stairs):
            _add_stairs(b, element, h)
            turned = element.turn_deg != 0.0
        h += element_rise(element)  # a step: the next flat stretch starts at x, at the new height
        cursor = element_end_x(element)
    if course:
        end_x = max(element_end_x(e) for e in course)
    if not turned:
        b.column("flat", cursor, max(end_x, 0.0) + GROUND_MARGIN_M, h, COURSE_WIDTH_M, None, _RGBA_COURSE)

    for element in course:
        if isinstance(element, Stones):
            _add_stones(b, element, profile, rng, movable)
        elif isinstance(element, Bricks):
            _add_bricks(b, element, profile, rng, movable)
    for element in terrain:
        if isinstance(element, Box):
            x, y = element.position
            half = [s / 2.0 for s in element.size]
            ground = float(profile.height_at(x))
            quat = _yaw_quat(math.radians(element.yaw_deg))
            b.box("box", [x, y, ground + half[2]], half, quat, element.friction, _RGBA_BOX)
    return TerrainInfo(profile=profile, movable_body_names=tuple(movable), course_end_x=end_x)
