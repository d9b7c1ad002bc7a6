"""The MuJoCo model of a robot, built with ``mujoco.MjSpec`` from the same URDF data as the Pinocchio model.

Rules (so that both models hold the same robot):

- every URDF link with a moving joint becomes a body; links on fixed joints are merged into their parent
  body (mass, CoM and inertia combined exactly), and their frames become sites (feet, IMU);
- the root link gets a free joint; the body is named after the first link fixed to it that carries mass
  (``trunk`` for HyQ), so the free body's frame is the URDF root frame (Pinocchio's free-flyer frame);
- masses, inertias, joint limits, damping and effort limits are the URDF's; degenerate inertias of
  massless links were already replaced by :mod:`quadcrawl.robot.description`;
- collision shapes: URDF primitives are kept (HyQ's cylinder shins and sphere feet); meshes MuJoCo cannot
  read (.dae) are replaced by a capsule from the link origin to its child joint (hip assemblies and
  thighs), and the root's by a box spanning the hips (the trunk), sized as HyQ's scaled by the robot's thigh;
- a foot whose contact sphere is off its link's origin (ANYmal's) gets a site ``<foot>_contact`` at the
  sphere's centre: the foot point, as the controller's model has it.
- visual shapes (what the robot looks like): the URDF's ``<visual>`` elements become visual-only geoms
  (contype = conaffinity = 0, no mass: the bodies' inertias are explicit) in :data:`ROBOT_VISUAL_GEOM_GROUP`,
  their meshes converted and cached by :mod:`quadcrawl.robot.visual_meshes`. When every visual element
  could be built, the collision geoms move to :data:`ROBOT_COLLISION_GEOM_GROUP`, which MuJoCo does not draw
  by default (the viewer shows them with key 3): the video and the viewer show the robot as it looks, and
  the physics is that of the primitives alone, bit for bit.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import mujoco
import numpy as np

from quadcrawl.errors import ConfigError
from quadcrawl.robot.description import LEGS, RobotDescription, VisualInfo
from quadcrawl.robot.legs import zero_poses
from quadcrawl.robot.visual_meshes import load_visual_mesh

__all__ = ["ROBOT_COLLISION_GEOM_GROUP", "ROBOT_VISUAL_GEOM_GROUP", "MjRobotNames", "add_robot"]

log = logging.getLogger(__name__)

ROBOT_CONTYPE = 2  # robot geoms collide with terrain (conaffinity 1) but not with each other
ROBOT_CONAFFINITY = 1
ROBOT_FRICTION = (0.01, 0.005, 0.0001)  # MuJoCo takes the max of the pair: the terrain's friction rules
_HIP_CAPSULE_RADIUS = 0.045  # [m]
_THIGH_CAPSULE_RADIUS = 0.035  # [m]
_SHIN_CAPSULE_RADIUS = 0.02  # [m] HyQ's shin cylinder's
_TRUNK_HALF_HEIGHT = 0.075  # [m]
_TRUNK_MARGIN_X = 0.07  # [m] the trunk's box reaches this far beyond the hips along x
_HYQ_THIGH_M = 0.35  # [m] HyQ's thigh (HFE to KFE): the sizes above are HyQ's, scaled by a robot's thigh
# MuJoCo geom groups of the robot. Groups 1 and 2 are the terrain's (what the height map's rays see,
# sim/terrain.py); mjvOption draws groups 0-2 by default. The visual shapes are drawn, the collision shapes
# (where the visual ones replace them) are not.
ROBOT_VISUAL_GEOM_GROUP = 0
ROBOT_COLLISION_GEOM_GROUP = 3
_DEFAULT_VISUAL_RGBA = (0.82, 0.83, 0.86, 1.0)  # a visual that gives no colour (URDF nor mesh file)


@dataclass(frozen=True)
class MjRobotNames:
    """Names of the robot's MuJoCo elements, to be resolved to ids after compiling (never by position)."""

    base_body: str
    free_joint: str
    leg_joints: dict[str, tuple[str, str, str]]
    actuators: dict[str, tuple[str, str, str]]
    foot_sites: dict[str, str]
    foot_geoms: dict[str, str]
    shin_geoms: dict[str, str]
    trunk_geoms: tuple[str, ...]
    imu_site: str
    foot_force_sensors: dict[str, str]  # contact sensors: net contact force on each foot geom, world frame
    trunk_contact_sensor: str  # contact sensor: number of contacts on the trunk body's geoms
    visual_geoms: tuple[str, ...] = ()  # visual-only geoms (ROBOT_VISUAL_GEOM_GROUP), empty without visuals


_CONTACT_DATA_FOUND = 1  # contact sensor "data" bit: found (the number of matching contacts)
_CONTACT_DATA_FORCE = 2  # contact sensor "data" bit: force (MuJoCo's mjtConDataField order: found, force, ...)
_CONTACT_REDUCE_NETFORCE = 3  # contact sensor "reduce": none, mindist, maxforce, netforce


def _quat(rot: np.ndarray) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(rot).reshape(9))
    return q


def _fullinertia(inertia: np.ndarray) -> list[float]:
    return [inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1], inertia[0, 2], inertia[1, 2]]


class _Merged:
    """Mass properties and attachments of one MuJoCo body: a URDF link plus links fixed to it."""

    def __init__(self) -> None:
        self.parts: list[tuple[float, np.ndarray, np.ndarray]] = []  # (mass, com (3,), inertia (3,3))
        self.frames: list[tuple[str, np.ndarray, np.ndarray]] = []  # (link name, pos, rot) in body frame
        self.named_link: str | None = None

    def mass_properties(self) -> tuple[float, np.ndarray, np.ndarray]:
        m = sum(p[0] for p in self.parts)
        com = sum(p[0] * p[1] for p in self.parts) / m
        inertia = np.zeros((3, 3))
        for mi, ci, ii in self.parts:
            d = ci - com
            inertia += ii + mi * (d @ d * np.eye(3) - np.outer(d, d))  # parallel-axis theorem
        return m, com, inertia


def _collect(desc: RobotDescription, link: str, pos: np.ndarray, rot: np.ndarray, merged: _Merged) -> list:
    """Merge ``link`` (placed at pos, rot in the body frame) and its fixed descendants; return moving joints."""
    info = desc.links[link]
    if info.mass > 0:
        merged.parts.append((info.mass, pos + rot @ info.com, rot @ info.inertia @ rot.T))
        if merged.named_link is None and info.mass > 1e-3:
            merged.named_link = link
    merged.frames.append((link, pos, rot))
    moving = []
    for j in desc.children(link):
        if j.kind == "fixed":
            moving += _collect(desc, j.child, pos + rot @ j.pos, rot @ j.rot, merged)
        else:
            moving.append((j, pos, rot))
    return moving


def _size_scale(desc: RobotDescription) -> float:
    """A robot's thigh over HyQ's (1 for HyQ): the scale of the stand-in shapes of meshes MuJoCo cannot read."""
    poses = zero_poses(desc.root_link, desc.joints)
    names = desc.leg_joint_names["LF"]
    hfe, kfe = (poses[desc.joints[n].child][0] for n in names[1:])
    s = float(np.linalg.norm(kfe - hfe)) / _HYQ_THIGH_M
    return 1.0 if abs(s - 1.0) < 1e-9 else s


def _add_collisions(body, desc: RobotDescription, merged: _Merged, moving: list, is_root: bool) -> list[str]:
    names = []
    scale = _size_scale(desc)
    thighs = {desc.joints[leg[1]].child for leg in desc.leg_joint_names.values()}
    shanks = {desc.joints[names[2]].child: desc.foot_link_names[leg] for leg, names in desc.leg_joint_names.items()}
    frames = {link: (pos, rot) for link, pos, rot in merged.frames}
    for link, pos, rot in merged.frames:
        for k, col in enumerate(desc.links[link].collisions):
            g_pos, g_rot = pos + rot @ col.pos, rot @ col.rot
            name = f"{link}" if k == 0 else f"{link}_{k}"
            kids = [j for j in desc.children(link) if j.kind != "fixed"]
            shank_to_foot = link in shanks and shanks[link] in frames
            if col.kind not in ("sphere", "cylinder", "box") and not (is_root and link == merged.named_link):
                if not kids and not shank_to_foot:
                    continue  # a mesh with nothing to span: no collision shape
            geom = body.add_geom(name=name)
            if col.kind == "sphere":
                geom.type = mujoco.mjtGeom.mjGEOM_SPHERE
                geom.size = [col.size[0], 0, 0]
            elif col.kind == "cylinder":
                geom.type = mujoco.mjtGeom.mjGEOM_CYLINDER
                geom.size = [col.size[0], col.size[1] / 2, 0]
            elif col.kind == "box":
                geom.type = mujoco.mjtGeom.mjGEOM_BOX
                geom.size = [s / 2 for s in col.size]
            elif is_root and link == merged.named_link:
                hips = np.array([p + r @ j.pos for j, p, r in moving])
                half = [
                    np.abs(hips[:, 0]).max() + _TRUNK_MARGIN_X * scale,
                    np.abs(hips[:, 1]).max() - _HIP_CAPSULE_RADIUS * scale,
                    _TRUNK_HALF_HEIGHT * scale,
                ]
                geom.type = mujoco.mjtGeom.mjGEOM_BOX
                geom.size = half
                g_pos, g_rot = pos, rot
            else:
                # A mesh MuJoCo cannot read: a capsule from the link origin to its moving child joint (a
                # shank's: to its foot, as thin as HyQ's shin).
                if kids:
                    end = pos + rot @ kids[0].pos
                    radius = (_THIGH_CAPSULE_RADIUS if link in thighs else _HIP_CAPSULE_RADIUS) * scale
                else:
                    end = frames[shanks[link]][0]
                    radius = _SHIN_CAPSULE_RADIUS * scale
                geom.type = mujoco.mjtGeom.mjGEOM_CAPSULE
                geom.fromto = np.concatenate([pos, end])
                geom.size = [radius, 0, 0]
                names.append(name)
                _style(geom)
                continue
            geom.pos = g_pos
            geom.quat = _quat(g_rot)
            names.append(name)
            _style(geom)
    return names


class _Visuals:
    """Adds a URDF link's visual elements to its MuJoCo body as visual-only geoms; each mesh file (and scale)
    becomes MuJoCo meshes once, shared by the links that show it (HyQ's four legs)."""

    def __init__(self, spec: mujoco.MjSpec) -> None:
        self.spec = spec
        self.meshes: dict[tuple, list[tuple[str, tuple | None]]] = {}  # (path, scale) -> [(mesh name, rgba)]
        self.names: list[str] = []
        self.missing = 0  # visual elements that could not be built

    def add(self, body, link: str, visuals: tuple[VisualInfo, ...], pos: np.ndarray, rot: np.ndarray) -> None:
        for k, vis in enumerate(visuals):
            g_pos, g_quat = pos + rot @ vis.pos, _quat(rot @ vis.rot)
            shapes = self._shapes(vis)
            if shapes is None:
                self.missing += 1
                continue
            for i, (kind, size, mesh, rgba) in enumerate(shapes):
                name = f"{link}_visual{k}" + (f"_{i}" if len(shapes) > 1 else "")
                geom = body.add_geom(name=name, type=kind, pos=g_pos, quat=g_quat)
                if mesh:
                    geom.meshname = mesh
                else:
                    geom.size = size
                geom.contype = geom.conaffinity = 0
                geom.group = ROBOT_VISUAL_GEOM_GROUP
                geom.mass = 0.0
                geom.rgba = list(vis.rgba or rgba or _DEFAULT_VISUAL_RGBA)  # the URDF's colour first
                self.names.append(name)

    def _shapes(self, vis: VisualInfo) -> list[tuple] | None:
        """[(geom type, size, mesh name, the file's rgba)] for one visual element; None: not buildable."""
        if vis.kind == "sphere":
            return [(mujoco.mjtGeom.mjGEOM_SPHERE, [vis.size[0], 0, 0], "", None)]
        if vis.kind == "cylinder":
            return [(mujoco.mjtGeom.mjGEOM_CYLINDER, [vis.size[0], vis.size[1] / 2, 0], "", None)]
        if vis.kind == "box":
            return [(mujoco.mjtGeom.mjGEOM_BOX, [s / 2 for s in vis.size], "", None)]
        if vis.mesh_path is None:
            return None  # the URI resolved to no file (description.py warned)
        key = (str(vis.mesh_path), tuple(vis.scale))
        if key not in self.meshes:
            try:
                parts = load_visual_mesh(vis.mesh_path, vis.scale)
            except ConfigError as exc:
                log.warning("%s: drawn with the collision shapes", exc)
                return None
            entries = []
            for i, part in enumerate(parts):
                mesh = self.spec.add_mesh(name=f"visual_{len(self.meshes)}_{vis.mesh_path.stem}_{i}")
                mesh.uservert = part.vertices.ravel()
                mesh.userface = part.faces.ravel()
                mesh.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL  # open and flat parts too; never used
                entries.append((mesh.name, part.rgba))
            self.meshes[key] = entries
        return [(mujoco.mjtGeom.mjGEOM_MESH, None, name, rgba) for name, rgba in self.meshes[key]]


def _style(geom) -> None:
    geom.contype = ROBOT_CONTYPE
    geom.conaffinity = ROBOT_CONAFFINITY
    geom.friction = list(ROBOT_FRICTION)
    geom.condim = 3
    geom.rgba = [0.82, 0.83, 0.86, 1.0]


def add_robot(spec: mujoco.MjSpec, desc: RobotDescription, visuals: bool = True) -> MjRobotNames:
    """Add ``desc`` under ``spec.worldbody`` with a free joint at the world origin; return its element names.

    Every moving URDF joint gets a torque motor (gear 1) whose control and force range is the URDF effort.
    ``visuals``: add the URDF's visual shapes as visual-only geoms (the physics is the same either way).
    """
    spec.compiler.degree = False  # joint ranges (and any Euler angles in this spec) are in radians
    sites: dict[str, str] = {}
    joint_to_actuator: dict[str, str] = {}
    all_geoms: dict[str, list[str]] = {}
    foot_offsets = {  # foot link -> its contact sphere's centre, where that is off the link's origin
        desc.foot_link_names[leg]: np.asarray(off, dtype=float) for leg, off in desc.foot_offsets.items() if np.any(off)
    }
    shown = _Visuals(spec)

    def build(parent, link: str, joint, pos: np.ndarray, rot: np.ndarray) -> None:
        merged = _Merged()
        moving = _collect(desc, link, np.zeros(3), np.eye(3), merged)
        name = merged.named_link or link
        body = parent.add_body(name=name, pos=pos, quat=_quat(rot))
        m, com, inertia = merged.mass_properties()
        body.mass = m
        body.ipos = com
        body.fullinertia = _fullinertia(inertia)
        body.explicitinertial = True
        if joint is None:
            body.add_freejoint(name="root")
        else:
            j = body.add_joint(name=joint.name)
            j.type = mujoco.mjtJoint.mjJNT_HINGE
            j.axis = joint.axis
            j.range = [joint.lower, joint.upper]
            j.limited = mujoco.mjtLimited.mjLIMITED_TRUE
            j.damping = [joint.damping, 0.0, 0.0]  # MuJoCo 4: (linear, quadratic, cubic) coefficients
            j.actfrcrange = [-joint.effort, joint.effort]
            j.actfrclimited = mujoco.mjtLimited.mjLIMITED_TRUE
            act = spec.add_actuator(name=joint.name, target=joint.name)
            act.trntype = mujoco.mjtTrn.mjTRN_JOINT
            act.gear = [1, 0, 0, 0, 0, 0]
            act.ctrlrange = [-joint.effort, joint.effort]
            act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
            joint_to_actuator[joint.name] = joint.name
        all_geoms[name] = _add_collisions(body, desc, merged, moving, joint is None)
        if visuals:
            for flink, fpos, frot in merged.frames:
                shown.add(body, flink, desc.links[flink].visuals, fpos, frot)
        for flink, fpos, frot in merged.frames[1:]:
            body.add_site(name=flink, pos=fpos, quat=_quat(frot), size=[0.01, 0, 0], rgba=[0, 0, 0, 0])
            sites[flink] = name
            offset = foot_offsets.get(flink)
            if offset is not None:  # the foot point: the contact sphere's centre (the controller's foot frame)
                body.add_site(name=f"{flink}_contact", pos=fpos + frot @ offset, size=[0.01, 0, 0], rgba=[0, 0, 0, 0])
        for j, jpos, jrot in moving:
            build(body, j.child, j, jpos + jrot @ j.pos, jrot @ j.rot)

    build(spec.worldbody, desc.root_link, None, np.zeros(3), np.eye(3))
    if shown.names and not shown.missing:  # the robot is drawn as it looks: its collision shapes hidden
        for geom_names in all_geoms.values():
            for g in geom_names:
                spec.geom(g).group = ROBOT_COLLISION_GEOM_GROUP
    base = next(iter(all_geoms))
    imu = next((s for s in sites if "imu" in s), None)
    if imu is None:
        spec.body(base).add_site(name="imu", size=[0.01, 0, 0])
        imu = "imu"
    feet = desc.foot_link_names
    shin = {leg: sites[feet[leg]] for leg in LEGS}
    force_sensors = {}
    for leg in LEGS:
        # MuJoCo's contact sensor, reduced to the net force in world axes (the sum over the foot's contacts,
        # as mj_contactForce gives them), computed in C at every step instead of in Python from the list
        sensor = spec.add_sensor(
            name=f"{feet[leg]}_contact_force",
            type=mujoco.mjtSensor.mjSENS_CONTACT,
            objtype=mujoco.mjtObj.mjOBJ_GEOM,
            objname=feet[leg],
        )
        sensor.intprm[:3] = [_CONTACT_DATA_FORCE, _CONTACT_REDUCE_NETFORCE, 1]
        force_sensors[leg] = sensor.name
    trunk_sensor = spec.add_sensor(
        name=f"{base}_contacts", type=mujoco.mjtSensor.mjSENS_CONTACT, objtype=mujoco.mjtObj.mjOBJ_BODY, objname=base
    )
    trunk_sensor.intprm[:3] = [_CONTACT_DATA_FOUND, 0, 1]
    return MjRobotNames(
        base_body=base,
        free_joint="root",
        leg_joints=dict(desc.leg_joint_names),
        actuators={leg: tuple(joint_to_actuator[j] for j in desc.leg_joint_names[leg]) for leg in LEGS},
        foot_sites={leg: f"{feet[leg]}_contact" if feet[leg] in foot_offsets else feet[leg] for leg in LEGS},
        foot_geoms={leg: feet[leg] for leg in LEGS},
        shin_geoms={leg: shin[leg] for leg in LEGS},
        trunk_geoms=tuple(all_geoms[base]),
        imu_site=imu,
        foot_force_sensors=force_sensors,
        trunk_contact_sensor=trunk_sensor.name,
        visual_geoms=tuple(shown.names),
    )
