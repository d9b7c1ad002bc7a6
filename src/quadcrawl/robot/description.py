"""A robot description read from a URDF: the one source both the controller and the simulator are built from.

The URDF is parsed once into plain data (links with inertia, joints with placement, axis and limits) so the
MuJoCo model (:mod:`quadcrawl.robot.mjcf`) and the Pinocchio model (:mod:`quadcrawl.robot.model`) are
built from the same numbers. The built-in robots' URDFs come from the ``example-robot-data`` distribution
(:mod:`quadcrawl.robot.robots`); a user's from a path.
"""

from __future__ import annotations

import functools
import logging
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from quadcrawl.errors import ConfigError
from quadcrawl.mathx.rotations import rpy_to_matrix_zyx
from quadcrawl.robot.legs import derive_legs
from quadcrawl.robot.robots import RobotSpec, builtin_spec

__all__ = [
    "LEGS",
    "LEG_JOINTS",
    "CollisionInfo",
    "JointInfo",
    "LinkInfo",
    "RobotDescription",
    "VisualInfo",
    "hyq_urdf_path",
    "load_description",
    "resolve_mesh_uri",
    "rpy_to_matrix",
]

log = logging.getLogger(__name__)

LEGS: tuple[str, ...] = ("LF", "RF", "LH", "RH")
"""The legs, in the paper's order of names. Every per-leg array in quadcrawl follows this order."""
LEG_JOINTS: tuple[str, ...] = ("HAA", "HFE", "KFE")
"""The joints of a leg from hip to knee: hip abduction/adduction, hip and knee flexion/extension."""

_DEGENERATE_SPHERE_RADIUS = 0.01  # [m] radius of the solid sphere that replaces a degenerate inertia


def rpy_to_matrix(rpy: np.ndarray) -> np.ndarray:
    """Rotation matrix (3, 3) of URDF fixed-axis roll-pitch-yaw [rad]: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    return rpy_to_matrix_zyx(*rpy)


@dataclass(frozen=True)
class CollisionInfo:
    """A URDF collision element: ``kind`` is "sphere", "cylinder", "box" or "mesh".

    size: sphere (radius,), cylinder (radius, length), box (sx, sy, sz) full extents [m], mesh (); pos (3,)
    [m] and rot (3, 3) place it in the link frame (a cylinder's axis is the local z axis).
    """

    kind: str
    size: tuple[float, ...]
    pos: np.ndarray
    rot: np.ndarray
    mesh: str = ""


@dataclass(frozen=True)
class VisualInfo:
    """A URDF visual element (what the robot looks like; never collides, never weighs).

    ``kind`` is "sphere", "cylinder", "box" or "mesh"; size as :class:`CollisionInfo`'s. A mesh: ``mesh_uri``
    as the URDF writes it (``package://...``, ``file://...`` or a path relative to the URDF), ``mesh_path``
    the file it resolves to (None when it resolves to no file), ``scale`` (3,). pos (3,) [m] and rot (3, 3)
    place it in the link frame. ``rgba`` (4,) the URDF material's colour (inline or named at the top level),
    None when the URDF gives none (a mesh then keeps its own colours).
    """

    kind: str
    size: tuple[float, ...]
    pos: np.ndarray
    rot: np.ndarray
    mesh_uri: str = ""
    mesh_path: Path | None = None
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    rgba: tuple[float, float, float, float] | None = None


@dataclass(frozen=True)
class LinkInfo:
    """A URDF link's inertial data, in the link frame.

    mass [kg], com (3,) [m], inertia (3, 3) [kg m^2] about the CoM in the link frame's axes.
    ``inertia_fixed`` is True when the URDF's inertia was degenerate (not positive definite or violating the
    triangle inequality) and was replaced by that of a solid sphere of the same mass.
    """

    name: str
    mass: float
    com: np.ndarray
    inertia: np.ndarray
    inertia_fixed: bool = False
    collisions: tuple[CollisionInfo, ...] = ()
    visuals: tuple[VisualInfo, ...] = ()


@dataclass(frozen=True)
class JointInfo:
    """A URDF joint: placement of the child frame in the parent frame, axis in the child frame, limits."""

    name: str
    kind: str  # "revolute" | "fixed" | ...
    parent: str
    child: str
    pos: np.ndarray  # (3,) [m]
    rot: np.ndarray  # (3, 3)
    axis: np.ndarray  # (3,)
    lower: float = -np.inf  # [rad]
    upper: float = np.inf  # [rad]
    effort: float = np.inf  # [Nm]
    velocity: float = np.inf  # [rad/s]
    damping: float = 0.0  # [Nms/rad]


@dataclass(frozen=True)
class RobotDescription:
    """Links and joints of a URDF plus the names quadcrawl needs to drive a quadruped.

    ``leg_joint_names[leg]`` are the (HAA, HFE, KFE) joint names; ``foot_link_names[leg]`` the foot links;
    ``foot_offsets[leg]`` the contact sphere's centre in the foot link's frame (the controller's foot point).
    """

    name: str
    urdf_path: Path
    root_link: str
    links: dict[str, LinkInfo]
    joints: dict[str, JointInfo]
    leg_joint_names: dict[str, tuple[str, str, str]] = field(default_factory=dict)
    foot_link_names: dict[str, str] = field(default_factory=dict)
    foot_radius: float = 0.0  # [m]
    # the centre of each foot's contact sphere in its foot link's frame (3,) [m] (zero for HyQ)
    foot_offsets: dict[str, np.ndarray] = field(default_factory=dict)
    knees: tuple[str, str] | None = None  # (front, hind) "forward" | "backward"; None: from the knee limits
    package_dirs: tuple[Path, ...] = ()  # folders holding the URDF's package:// packages

    def children(self, link: str) -> list[JointInfo]:
        """Joints whose parent is ``link``, in file order."""
        return [j for j in self.joints.values() if j.parent == link]

    @property
    def total_mass(self) -> float:
        """Sum of all link masses [kg]."""
        return float(sum(link.mass for link in self.links.values()))


def hyq_urdf_path() -> Path:
    """Path of HyQ's URDF (without sensors) inside the installed example-robot-data distribution."""
    return builtin_spec("hyq").urdf


def _floats(text: str | None, n: int, default: float = 0.0) -> np.ndarray:
    if text is None:
        return np.full(n, default)
    vals = np.array([float(v) for v in text.split()])
    if vals.shape != (n,):
        raise ConfigError(f"URDF: expected {n} numbers, got {text!r}")
    return vals


def _fix_inertia(mass: float, inertia: np.ndarray) -> tuple[np.ndarray, bool]:
    eig = np.linalg.eigvalsh(inertia)
    ok = eig.min() > 0 and eig[0] + eig[1] >= eig[2] * (1 - 1e-9)
    if ok:
        return inertia, False
    i_sphere = 0.4 * mass * _DEGENERATE_SPHERE_RADIUS**2
    return np.eye(3) * max(i_sphere, 1e-12), True


def _parse_collision(el: ET.Element) -> CollisionInfo:
    origin = el.find("origin")
    pos = _floats(origin.attrib.get("xyz") if origin is not None else None, 3)
    rot = rpy_to_matrix(_floats(origin.attrib.get("rpy") if origin is not None else None, 3))
    geom = el.find("geometry")
    shape = geom[0] if geom is not None and len(geom) else None
    if shape is None:
        return CollisionInfo("none", (), pos, rot)
    if shape.tag == "sphere":
        return CollisionInfo("sphere", (float(shape.attrib["radius"]),), pos, rot)
    if shape.tag == "cylinder":
        size = (float(shape.attrib["radius"]), float(shape.attrib["length"]))
        return CollisionInfo("cylinder", size, pos, rot)
    if shape.tag == "box":
        return CollisionInfo("box", tuple(_floats(shape.attrib["size"], 3)), pos, rot)
    return CollisionInfo("mesh", (), pos, rot, mesh=shape.attrib.get("filename", ""))


def resolve_mesh_uri(uri: str, urdf_path: Path, package_dirs: tuple[Path, ...] = ()) -> Path | None:
    """The file a URDF mesh ``uri`` names, or None when there is none.

    ``package://NAME/REST`` (ROS): ``DIR/NAME/REST`` for a directory DIR of ``package_dirs``, or ``DIR/REST``
    when DIR is itself the package NAME; then the same for each directory above the URDF (a description laid
    out as ROS packages: ``.../NAME/robots/x.urdf`` or ``.../share/NAME/...``). ``file://PATH``: PATH.
    Anything else: a path, relative to the URDF's directory unless absolute.
    """
    if uri.startswith("package://"):
        name, _, rest = uri[len("package://") :].partition("/")
        dirs = [Path(d) for d in package_dirs] + list(Path(urdf_path).resolve().parents)
        for d in dirs:
            for candidate in (d / name / rest, d / rest if d.name == name else None):
                if candidate is not None and candidate.is_file():
                    return candidate
        return None
    path = Path(uri[len("file://") :]) if uri.startswith("file://") else Path(uri)
    if not path.is_absolute():
        path = Path(urdf_path).parent / path
    return path if path.is_file() else None


def _materials(root: ET.Element) -> dict[str, tuple[float, float, float, float]]:
    """The colours of the URDF's named top-level materials (those with a <color rgba>)."""
    out = {}
    for m in root.findall("material"):
        colour = m.find("color")
        if "name" in m.attrib and colour is not None and "rgba" in colour.attrib:
            out[m.attrib["name"]] = tuple(float(v) for v in _floats(colour.attrib["rgba"], 4))
    return out


def _parse_visual(
    el: ET.Element, urdf_path: Path, package_dirs: tuple[Path, ...], materials: dict
) -> VisualInfo | None:
    """A <visual> element (None: no geometry in it, or one URDF does not define)."""
    shape_el = el.find("geometry")
    if shape_el is None or not len(shape_el) or shape_el[0].tag not in ("sphere", "cylinder", "box", "mesh"):
        return None
    geom = _parse_collision(el)  # the same <origin> and <geometry> as a collision element
    rgba = None
    mat = el.find("material")
    if mat is not None:
        colour = mat.find("color")
        if colour is not None and "rgba" in colour.attrib:
            rgba = tuple(float(v) for v in _floats(colour.attrib["rgba"], 4))
        else:
            rgba = materials.get(mat.attrib.get("name", ""))
    if geom.kind != "mesh":
        return VisualInfo(geom.kind, geom.size, geom.pos, geom.rot, rgba=rgba)
    scale = tuple(float(v) for v in _floats(shape_el[0].attrib.get("scale"), 3, 1.0))
    path = resolve_mesh_uri(geom.mesh, urdf_path, package_dirs)
    if path is None:
        log.warning("URDF %s: visual mesh %r not found", urdf_path, geom.mesh)
    return VisualInfo("mesh", (), geom.pos, geom.rot, geom.mesh, path, scale, rgba)  # type: ignore[arg-type]


def _parse_urdf(
    path: Path, package_dirs: tuple[Path, ...] = ()
) -> tuple[str, dict[str, LinkInfo], dict[str, JointInfo]]:
    """Root link, links and joints of the URDF at ``path``; ``package_dirs`` resolve its visual meshes'
    ``package://`` URIs (:func:`resolve_mesh_uri`)."""
    root = ET.parse(path).getroot()
    materials = _materials(root)
    links: dict[str, LinkInfo] = {}
    for el in root.findall("link"):
        name = el.attrib["name"]
        collisions = tuple(_parse_collision(c) for c in el.findall("collision"))
        visuals = tuple(
            v for v in (_parse_visual(c, path, package_dirs, materials) for c in el.findall("visual")) if v is not None
        )
        inertial = el.find("inertial")
        if inertial is None:
            links[name] = LinkInfo(name, 0.0, np.zeros(3), np.zeros((3, 3)), collisions=collisions, visuals=visuals)
            continue
        origin = inertial.find("origin")
        com = _floats(origin.attrib.get("xyz") if origin is not None else None, 3)
        rpy = _floats(origin.attrib.get("rpy") if origin is not None else None, 3)
        mass = float(inertial.find("mass").attrib["value"])
        a = {k: float(v) for k, v in inertial.find("inertia").attrib.items()}
        inertia = np.array(
            [[a["ixx"], a["ixy"], a["ixz"]], [a["ixy"], a["iyy"], a["iyz"]], [a["ixz"], a["iyz"], a["izz"]]]
        )
        rot = rpy_to_matrix(rpy)
        inertia = rot @ inertia @ rot.T
        inertia, fixed = _fix_inertia(mass, inertia)
        if fixed:
            log.debug("link %s: degenerate inertia replaced by a %.3g kg solid sphere's", name, mass)
        links[name] = LinkInfo(name, mass, com, inertia, fixed, collisions, visuals)
    joints: dict[str, JointInfo] = {}
    for el in root.findall("joint"):
        origin = el.find("origin")
        axis_el = el.find("axis")
        limit = el.find("limit")
        dyn = el.find("dynamics")
        joints[el.attrib["name"]] = JointInfo(
            name=el.attrib["name"],
            kind=el.attrib["type"],
            parent=el.find("parent").attrib["link"],
            child=el.find("child").attrib["link"],
            pos=_floats(origin.attrib.get("xyz") if origin is not None else None, 3),
            rot=rpy_to_matrix(_floats(origin.attrib.get("rpy") if origin is not None else None, 3)),
            axis=_floats(axis_el.attrib.get("xyz") if axis_el is not None else None, 3, 0.0)
            if axis_el is not None
            else np.array([1.0, 0.0, 0.0]),
            lower=float(limit.attrib.get("lower", -np.inf)) if limit is not None else -np.inf,
            upper=float(limit.attrib.get("upper", np.inf)) if limit is not None else np.inf,
            effort=float(limit.attrib.get("effort", np.inf)) if limit is not None else np.inf,
            velocity=float(limit.attrib.get("velocity", np.inf)) if limit is not None else np.inf,
            damping=float(dyn.attrib.get("damping", 0.0)) if dyn is not None else 0.0,
        )
    children = {j.child for j in joints.values()}
    roots = [n for n in links if n not in children]
    if len(roots) != 1:
        raise ConfigError(f"URDF {path}: expected one root link, found {roots}")
    return roots[0], links, joints


@functools.cache
def load_description(robot: str | RobotSpec = "hyq") -> RobotDescription:
    """The description of a built-in robot (by name, :data:`~quadcrawl.robot.robots.BUILTIN_ROBOTS`) or of a
    :class:`~quadcrawl.robot.robots.RobotSpec`: its URDF parsed, its legs and feet derived
    (:func:`~quadcrawl.robot.legs.derive_legs`) and its foot radius read from the foot links' collision
    spheres (or the spec's). Raises ConfigError naming the key that is missing or wrong."""
    spec = robot if isinstance(robot, RobotSpec) else builtin_spec(robot)
    path, where = spec.urdf, spec.where
    try:
        root, links, joints = _parse_urdf(path, tuple(spec.package_dirs))
    except (ET.ParseError, KeyError, ValueError, AttributeError) as exc:
        raise ConfigError(f"{where}.urdf: {path} is not a URDF this reader understands ({exc!r})") from None
    feet_given = dict(spec.feet) if spec.feet is not None else None
    leg_joints, feet = derive_legs(path, root, links, joints, feet_given, where)
    radii, offsets = {}, {}
    for leg in LEGS:
        info = links[feet[leg]]
        spheres = [k for k, c in enumerate(info.collisions) if c.kind == "sphere"]
        if spec.foot_radius is not None:
            # the given radius replaces the foot's collision: a sphere at the foot frame
            sphere = CollisionInfo("sphere", (float(spec.foot_radius),), np.zeros(3), np.eye(3))
            rest = tuple(c for c in info.collisions if c.kind != "sphere")
            links[feet[leg]] = replace(info, collisions=(sphere, *rest))
        elif not spheres:
            raise ConfigError(
                f"{where}.foot_radius_m: cannot be derived: foot link {feet[leg]!r} of {path} has no collision "
                "sphere; give the foot radius [m]"
            )
        elif spheres[0] != 0:  # the contact sphere first: the MuJoCo geom named after the link is the sphere
            cols = info.collisions
            links[feet[leg]] = replace(
                info, collisions=(cols[spheres[0]], *cols[: spheres[0]], *cols[spheres[0] + 1 :])
            )
        sphere = links[feet[leg]].collisions[0]
        radii[leg], offsets[leg] = sphere.size[0], np.array(sphere.pos, dtype=float)
    if max(radii.values()) - min(radii.values()) > 1e-9:
        raise ConfigError(f"{where}.foot_radius_m: the feet of {path} differ in radius ({radii}); give one")
    return RobotDescription(
        name=spec.name,
        urdf_path=path,
        root_link=root,
        links=links,
        joints=joints,
        leg_joint_names=leg_joints,
        foot_link_names=feet,
        foot_radius=radii["LF"],
        foot_offsets=offsets,
        knees=spec.knees,
        package_dirs=spec.package_dirs,
    )
