"""The controller's parameters for any robot: HyQ's, scaled to the robot's leg length and mass.

HyQ is the robot of record: :class:`~quadcrawl.config.ControllerParams`' defaults are its values. For another
robot they are scaled by dynamic similarity (equal Froude numbers, v^2 / (g L)): with the length ratio
``lambda = L / L_HyQ`` (L: thigh plus shank, in the leg's sagittal plane, from the URDF) and the mass ratio
``mu = m / m_HyQ`` (the URDF's total mass), a time scales by sqrt(lambda), so every parameter scales by its
unit:

=========================  ====================  ===========================================================
unit                       factor                e.g.
=========================  ====================  ===========================================================
m                          lambda                step lengths and heights, margins, reflex heights
s                          sqrt(lambda)          cycle time floor, load/unload time, reflex times
m/s                        sqrt(lambda)          transition and search speeds, slip speed
rad/s, 1/s                 1 / sqrt(lambda)      yaw-rate transition, observer bandwidths
N                          mu                    contact threshold, step-reflex force, GRF bounds
N/m, Ns/m                  mu / lambda,          the trunk's virtual-model CoM gains
                           mu / sqrt(lambda)
Nm/rad, Nms/rad            mu lambda,            joint impedance and trunk orientation gains (torques go
                           mu lambda^1.5         with m g L, inertias with m L^2)
rad, deg, counts, ratios   1                     postures' shape, friction, duty factor
=========================  ====================  ===========================================================

except the sensor and computer timings, which belong to the hardware (``trunk_rate_hz``, ``fault_timeout_s``,
``perception_quality.map_timeout_s``). The geometry comes from the robot's own legs instead of a scale
(:func:`nominal_stance`): the standing posture (each foot below its HFE joint at HyQ's share of the leg
length, as wide as HyQ's stance for the length between the hips, the knees bent the way the knee limits
allow or the robot's table says), the body height above the feet at that posture (HyQ's share of it), the
stance offset of eq. (12) and the reach of the searching leg (HyQ's share of the leg's longest reach).

HyQ itself gets the defaults unchanged (bit for bit).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from quadcrawl.config import ControllerParams, canonical_table
from quadcrawl.errors import ConfigError
from quadcrawl.robot.description import LEGS, load_description
from quadcrawl.robot.model import LegKinematics, RobotModel
from quadcrawl.schema import ErrorFactory, Schema, from_table

__all__ = [
    "NominalStance",
    "RobotScale",
    "controller_defaults",
    "controller_params",
    "is_reference",
    "nominal_stance",
    "robot_scale",
    "scale_params",
]

# hardware timings: not scaled with the robot's size
_NOT_SCALED = frozenset({"trunk_rate_hz", "fault_timeout_s", "map_timeout_s"})


@dataclass(frozen=True)
class RobotScale:
    """lambda = L / L_HyQ and mu = m / m_HyQ, and the robot's own leg length [m] and mass [kg]."""

    length: float
    mass: float
    leg_length_m: float
    mass_kg: float

    def factor(self, unit: str | None) -> float:
        """The factor of a parameter in ``unit`` (module table); 1 for units that do not scale."""
        lam, mu = self.length, self.mass
        tau = math.sqrt(lam)
        return {
            "m": lam,
            "s": tau,
            "m/s": lam / tau,
            "rad/s": 1.0 / tau,
            "1/s": 1.0 / tau,
            "1/m": 1.0 / lam,
            "N": mu,
            "N/m": mu / lam,
            "Ns/m": mu / tau,
            "Nm/rad": mu * lam,
            "Nms/rad": mu * lam * tau,
        }.get(unit or "", 1.0)


def _zero_geometry(robot: RobotModel) -> dict[str, np.ndarray]:
    """Joint origins (4, 3, 3) (HAA, HFE, KFE of each leg) and feet (4, 3) [m] in the base frame, every joint at
    zero."""
    data = robot.model.createData()
    q = robot.q_pin(np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]), np.zeros(12))
    pin.framesForwardKinematics(robot.model, data, q)
    ids = [[robot.model.getJointId(n) for n in robot.joint_names[3 * i : 3 * i + 3]] for i in range(4)]
    joints = np.array([[data.oMi[j].translation for j in leg] for leg in ids])
    feet = np.array([data.oMf[int(f)].translation for f in robot.foot_frame_ids])
    return {"joints": joints, "feet": feet}


def leg_length(robot: RobotModel) -> float:
    """L [m]: thigh (HFE to KFE) plus shank (KFE to the foot point), in the sagittal (x, z) plane, mean of the
    legs."""
    g = _zero_geometry(robot)
    j, f = g["joints"], g["feet"]
    thigh = np.linalg.norm((j[:, 2] - j[:, 1])[:, [0, 2]], axis=1)
    shank = np.linalg.norm((f - j[:, 2])[:, [0, 2]], axis=1)
    return float(np.mean(thigh + shank))


@functools.cache
def _hyq() -> tuple[RobotModel, dict[str, float]]:
    """HyQ's model and the shares of its stance that other robots copy (from its URDF and its defaults)."""
    robot = RobotModel(load_description("hyq"))
    p = ControllerParams()
    posture = robot.posture(p.posture_front, p.posture_hind)
    kin = LegKinematics(robot)
    feet = kin.foot_positions(posture)
    g = _zero_geometry(robot)
    hfe = g["joints"][:, 1]
    L = leg_length(robot)
    x_spread = float(hfe[:2, 0].mean() - hfe[2:, 0].mean())
    shares = {
        "leg_length": L,
        "mass": robot.mass,
        # the foot's distance from its HAA joint standing, per the leg's reach
        "extension": float(np.mean(np.linalg.norm(feet - g["joints"][:, 0], axis=1))) / _reach(robot, g),
        "width": float(feet[[0, 2], 1].mean() - feet[[1, 3], 1].mean()) / x_spread,  # stance width per hip spread
        "half_width": float(np.abs(feet[:, 1]).mean()),  # [m] the feet's distance from the sagittal plane
        "body": p.body_height_m / _com_height(robot, posture, feet),  # body height per standing CoM height
        "reach": p.leg_reach_m / _reach(robot, g),
        "reflex_margin": p.height_reflex.margin_m / _reach(robot, g),
    }
    return robot, shares


def _com_height(robot: RobotModel, posture: np.ndarray, feet: np.ndarray) -> float:
    data = robot.model.createData()
    com = pin.centerOfMass(robot.model, data, robot.q_pin(np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]), posture))
    return float(com[2] - feet[:, 2].mean())


def _reach(robot: RobotModel, g: dict[str, np.ndarray]) -> float:
    """The longest HAA-to-foot distance of the legs, their knees as straight as the limits let them (mean)."""
    q = np.zeros(12)
    q[2::3] = np.clip(0.0, robot.joint_lower[2::3], robot.joint_upper[2::3])
    feet = LegKinematics(robot).foot_positions(q)
    return float(np.mean(np.linalg.norm(feet - g["joints"][:, 0], axis=1)))


def is_reference(robot: RobotModel) -> bool:
    """Whether ``robot`` is HyQ itself (the built-in), whose parameters are the defaults."""
    return robot.desc.name == "hyq" and robot.desc.urdf_path == load_description("hyq").urdf_path


def robot_scale(robot: RobotModel) -> RobotScale:
    """The robot's length and mass ratios to HyQ."""
    _, ref = _hyq()
    L = leg_length(robot)
    if is_reference(robot):
        return RobotScale(1.0, 1.0, L, robot.mass)
    return RobotScale(L / ref["leg_length"], robot.mass / ref["mass"], L, robot.mass)


@dataclass(frozen=True)
class NominalStance:
    """A robot's standing posture (front and hind (HAA, HFE, KFE) [rad]) and what follows from it."""

    posture_front: tuple[float, float, float]
    posture_hind: tuple[float, float, float]
    body_height_m: float  # h_r: HyQ's share of the CoM height above the feet at that posture
    stance_offset_y_m: float  # off_y of eq. (12): the feet's lateral distance from their hips
    leg_reach_m: float  # HyQ's share of the longest HAA-to-foot distance
    height_reflex_margin_m: float  # HyQ's share of it, too


def _kfe_sign(robot: RobotModel, leg: int) -> int | None:
    lo, hi = robot.joint_lower[3 * leg + 2], robot.joint_upper[3 * leg + 2]
    if hi <= 0.0:
        return -1
    if lo >= 0.0:
        return 1
    return None


def _knee_direction(knee: np.ndarray, hfe: np.ndarray, foot: np.ndarray) -> str:
    """ "forward" when the knee lies ahead of the line from the HFE joint to the foot (seen from the side)."""
    d = foot[[0, 2]] - hfe[[0, 2]]
    k = knee[[0, 2]] - hfe[[0, 2]]
    # the side of the knee: the cross product's sign, the line pointing down
    return "forward" if d[0] * k[1] - d[1] * k[0] > 0.0 else "backward"


def nominal_stance(robot: RobotModel, scale: RobotScale | None = None) -> NominalStance:
    """The standing posture of ``robot`` (see the module docstring), by inverse kinematics from its URDF.

    Raises ConfigError naming ``robot.knees`` when the knee limits allow both bends and the robot's table
    gives no direction."""
    _, ref = _hyq()
    scale = scale or robot_scale(robot)
    desc = robot.desc
    g = _zero_geometry(robot)
    hfe, feet0 = g["joints"][:, 1], g["feet"]
    x_spread = float(hfe[:2, 0].mean() - hfe[2:, 0].mean())
    side = np.array([1.0, -1.0, 1.0, -1.0])
    # as wide as HyQ's stance for the hip spread and for the leg length, at least as wide as the legs hang
    half_width = max(ref["width"] * x_spread / 2.0, ref["half_width"] * scale.length, float(np.abs(feet0[:, 1]).min()))
    reach = _reach(robot, g)
    haa = g["joints"][:, 0]
    # below the HFE joint, as wide as HyQ's stance, as far from the HAA joint as HyQ's feet (per reach)
    dx, dy = hfe[:, 0] - haa[:, 0], side * half_width - haa[:, 1]
    dz2 = (ref["extension"] * reach) ** 2 - dx**2 - dy**2
    if np.any(dz2 <= 0.0):
        raise ConfigError(f"robot {desc.name!r}: the legs are too short for a stance as wide as HyQ's")
    target = np.column_stack([hfe[:, 0], side * half_width, haa[:, 2] - np.sqrt(dz2)])
    wanted: list[str | None] = []
    for i in range(4):
        direction = desc.knees[0 if i < 2 else 1] if desc.knees is not None else None
        if direction is None and _kfe_sign(robot, i) is None:
            raise ConfigError(
                f"robot.knees: cannot be derived for {desc.name!r}: the knee limits of {LEGS[i]} "
                f"[{robot.joint_lower[3 * i + 2]:.2f}, {robot.joint_upper[3 * i + 2]:.2f}] rad allow both bends; "
                "give knees = { front = 'forward'|'backward', hind = 'forward'|'backward' }"
            )
        wanted.append(direction)
    kin = LegKinematics(robot, max_iter=100)
    best: dict[int, np.ndarray] = {}
    for s_kfe in (1.0, -1.0):
        for s_hfe in (1.0, -1.0):
            seed = np.tile([0.0, -s_kfe * s_hfe * 0.6, s_kfe * 1.2], 4)
            res = kin.inverse(target, seed)
            feet = kin.foot_positions(res.q)
            knees = _knee_points(robot, res.q)
            for i in range(4):
                if i in best or not res.converged[i]:
                    continue
                q_leg = res.q[3 * i : 3 * i + 3]
                sign = _kfe_sign(robot, i)
                if wanted[i] is not None:
                    ok = _knee_direction(knees[i], hfe[i], feet[i]) == wanted[i]
                else:
                    ok = np.sign(q_leg[2]) == sign
                if ok and abs(q_leg[2]) > 0.1:
                    best[i] = q_leg.copy()
    missing = [LEGS[i] for i in range(4) if i not in best]
    if missing:
        raise ConfigError(
            f"robot {desc.name!r}: no standing posture found for {missing} (feet {ref['extension'] * reach:.3f} m "
            "from the HAA joints, within the joint limits)"
        )
    posture = np.concatenate([best[i] for i in range(4)])
    mirrored = robot.posture(best[0], best[2])
    for i in (1, 3):
        if not np.allclose(posture[3 * i : 3 * i + 3], mirrored[3 * i : 3 * i + 3], atol=1e-3):
            raise ConfigError(
                f"robot {desc.name!r}: the {LEGS[i]} leg does not stand as the mirror image of {LEGS[i - 1]} "
                f"({posture[3 * i : 3 * i + 3].round(3).tolist()} against "
                f"{mirrored[3 * i : 3 * i + 3].round(3).tolist()})"
            )
    posture = mirrored
    feet = kin.foot_positions(posture)
    hips = robot.hips_in_base
    return NominalStance(
        posture_front=tuple(float(v) for v in best[0]),  # type: ignore[arg-type]
        posture_hind=tuple(float(v) for v in best[2]),  # type: ignore[arg-type]
        body_height_m=ref["body"] * _com_height(robot, posture, feet),
        stance_offset_y_m=float(np.mean(np.abs(feet[:, 1] - hips[:, 1]))),
        leg_reach_m=ref["reach"] * reach,
        height_reflex_margin_m=ref["reflex_margin"] * reach,
    )


def _knee_points(robot: RobotModel, q: np.ndarray) -> np.ndarray:
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, robot.q_pin(np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]), q))
    return np.array([data.oMi[robot.model.getJointId(robot.joint_names[3 * i + 2])].translation for i in range(4)])


def scale_params(params: Schema, scale: RobotScale) -> Any:
    """``params`` (a schema instance) with every number scaled by its unit's factor (nested groups too)."""
    from quadcrawl.schema import _schema_fields  # the fields' units: the schema's own table

    changes = {}
    for name, f in _schema_fields(type(params)).items():
        value = getattr(params, name)
        if isinstance(value, Schema):
            changes[name] = scale_params(value, scale)
            continue
        k = 1.0 if name in _NOT_SCALED else scale.factor(f.spec.unit)
        if k == 1.0 or isinstance(value, bool) or value is None:
            continue
        if isinstance(value, float):
            changes[name] = value * k
        elif isinstance(value, tuple) and all(isinstance(v, float) for v in value):
            changes[name] = tuple(v * k for v in value)
    return dataclasses.replace(params, **changes) if changes else params


def controller_defaults(robot: RobotModel) -> ControllerParams:
    """The defaults of the controller for ``robot``: HyQ's own, or scaled and derived (module docstring)."""
    if is_reference(robot):
        return ControllerParams()
    scale = robot_scale(robot)
    stance = nominal_stance(robot, scale)
    p = scale_params(ControllerParams(), scale)
    stepping = dataclasses.replace(p.stepping, stance_offset_y_m=stance.stance_offset_y_m)
    return dataclasses.replace(
        p,
        posture_front=stance.posture_front,
        posture_hind=stance.posture_hind,
        body_height_m=stance.body_height_m,
        leg_reach_m=stance.leg_reach_m,
        stepping=stepping,
        height_reflex=dataclasses.replace(p.height_reflex, margin_m=stance.height_reflex_margin_m),
    )


def controller_params(
    robot: RobotModel,
    table: Mapping[str, Any] | None = None,
    *,
    path: str = "controller",
    error: ErrorFactory = ConfigError,
) -> ControllerParams:
    """The controller's parameters for ``robot``: :func:`controller_defaults` overridden by ``table`` (a
    scenario's ``controller`` table: what the user sets is taken as given, never scaled)."""
    base = controller_defaults(robot)
    if not table:
        return base
    return from_table(ControllerParams, canonical_table(table, path=path, error=error), path, error=error, base=base)
