"""The legs of a quadruped, read from its URDF's tree: which joints are HAA, HFE, KFE of LF, RF, LH, RH, and
which link is each foot.

A leg is a chain of three moving joints from the trunk to a foot: the first is its HAA, the second its HFE,
the third its KFE. The legs are named by where their first joint lies in the root frame with every joint at
zero (x > 0: front, y > 0: left). The foot of a leg, unless given, is the link below its KFE with a collision
sphere (the contact shape), else the leaf below its KFE farthest from it.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from quadcrawl.errors import ConfigError

__all__ = ["MOVING_JOINTS", "chain_to", "derive_legs", "zero_poses"]

MOVING_JOINTS = ("revolute", "continuous")
_LEGS = ("LF", "RF", "LH", "RH")


def zero_poses(root: str, joints: Mapping) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Every link's (position (3,), rotation (3, 3)) in the root frame with all joints at zero."""
    by_parent: dict[str, list] = {}
    for j in joints.values():
        by_parent.setdefault(j.parent, []).append(j)
    out = {root: (np.zeros(3), np.eye(3))}
    stack = [root]
    while stack:
        link = stack.pop()
        pos, rot = out[link]
        for j in by_parent.get(link, ()):
            out[j.child] = (pos + rot @ j.pos, rot @ j.rot)
            stack.append(j.child)
    return out


def chain_to(link: str, joints: Mapping) -> list:
    """The joints from the root down to ``link`` (root first)."""
    parent_joint = {j.child: j for j in joints.values()}
    out = []
    while link in parent_joint:
        j = parent_joint[link]
        out.append(j)
        link = j.parent
    return out[::-1]


def _moving(chain: list) -> list:
    return [j for j in chain if j.kind in MOVING_JOINTS]


def _auto_foot(kfe, links: Mapping, joints: Mapping, poses: dict) -> str | None:
    """The foot below ``kfe``: the link with a collision sphere, else the leaf farthest from the joint."""
    below, stack = [], [kfe.child]
    while stack:
        link = stack.pop()
        below.append(link)
        stack += [j.child for j in joints.values() if j.parent == link and j.kind not in MOVING_JOINTS]
    with_sphere = [n for n in below if any(c.kind == "sphere" for c in links[n].collisions)]
    if len(with_sphere) == 1:
        return with_sphere[0]
    leaves = [n for n in below if not any(j.parent == n for j in joints.values())]
    knee = poses[kfe.child][0]
    dist = {n: float(np.linalg.norm(poses[n][0] - knee)) for n in (with_sphere or leaves)}
    if not dist:
        return None
    best = max(dist.values())
    far = [n for n, d in dist.items() if d > best - 1e-6]
    return far[0] if len(far) == 1 else None


def derive_legs(
    path: Path,
    root: str,
    links: Mapping,
    joints: Mapping,
    feet: Mapping[str, str] | None = None,
    where: str = "robot",
) -> tuple[dict[str, tuple[str, str, str]], dict[str, str]]:
    """(leg -> (HAA, HFE, KFE) joint names, leg -> foot link) of the URDF at ``path``.

    ``feet`` (leg -> link) where the user gave them; else derived. Raises ConfigError naming ``where``'s key
    (``robot.feet``) when the legs cannot be told."""
    poses = zero_poses(root, joints)
    bad = [j.name for j in joints.values() if j.kind not in (*MOVING_JOINTS, "fixed")]
    if bad:
        raise ConfigError(f"{where}: URDF {path}: joints of kinds other than revolute and fixed: {bad}")
    if feet is not None:
        chains = {}
        for leg in _LEGS:
            link = feet[leg]
            if link not in links:
                raise ConfigError(f"{where}.feet.{leg}: {link!r} is no link of {path}")
            chains[leg] = _moving(chain_to(link, joints))
        foot_of = dict(feet)
    else:
        hips = [j for j in joints.values() if j.kind in MOVING_JOINTS and len(_moving(chain_to(j.child, joints))) == 1]
        if len(hips) != 4:
            raise ConfigError(
                f"{where}.feet: cannot be derived: {path} has {len(hips)} moving joints next to the trunk "
                f"({[j.name for j in hips]}), not 4; give feet = {{ LF = ..., RF = ..., LH = ..., RH = ... }}"
            )
        chains, foot_of = {}, {}
        for hip in hips:
            x, y = poses[hip.child][0][:2]
            leg = ("L" if y > 0 else "R") + ("F" if x > 0 else "H")
            if leg in chains or abs(x) < 1e-6 or abs(y) < 1e-6:
                raise ConfigError(
                    f"{where}.feet: cannot be derived: the hips of {path} do not lie one in each quadrant "
                    "(x front/hind, y left/right); give feet = { LF = ..., RF = ..., LH = ..., RH = ... }"
                )
            below = [j for j in joints.values() if j.kind in MOVING_JOINTS and hip in chain_to(j.child, joints)]
            kfe = [j for j in below if len(_moving(chain_to(j.child, joints))) == 3]
            if len(kfe) != 1 or any(len(_moving(chain_to(j.child, joints))) > 3 for j in below):
                raise ConfigError(
                    f"{where}: URDF {path}: the leg of {hip.name!r} is not a chain of three moving joints "
                    f"({[j.name for j in below]})"
                )
            foot = _auto_foot(kfe[0], links, joints, poses)
            if foot is None:
                raise ConfigError(f"{where}.feet.{leg}: cannot be derived (no single foot link below {kfe[0].name!r})")
            chains[leg], foot_of[leg] = _moving(chain_to(foot, joints)), foot
    out = {}
    for leg in _LEGS:
        chain = chains[leg]
        if len(chain) != 3:
            names = [j.name for j in chain]
            raise ConfigError(
                f"{where}.feet.{leg}: {foot_of[leg]!r} is reached through {len(chain)} moving joints {names}; "
                "quadcrawl drives legs of three (HAA, HFE, KFE)"
            )
        out[leg] = tuple(j.name for j in chain)
    x = {leg: poses[joints[out[leg][0]].child][0] for leg in _LEGS}
    for leg in _LEGS:
        front, left = x[leg][0] > 0, x[leg][1] > 0
        if (leg[1] == "F") != front or (leg[0] == "L") != left:
            raise ConfigError(
                f"{where}.feet.{leg}: the hip of {foot_of[leg]!r} lies at x = {x[leg][0]:.3f}, y = {x[leg][1]:.3f} m: "
                f"not the {leg} quadrant"
            )
    return out, {leg: foot_of[leg] for leg in _LEGS}  # type: ignore[return-value]
