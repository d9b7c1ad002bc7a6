"""The trunk's bounding box in the base frame, from the robot's URDF (its collision shapes and meshes).

Used to check where a rope may be tied (``attach_in_base`` of a cart or pulley disturbance): the point must
lie on the robot's trunk, i.e. inside the axis-aligned box that holds every collision shape of the links fixed
to the root. COLLADA meshes (HyQ's trunk) are read for their vertices and node transforms (only what a
bounding box needs); a mesh that cannot be read falls back to the box spanning the hips that the MuJoCo
model uses for it (:mod:`quadcrawl.robot.mjcf`).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from quadcrawl.robot.description import RobotDescription

__all__ = ["trunk_bounding_box"]

_CACHE: dict[int, tuple[RobotDescription, tuple]] = {}  # id -> (description, bounds): read each mesh once

_HIP_BOX_MARGIN_X = 0.07  # [m] the fallback box reaches this far beyond the hips along x (as mjcf's)
_HIP_BOX_HALF_HEIGHT = 0.075  # [m] the fallback box's half height (as mjcf's)


def _strip(tag: str) -> str:
    return tag.rsplit("}", 1)[-1]


def _collada_points(path: Path) -> np.ndarray:
    """Vertices (N, 3) [m] of every geometry instanced in a COLLADA file's scene, transformed by their nodes'
    matrices and the file's unit. Raises OSError / ValueError / ET.ParseError when it cannot be read."""
    root = ET.parse(path).getroot()
    unit = 1.0
    positions: dict[str, np.ndarray] = {}
    for el in root.iter():
        tag = _strip(el.tag)
        if tag == "unit" and el.get("meter"):
            unit = float(el.get("meter", "1"))
        elif tag == "geometry":
            for arr in el.iter():
                if _strip(arr.tag) == "float_array" and "position" in (arr.get("id") or "").lower():
                    positions[el.get("id", "")] = np.array((arr.text or "").split(), dtype=float).reshape(-1, 3)
                    break
    points = []

    def walk(node: ET.Element, transform: np.ndarray) -> None:
        for child in node:
            tag = _strip(child.tag)
            if tag == "matrix":
                continue
            if tag == "node":
                local = np.eye(4)
                for m in child:
                    if _strip(m.tag) == "matrix":
                        local = local @ np.array((m.text or "").split(), dtype=float).reshape(4, 4)
                walk(child, transform @ local)
            elif tag == "instance_geometry":
                v = positions.get((child.get("url") or "").lstrip("#"))
                if v is not None:
                    points.append(v @ transform[:3, :3].T + transform[:3, 3])

    for scene in root.iter():
        if _strip(scene.tag) == "visual_scene":
            walk(scene, np.eye(4))
    if not points:
        raise ValueError(f"{path}: no geometry in the scene")
    return np.concatenate(points) * unit


def _mesh_path(desc: RobotDescription, uri: str) -> Path:
    if uri.startswith("package://"):
        # package://<package>/<rest> relative to the folder holding the package (the URDF lies at
        # <share>/<package>/robots/<robot>_description/robots/<file>.urdf)
        package, _, rest = uri[len("package://") :].partition("/")
        for folder in desc.package_dirs:  # a user's package folders first (the robot table's package_dirs)
            if (folder / package / rest).is_file():
                return folder / package / rest
        for parent in desc.urdf_path.parents:
            if parent.name == package:
                return parent / rest
        return desc.urdf_path.parent / rest
    return (desc.urdf_path.parent / uri).resolve()


def _bounds(desc: RobotDescription) -> tuple[tuple[float, ...], tuple[float, ...]]:
    points: list[np.ndarray] = []
    hips: list[np.ndarray] = []

    def visit(link: str, pos: np.ndarray, rot: np.ndarray) -> None:
        for col in desc.links[link].collisions:
            c_pos, c_rot = pos + rot @ col.pos, rot @ col.rot
            local: np.ndarray | None = None
            if col.kind == "box":
                local = np.array(np.meshgrid(*[[-s / 2, s / 2] for s in col.size])).reshape(3, -1).T
            elif col.kind == "sphere":
                r = col.size[0]
                local = np.array([[sx * r, sy * r, sz * r] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
            elif col.kind == "cylinder":
                r, h = col.size[0], col.size[1] / 2
                local = np.array([[sx * r, sy * r, sz * h] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
            elif col.mesh:
                try:
                    local = _collada_points(_mesh_path(desc, col.mesh))
                except (OSError, ValueError, ET.ParseError):
                    local = None
            if local is not None:
                points.append(local @ c_rot.T + c_pos)
        for j in desc.children(link):
            if j.kind == "fixed":
                visit(j.child, pos + rot @ j.pos, rot @ j.rot)
            else:
                hips.append(pos + rot @ j.pos)

    visit(desc.root_link, np.zeros(3), np.eye(3))
    if not points:
        h = np.abs(np.array(hips))
        half = np.array([h[:, 0].max() + _HIP_BOX_MARGIN_X, h[:, 1].max(), _HIP_BOX_HALF_HEIGHT])
        return tuple(-half), tuple(half)
    allp = np.concatenate(points)
    return tuple(allp.min(axis=0)), tuple(allp.max(axis=0))


def trunk_bounding_box(desc: RobotDescription) -> tuple[np.ndarray, np.ndarray]:
    """(lower (3,), upper (3,)) [m] corners of the trunk's axis-aligned bounding box in the base frame."""
    key = id(desc)
    if key not in _CACHE or _CACHE[key][0] is not desc:
        _CACHE[key] = (desc, _bounds(desc))
    lo, hi = _CACHE[key][1]
    return np.array(lo), np.array(hi)
