"""How often the GRF QP asks for a force that MuJoCo's friction cone refuses, on a scenario run closed-loop.

Usage: ``python benchmarks/friction_cone_agreement.py [SCENARIO] [--cone elliptic|pyramidal] [--seed S] [--json]``

On every trunk tick, each loaded stance foot (in the trunk controller's contact set with a full load scale,
and touching something in MuJoCo) has its QP force ``f`` (the force the ground should exert on the foot,
world frame) expressed in the frame of MuJoCo's contact at that foot (its normal ``n`` and tangents ``t1``,
``t2``, ``data.contact.frame``; the contact with the largest penetration where there are several) and checked
against both cones MuJoCo can simulate with condim 3, with the contact's friction ``mu``:

- elliptic (Coulomb's circular cone, independent of the tangents): ``|f_t| <= mu n.f``;
- pyramidal (MuJoCo's pyramid, whose edges are ``n +- mu t1`` and ``n +- mu t2``: the diamond with its corners
  on MuJoCo's tangent axes): ``|t1.f| + |t2.f| <= mu n.f``.

A force outside the cone MuJoCo simulates cannot be produced there: the foot slides instead. Printed: the
loaded foot-ticks, the fraction outside each cone (with a relative tolerance of 1e-6), the largest
``|f_t| / (mu n.f)``, the share of foot-ticks whose QP normal (the terrain estimate's) is more than 3 deg from
MuJoCo's contact normal and the share outside the elliptic cone among those, the MuJoCo cone used and the run's
outcome. ``--cone`` overrides MuJoCo's cone type of
the world (``model.opt.cone``) for the run, to compare both with the same controller.
"""

from __future__ import annotations

import argparse
import json
import math

import mujoco
import numpy as np

from quadcrawl.config import ControllerParams
from quadcrawl.controller import build_controller
from quadcrawl.sim.loop import ClosedLoop, FallCheck, GoalCheck, Observer, scenario_commands
from quadcrawl.sim.scenario import load_scenario
from quadcrawl.sim.world import World

REL_TOL = 1e-6  # relative tolerance of the cone checks [-]
NORMAL_TOL_DEG = 3.0  # [deg] a QP normal farther than this from MuJoCo's contact normal counts as tilted
CONES = {"elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC, "pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL}


class ConeAgreement(Observer):
    """Counts the loaded stance foot-ticks whose QP force lies outside MuJoCo's elliptic / pyramidal cone."""

    def __init__(self) -> None:
        self.loaded = 0
        self.outside_elliptic = 0
        self.outside_pyramidal = 0
        self.max_ratio = 0.0  # largest |f_t| / (mu n.f) about MuJoCo's normal
        self.tilted = 0  # foot-ticks whose QP normal is more than NORMAL_TOL_DEG from MuJoCo's
        self.outside_elliptic_tilted = 0  # ... and whose force is outside the elliptic cone

    def on_tick(self, loop: ClosedLoop) -> str | None:
        ctrl = loop.controller
        if not loop.trunk or ctrl.plan is None or ctrl.trunk_out is None:
            return None
        world = loop.world
        data, io = world.data, world.io
        n = data.ncon
        if n == 0:
            return None
        geom = data.contact.geom[:n]
        grf = ctrl.trunk_out.grf
        loaded = np.flatnonzero(ctrl.plan.stance & (ctrl.plan.load_scale >= 1.0))
        for leg in loaded.tolist():
            foot = io.foot_geom[leg]
            hits = np.flatnonzero((geom[:, 0] == foot) | (geom[:, 1] == foot))
            if hits.size == 0:
                continue
            k = int(hits[np.argmin(data.contact.dist[hits])])
            frame = data.contact.frame[k].reshape(3, 3)  # rows: normal (geom1 -> geom2), t1, t2
            sign = 1.0 if geom[k, 1] == foot else -1.0  # the normal pointing into the foot
            f = grf[leg]
            fn = sign * float(frame[0] @ f)
            f1, f2 = float(frame[1] @ f), float(frame[2] @ f)
            mu = float(data.contact.friction[k][0])
            self.loaded += 1
            bound = mu * fn
            tol = REL_TOL * max(abs(bound), 1.0)
            outside = math.hypot(f1, f2) > bound + tol
            self.outside_elliptic += outside
            n_qp = ctrl.plan.normals[leg]
            tilted = sign * float(frame[0] @ n_qp) < math.cos(math.radians(NORMAL_TOL_DEG)) * np.linalg.norm(n_qp)
            self.tilted += tilted
            self.outside_elliptic_tilted += outside and tilted
            self.outside_pyramidal += abs(f1) + abs(f2) > bound + tol
            if fn > 0.0:
                self.max_ratio = max(self.max_ratio, math.hypot(f1, f2) / bound)
            else:
                self.max_ratio = math.inf
        return None


def measure(name: str, cone: str | None = None, seed: int | None = None) -> dict[str, object]:
    """Run scenario ``name`` (built-in or a path) and return the agreement figures and its outcome."""
    scenario = load_scenario(name)
    if seed is not None:
        from dataclasses import replace

        scenario = replace(scenario, seed=seed)
    ctrl = build_controller(ControllerParams.from_table(scenario.controller))
    world = World(scenario, ctrl.posture, robot=ctrl.robot)
    if cone is not None:
        world.model.opt.cone = CONES[cone]
    used = "elliptic" if world.model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC else "pyramidal"
    fall, goal, agree = FallCheck(), GoalCheck.of(scenario.goal), ConeAgreement()
    ClosedLoop(world, ctrl, scenario_commands(scenario, ctrl)).run(scenario.duration_s, [fall, goal, agree])
    frac = (lambda c: round(c / agree.loaded, 4)) if agree.loaded else (lambda c: float("nan"))
    return {
        "scenario": scenario.name,
        "seed": scenario.seed,
        "mujoco_cone": used,
        "loaded_foot_ticks": agree.loaded,
        "outside_elliptic": frac(agree.outside_elliptic),
        "outside_pyramidal": frac(agree.outside_pyramidal),
        "outside_mujoco_cone": frac(agree.outside_elliptic if used == "elliptic" else agree.outside_pyramidal),
        "max_tangential_ratio": round(agree.max_ratio, 4),
        "normal_tilted": frac(agree.tilted),
        "outside_elliptic_normal_tilted": frac(agree.outside_elliptic_tilted),
        "goal_reached": goal.reached_before(fall),
        "fell": fall.fell,
        "sim_time_s": round(world.time, 3),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario", nargs="?", default="ramp")
    ap.add_argument("--cone", choices=sorted(CONES), default=None, help="override MuJoCo's cone type")
    ap.add_argument("--seed", type=int, default=None)
    ap.add_argument("--json", action="store_true", help="print the figures as JSON")
    args = ap.parse_args()
    res = measure(args.scenario, args.cone, args.seed)
    if args.json:
        print(json.dumps(res))
    else:
        for key, value in res.items():
            print(f"{key:>22}: {value}")


if __name__ == "__main__":
    main()
