"""Disturbances that are bodies in the MuJoCo world, not forces: a cart on a rope and a load on a pulley.

Both hang on the trunk by a rope: a spatial tendon from a site at ``attach_in_base`` on the trunk, **limited**
to the range [0, L]. MuJoCo's tendon limit is a unilateral constraint: it acts only when the tendon is longer
than L and then only pulls (its force is >= 0), so the rope goes slack when the cart runs ahead and tight when
the robot pulls; it is as stiff as MuJoCo's limit constraints (``solreflimit``), with no spring to tune
against the 1 ms step. (A tendon spring with a dead band ``springlength = [0, L]`` would also pull only, but
a stiff spring rings at the time step, and a tendon's damping acts on a slack rope too.) The rope's tension is
MuJoCo's own constraint force (softness :data:`ROPE_SOLREF`): the row of ``data.efc_force`` whose
``efc_type`` is a tendon limit of that tendon.

- :class:`CartBody` (``cart``): a box chassis on four wheels, a free body on the course behind the robot.
  Each wheel is a body on a hinge about the chassis' y axis with a sphere for contact (analytic sphere-box and
  sphere-plane collisions: robust on ramps) and a cylinder drawn. Rolling resistance: MuJoCo's rolling
  friction on the wheel contacts (condim 6; a Coulomb torque ``CART_ROLLING_FRICTION_M`` f_n, i.e. a
  resistance of 0.02 f_n at the wheel radius) plus viscous hinge damping (bearings). The rope runs from the
  trunk to a hook at the chassis' front, nearly tight at the start. Loads are dropped in at their times:
  each is a box body welded in the cart's tray, of negligible mass until its time, when its mass and inertia
  are set in ``model.body_mass`` / ``body_inertia`` (the load appears) and :func:`mujoco.mj_setConst`
  recomputes the model's derived constants (on a scratch ``MjData``, the state untouched). A load lands with
  the cart's velocity (momentum is not conserved by the change of mass: at the crawl's 0.1 m/s a 10 kg load
  adds 1 N s, against the rope's hundreds of N s per second). The cart does not collide with the robot (the
  rope is their only interaction), only with the terrain.
- :class:`PulleyBody` (``pulley``): the rope runs horizontally back from the trunk to a fixed pulley behind
  the robot, up a post to a second fixed pulley, down to a moving pulley on the load and up again to an anchor
  beside the second pulley. A spatial tendon through sites is a frictionless rope over pulleys (one tension
  along its whole path), so the site on the load is the moving pulley: the load hangs on two nearly vertical
  strands and the robot feels ``m g / (2 cos a)`` (a: the strands' small angle from the vertical) pulling
  backwards, 75 N for 15 kg. The load slides on a vertical joint (a guided weight) and rests on its lower
  limit, the floor, until the rope lifts it; it rises half as far as the robot walks.

Every body reports the force its rope puts on the trunk (:meth:`RopeBody.force_on_trunk`), from MuJoCo's
constraint force and the sites' positions of the same step.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from quadcrawl.sim.scenario import Cart, Disturbance, Pulley

__all__ = [
    "CART_ROLLING_FRICTION_M",
    "CartBody",
    "PulleyBody",
    "RopeBody",
    "StartPose",
    "add_disturbance_bodies",
]

# -- the cart (our choices: a garden-cart size) --------------------------------------------------------
CART_HALF_SIZE = (0.35, 0.25, 0.06)  # [m] chassis box half extents (x, y, z)
CART_WHEEL_RADIUS = 0.12  # [m]
CART_WHEEL_WIDTH = 0.05  # [m] (drawn)
CART_WHEEL_X = 0.25  # [m] axles at +-this along the chassis x
CART_WHEEL_Y = 0.30  # [m] wheels at +-this along the chassis y (outside the chassis)
CART_WHEEL_MASS_FRACTION = 0.04  # each wheel's share of the cart's mass [-]
CART_ROLLING_FRICTION_M = 0.0024  # [m] MuJoCo rolling friction: 0.02 of the wheel's load at its 0.12 m radius
CART_WHEEL_DAMPING = 0.07  # [N m s/rad] each hinge: about 0.5 N of drag per wheel at 0.1 m/s
CART_FRICTION = 0.8  # sliding friction of the wheels [-]
CART_CLEARANCE_M = 0.10  # [m] chassis centre above the axles: its bottom 0.16 m above the ground, clear of a
# 22 deg crest between the axles (0.25 m tan 22 = 0.10 m)
CART_HOOK_HEIGHT = 0.20  # [m] the rope's hook above the chassis' top, at its front (a handle)
CART_START_SLACK_M = 0.02  # [m] the rope is this much short of tight at the start
CART_CONTYPE = 4  # collides with the terrain (conaffinity 1), never with the robot (contype 2)
CART_CONAFFINITY = 1
LOAD_PLACEHOLDER_KG = 1e-6  # [kg] a load before its time (MuJoCo wants a positive mass)
LOAD_DENSITY = 1000.0  # [kg/m^3] the drawn size of a load (a cube of water)

# -- the pulley (our choices) --------------------------------------------------------------------------
PULLEY_BEHIND_M = 1.0  # [m] the first fixed pulley behind the attachment point, at its height
PULLEY_TOP_HEIGHT = 2.6  # [m] the second fixed pulley (and the anchor) above the ground
PULLEY_STRAND_GAP = 0.12  # [m] horizontal gap between the two strands that hold the moving pulley
PULLEY_LOAD_HALF = 0.10  # [m] half size of the load's cube (drawn)

ROPE_SOLREF = (0.02, 1.0)  # the rope's limit: time constant [s] and damping ratio (MuJoCo's default). It stretches
# about 1.5 % under the cart's pull, as a real rope does; a stiffer 5 ms made the snap when the rope goes taut
# behind a coasting cart 900 N instead of 250 N (measured on the wheelbarrow's first 30 s)
ROPE_WIDTH = 0.006  # [m] drawn
ROPE_RGBA = (0.85, 0.75, 0.45, 1.0)
_GEOM_GROUP = 2  # the bodies' geoms: drawn by default (groups 0-2), apart from the terrain and robot (group 0)


@dataclass(frozen=True)
class StartPose:
    """The robot's base at the start: position (3,) [m] and yaw [rad]."""

    position: NDArray[np.float64]
    yaw: float

    @property
    def rotation(self) -> NDArray[np.float64]:
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    def point(self, in_base: tuple[float, float, float]) -> NDArray[np.float64]:
        return self.position + self.rotation @ np.asarray(in_base, dtype=float)


def _style(geom, rgba, collide: bool) -> None:
    geom.rgba = list(rgba)
    geom.group = _GEOM_GROUP
    if collide:
        geom.contype = CART_CONTYPE
        geom.conaffinity = CART_CONAFFINITY
    else:
        geom.contype = 0
        geom.conaffinity = 0


def _add_rope(spec: mujoco.MjSpec, name: str, sites: list[str], length: float) -> None:
    tendon = spec.add_tendon(name=name)
    tendon.limited = mujoco.mjtLimited.mjLIMITED_TRUE
    tendon.range = [0.0, length]
    tendon.solref_limit = list(ROPE_SOLREF)
    tendon.width = ROPE_WIDTH
    tendon.rgba = list(ROPE_RGBA)
    for s in sites:
        tendon.wrap_site(s)


def _box_inertia(mass: float, half: NDArray[np.float64]) -> NDArray[np.float64]:
    a, b, c = (2 * half) ** 2
    return mass / 12.0 * np.array([b + c, a + c, a + b])


class RopeBody:
    """A body on a rope tied to the trunk. ``name``: a prefix of its elements; ``index``: its item in the
    scenario's ``disturbance`` list. :meth:`bind` resolves names to ids after compiling."""

    def __init__(self, name: str, index: int, attach_in_base: tuple[float, float, float]) -> None:
        self.name = name
        self.index = index
        self.attach_in_base = np.asarray(attach_in_base, dtype=float)
        self.attach_site = f"{name}/attach"
        self.next_site = ""  # the rope's next site after the attachment (its direction at the trunk)
        self.tendon = f"{name}/rope"
        self.rope_length_m = 0.0

    def bind(self, model: mujoco.MjModel) -> None:
        """Resolve the element names in the compiled ``model``."""
        self._tendon_id = model.tendon(self.tendon).id
        self._attach_id = model.site(self.attach_site).id
        self._next_id = model.site(self.next_site).id

    def before_step(self, model: mujoco.MjModel, data: mujoco.MjData, t: float) -> None:
        """Whatever changes at time t [s] before the physics step (loads dropped in)."""

    def tension(self, data: mujoco.MjData) -> float:
        """The rope's tension [N] (>= 0) in the last step: MuJoCo's constraint force of the tendon limit."""
        nefc = data.nefc
        rows = np.flatnonzero(
            (data.efc_type[:nefc] == mujoco.mjtConstraint.mjCNSTR_LIMIT_TENDON)
            & (data.efc_id[:nefc] == self._tendon_id)
        )
        return float(data.efc_force[rows].sum()) if rows.size else 0.0

    def force_on_trunk(self, data: mujoco.MjData) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(point (3,) [m], force (3,) [N]) the rope puts on the trunk in the last step, world frame: its
        tension along the rope from the attachment toward the next site (kinematics of the same step)."""
        p = data.site_xpos[self._attach_id].copy()
        d = data.site_xpos[self._next_id] - p
        n = float(np.linalg.norm(d))
        t = self.tension(data)
        if n < 1e-12 or t == 0.0:
            return p, np.zeros(3)
        return p, (t / n) * d

    def rope_length(self, data: mujoco.MjData) -> float:
        """The tendon's current length [m] (slack when shorter than :attr:`rope_length_m`)."""
        return float(data.ten_length[self._tendon_id])


class CartBody(RopeBody):
    """A :class:`~quadcrawl.sim.scenario.Cart` built into ``spec`` behind the robot at ``pose``.
    ``ground_height_at(x)`` [m] is the course's ground."""

    def __init__(
        self,
        spec: mujoco.MjSpec,
        item: Cart,
        index: int,
        trunk_body: str,
        pose: StartPose,
        ground_height_at: Callable[[float], float],
        rolling_friction_m: float = CART_ROLLING_FRICTION_M,
    ) -> None:
        super().__init__(f"cart{index}", index, item.attach_in_base)
        self.item = item
        self.rope_length_m = item.rope_length_m
        half = np.array(CART_HALF_SIZE)
        r = CART_WHEEL_RADIUS
        attach = pose.point(item.attach_in_base)
        spec.body(trunk_body).add_site(name=self.attach_site, pos=list(self.attach_in_base), size=[0.015, 0, 0])
        # the hook at the chassis' front (+x of the chassis, which faces the robot), above its top
        hook_local = np.array([half[0], 0.0, half[2] + CART_HOOK_HEIGHT])
        chassis_z_above_ground = r + CART_CLEARANCE_M  # chassis centre above the wheels' contact
        back = -pose.rotation[:, 0]  # behind the robot, horizontal
        # place the hook so that the rope is CART_START_SLACK_M short of tight
        reach = max(item.rope_length_m - CART_START_SLACK_M, 1e-3)
        hook_dz_guess = 0.0
        ground = float(ground_height_at(float(attach[0])))
        hook_z = ground + chassis_z_above_ground + hook_local[2]
        hook_dz_guess = attach[2] - hook_z
        horizontal = math.sqrt(max(reach**2 - hook_dz_guess**2, 0.0))
        hook_xy = attach[:2] + back[:2] * horizontal
        centre_xy = hook_xy + back[:2] * hook_local[0]
        ground_c = float(ground_height_at(float(centre_xy[0])))
        centre = np.array([centre_xy[0], centre_xy[1], ground_c + chassis_z_above_ground])
        self.start_centre = centre
        yaw = pose.yaw
        quat = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
        chassis = spec.worldbody.add_body(name=f"{self.name}/chassis", pos=list(centre), quat=quat)
        chassis.sleep = mujoco.mjtSleepPolicy.mjSLEEP_NEVER
        chassis.add_freejoint(name=f"{self.name}/free")
        m_wheel = CART_WHEEL_MASS_FRACTION * item.mass_kg
        m_chassis = item.mass_kg - 4 * m_wheel
        g = chassis.add_geom(name=f"{self.name}/tray", type=mujoco.mjtGeom.mjGEOM_BOX, size=list(half))
        g.mass = m_chassis
        _style(g, (0.55, 0.35, 0.2, 1.0), collide=True)
        g.friction = [CART_FRICTION, 0.005, 0.0001]
        handle = chassis.add_geom(
            name=f"{self.name}/handle",
            type=mujoco.mjtGeom.mjGEOM_CAPSULE,
            fromto=[half[0] - 0.05, 0.0, half[2], *hook_local],
            size=[0.015, 0, 0],
        )
        handle.mass = 0.0
        _style(handle, (0.3, 0.3, 0.3, 1.0), collide=False)
        chassis.add_site(name=f"{self.name}/hook", pos=list(hook_local), size=[0.015, 0, 0])
        self.next_site = f"{self.name}/hook"
        self.chassis = chassis.name
        for sx in (-1, 1):
            for sy in (-1, 1):
                tag = f"{'f' if sx > 0 else 'h'}{'l' if sy > 0 else 'r'}"
                wheel = chassis.add_body(
                    name=f"{self.name}/wheel_{tag}",
                    pos=[sx * CART_WHEEL_X, sy * CART_WHEEL_Y, r - chassis_z_above_ground],
                )
                j = wheel.add_joint(name=f"{self.name}/axle_{tag}", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 1, 0])
                j.damping = [CART_WHEEL_DAMPING, 0.0, 0.0]
                contact = wheel.add_geom(
                    name=f"{self.name}/tyre_{tag}", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[r, 0, 0]
                )
                contact.mass = m_wheel
                contact.condim = 6
                contact.friction = [CART_FRICTION, 0.005, rolling_friction_m]
                _style(contact, (0.1, 0.1, 0.1, 0.0), collide=True)
                drawn = wheel.add_geom(
                    name=f"{self.name}/rim_{tag}",
                    type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                    size=[r, CART_WHEEL_WIDTH / 2, 0],
                    quat=[math.sqrt(0.5), math.sqrt(0.5), 0.0, 0.0],
                )
                drawn.mass = 0.0
                _style(drawn, (0.15, 0.15, 0.15, 1.0), collide=False)
        # loads: boxes in the tray, side by side along x, of negligible mass until their time
        self.loads = [(float(t), float(kg)) for t, kg in item.loads]
        self.load_bodies: list[str] = []
        self._load_half: list[NDArray[np.float64]] = []
        n = len(self.loads)
        for k, (_t, kg) in enumerate(self.loads):
            side = (kg / LOAD_DENSITY) ** (1.0 / 3.0) / 2.0
            lhalf = np.array([min(side, half[0] / max(n, 1)), min(side, half[1]), side])
            lhalf[2] = kg / LOAD_DENSITY / (8 * lhalf[0] * lhalf[1]) / 2.0  # same volume in the tray's footprint
            x = -half[0] + (2 * k + 1) * half[0] / n
            body = chassis.add_body(name=f"{self.name}/load{k}", pos=[x, 0.0, half[2] + lhalf[2]])
            body.mass = LOAD_PLACEHOLDER_KG
            body.inertia = list(_box_inertia(LOAD_PLACEHOLDER_KG, lhalf))
            body.explicitinertial = True
            lg = body.add_geom(name=f"{self.name}/load{k}_box", type=mujoco.mjtGeom.mjGEOM_BOX, size=list(lhalf))
            lg.mass = 0.0
            _style(lg, (0.3, 0.45, 0.7, 0.0), collide=False)
            self.load_bodies.append(body.name)
            self._load_half.append(lhalf)
        _add_rope(spec, self.tendon, [self.attach_site, self.next_site], item.rope_length_m)
        self.reset()

    def bind(self, model: mujoco.MjModel) -> None:
        super().bind(model)
        self._load_ids = [model.body(b).id for b in self.load_bodies]
        self._load_geoms = [model.geom(f"{b}_box").id for b in self.load_bodies]
        self._scratch: mujoco.MjData | None = None

    def reset(self) -> None:
        """No load dropped yet (the model's masses are reset by :meth:`reset_model`)."""
        self.dropped = [False] * len(self.loads)

    def reset_model(self, model: mujoco.MjModel) -> None:
        """Take every load out again (masses back to the placeholder)."""
        for k, (bid, gid) in enumerate(zip(self._load_ids, self._load_geoms, strict=True)):
            model.body_mass[bid] = LOAD_PLACEHOLDER_KG
            model.body_inertia[bid] = _box_inertia(LOAD_PLACEHOLDER_KG, self._load_half[k])
            model.geom_rgba[gid, 3] = 0.0
        self.reset()
        if self.loads:
            self._set_const(model)

    def _set_const(self, model: mujoco.MjModel) -> None:
        if self._scratch is None:
            self._scratch = mujoco.MjData(model)
        mujoco.mj_setConst(model, self._scratch)

    def carried_mass(self) -> float:
        """The cart's mass now, with the loads dropped so far [kg]."""
        return self.item.mass_kg + sum(kg for (t, kg), d in zip(self.loads, self.dropped, strict=True) if d)

    def before_step(self, model: mujoco.MjModel, data: mujoco.MjData, t: float) -> None:
        changed = False
        for k, (t_load, kg) in enumerate(self.loads):
            if not self.dropped[k] and t >= t_load - 1e-9:
                bid = self._load_ids[k]
                model.body_mass[bid] = kg
                model.body_inertia[bid] = _box_inertia(kg, self._load_half[k])
                model.geom_rgba[self._load_geoms[k], 3] = 1.0
                self.dropped[k] = True
                changed = True
        if changed:
            self._set_const(model)


class PulleyBody(RopeBody):
    """A :class:`~quadcrawl.sim.scenario.Pulley` built into ``spec`` behind the robot at ``pose``."""

    def __init__(
        self,
        spec: mujoco.MjSpec,
        item: Pulley,
        index: int,
        trunk_body: str,
        pose: StartPose,
        ground_height_at: Callable[[float], float],
    ) -> None:
        super().__init__(f"pulley{index}", index, item.attach_in_base)
        self.item = item
        attach = pose.point(item.attach_in_base)
        back = -pose.rotation[:, 0]
        side = pose.rotation[:, 1]
        f1 = attach + back * PULLEY_BEHIND_M
        ground = float(ground_height_at(float(f1[0])))
        f2 = np.array([f1[0], f1[1], ground + PULLEY_TOP_HEIGHT])
        anchor = f2 + back * PULLEY_STRAND_GAP
        load_xy = (f2[:2] + anchor[:2]) / 2
        load_centre0 = np.array([load_xy[0], load_xy[1], ground + PULLEY_LOAD_HALF])
        hook_local = np.array([0.0, 0.0, PULLEY_LOAD_HALF])
        w = spec.worldbody
        spec.body(trunk_body).add_site(name=self.attach_site, pos=list(self.attach_in_base), size=[0.015, 0, 0])
        for name, pos in (("low", f1), ("top", f2), ("anchor", anchor)):
            w.add_site(name=f"{self.name}/{name}", pos=list(pos), size=[0.02, 0, 0], rgba=[0.3, 0.3, 0.3, 1])
        # the post and the pulley wheels, drawn only
        post = w.add_geom(
            name=f"{self.name}/post",
            type=mujoco.mjtGeom.mjGEOM_CAPSULE,
            fromto=[*(f1 - side * 0.06 + np.array([0, 0, ground - f1[2]])), *(f2 - side * 0.06)],
            size=[0.02, 0, 0],
        )
        _style(post, (0.4, 0.4, 0.4, 1.0), collide=False)
        for name, pos in (("wheel_low", f1), ("wheel_top", f2)):
            g = w.add_geom(
                name=f"{self.name}/{name}",
                type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                pos=list(pos),
                size=[0.04, 0.01, 0],
                quat=[math.sqrt(0.5), math.sqrt(0.5), 0.0, 0.0],
            )
            _style(g, (0.5, 0.5, 0.55, 1.0), collide=False)
        body = w.add_body(name=f"{self.name}/load", pos=list(load_centre0))
        body.sleep = mujoco.mjtSleepPolicy.mjSLEEP_NEVER
        j = body.add_joint(name=f"{self.name}/lift", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 0, 1])
        j.limited = mujoco.mjtLimited.mjLIMITED_TRUE
        j.range = [0.0, PULLEY_TOP_HEIGHT - 3 * PULLEY_LOAD_HALF - 0.2]
        g = body.add_geom(name=f"{self.name}/weight", type=mujoco.mjtGeom.mjGEOM_BOX, size=[PULLEY_LOAD_HALF] * 3)
        g.mass = item.mass_kg
        _style(g, (0.3, 0.45, 0.7, 1.0), collide=False)
        body.add_site(name=f"{self.name}/pulley", pos=list(hook_local), size=[0.03, 0, 0])
        self.load_body = body.name
        self.lift_joint = j.name
        self.next_site = f"{self.name}/low"
        sites = [self.attach_site, f"{self.name}/low", f"{self.name}/top", f"{self.name}/pulley", f"{self.name}/anchor"]
        hook0 = load_centre0 + hook_local
        points = [attach, f1, f2, hook0, anchor]
        length0 = float(sum(np.linalg.norm(b - a) for a, b in zip(points[:-1], points[1:], strict=True)))
        self.rope_length_m = length0 + item.slack_m
        _add_rope(spec, self.tendon, sites, self.rope_length_m)

    def bind(self, model: mujoco.MjModel) -> None:
        super().bind(model)
        self._lift_qpos = model.jnt_qposadr[model.joint(self.lift_joint).id]
        self._pulley_site = model.site(f"{self.name}/pulley").id
        self._top_site = model.site(f"{self.name}/top").id
        self._anchor_site = model.site(f"{self.name}/anchor").id

    def lift(self, data: mujoco.MjData) -> float:
        """How high the load has been lifted off the floor [m]."""
        return float(data.qpos[self._lift_qpos])

    def static_tension(self, model: mujoco.MjModel, data: mujoco.MjData) -> float:
        """The tension [N] that holds the load at rest where it hangs now: m g / (cos a1 + cos a2), a1, a2 the
        two strands' angles from the vertical (m g / 2 for vertical strands)."""
        p = data.site_xpos[self._pulley_site]
        cos_sum = 0.0
        for sid in (self._top_site, self._anchor_site):
            d = data.site_xpos[sid] - p
            cos_sum += d[2] / np.linalg.norm(d)
        return self.item.mass_kg * float(-model.opt.gravity[2]) / cos_sum


def add_disturbance_bodies(
    spec: mujoco.MjSpec,
    items: tuple[Disturbance, ...],
    trunk_body: str,
    pose: StartPose,
    ground_height_at: Callable[[float], float],
) -> list[RopeBody]:
    """Build every cart and pulley of ``items`` into ``spec``; returns them in the order of ``items``."""
    bodies: list[RopeBody] = []
    for i, item in enumerate(items):
        if isinstance(item, Cart):
            bodies.append(CartBody(spec, item, i, trunk_body, pose, ground_height_at))
        elif isinstance(item, Pulley):
            bodies.append(PulleyBody(spec, item, i, trunk_body, pose, ground_height_at))
    return bodies
