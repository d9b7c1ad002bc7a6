"""External disturbances of the kinds issue 12 names, at the default parameters (observer, compensation and
ZMP shift on): seeded profiles, each validated like a user's file and run headless. The kind cycles with the
seed:

    seed % 6 == 0: a constant force of 40-150 N in a random horizontal direction at a random point of the
                   trunk, crawling 3 m on flat ground
    seed % 6 == 1: an unknown payload of 8-25 kg off the CoM (its weight as a constant wrench), crawling 3 m
    seed % 6 == 2: a push of 40-100 N held for 2-5 s while crawling 3 m
    seed % 6 == 3: random force steps (levels in a random range within 30-180 N, held 1-3 s, noise up to
                   20 N) at a random point of the trunk, standing for 25 s
    seed % 6 == 4: a cart of 8-15 kg on a rope, one or two loads of 3-10 kg dropped in, up a 10-22 deg ramp
    seed % 6 == 5: a load of 8-18 kg on a pulley pulling backwards, crawling 3 m on flat ground

Set-points 0.05-0.10 m/s. Prints one JSON line per profile (success, observer errors, GRF tracking) and the
success rate as the last line. ``--set KEY=VALUE`` (the CLI's syntax) applies to every profile, e.g.
``--set controller.disturbance_compensation=false``.

    python benchmarks/disturbance_profiles.py --count 12 --first-seed 0 [--kind KIND] [--set K=V]... [--json]
"""

from __future__ import annotations

import math
import random

from seeded_runs import run_seeds, seed_parser, select_seeds

KINDS = ("wrench", "payload", "held-push", "random-steps", "cart", "pulley")
G = 9.81


def _point(r: random.Random) -> list[float]:
    """A point of HyQ's trunk (base frame): within its 1.0 x 0.35 x 0.15 m box, away from the legs' hips."""
    return [round(r.uniform(-0.45, 0.45), 3), round(r.uniform(-0.12, 0.12), 3), round(r.uniform(0.0, 0.08), 3)]


def _horizontal(r: random.Random, magnitude: float) -> list[float]:
    a = r.uniform(-math.pi, math.pi)
    return [round(magnitude * math.cos(a), 2), round(magnitude * math.sin(a), 2), 0.0]


def disturbance_profile(seed: int) -> dict:
    """A scenario table of the kind ``KINDS[seed % 6]`` (see the module's docstring)."""
    r = random.Random(30_000 + seed)
    kind = KINDS[seed % len(KINDS)]
    vx = round(r.uniform(0.05, 0.10), 3)
    goal = 3.0
    table: dict = {"name": f"disturbance-{seed}-{kind}", "command": {"vx": vx}, "goal": {"x_m": goal}}
    duration = 40.0 + 1.6 * goal / vx
    if kind == "wrench":
        force = _horizontal(r, r.uniform(40.0, 150.0))
        table["disturbance"] = [{"type": "wrench", "point_in_base": _point(r), "force": force}]
    elif kind == "payload":
        mass = r.uniform(8.0, 25.0)
        point = [round(r.uniform(-0.3, 0.3), 3), round(r.uniform(-0.1, 0.1), 3), 0.1]
        table["disturbance"] = [{"type": "wrench", "point_in_base": point, "force": [0.0, 0.0, round(-mass * G, 2)]}]
    elif kind == "held-push":
        force = _horizontal(r, r.uniform(40.0, 100.0))
        push = {"type": "push", "t": round(r.uniform(3.0, 8.0), 2), "duration_s": round(r.uniform(2.0, 5.0), 2)}
        table["disturbance"] = [{**push, "force": force, "point_in_base": _point(r)}]
    elif kind == "random-steps":
        low = r.uniform(30.0, 100.0)
        high = r.uniform(low + 20.0, 180.0)
        table["command"] = {"vx": 0.0}
        table["goal"] = {}
        duration = 25.0
        table["disturbance"] = [
            {
                "type": "random_steps",
                "point_in_base": _point(r),
                "magnitude_n": [round(low, 1), round(high, 1)],
                "hold_s": [1.0, 3.0],
                "noise_std_n": round(r.uniform(0.0, 20.0), 1),
            }
        ]
    elif kind == "cart":
        angle = round(r.uniform(10.0, 22.0), 1)
        length = 2.5
        goal = round(1.0 + length * math.cos(math.radians(angle)) + 0.6, 3)
        table["goal"] = {"x_m": goal}
        duration = 60.0 + 2.0 * goal / vx
        loads = sorted(
            [[round(r.uniform(5.0, 0.6 * duration), 1), round(r.uniform(3.0, 10.0), 1)] for _ in range(r.randint(1, 2))]
        )
        table["terrain"] = [{"type": "ramp", "x": 1.0, "length": length, "width": 2.0, "angle_deg": angle}]
        table["disturbance"] = [
            {
                "type": "cart",
                "mass_kg": round(r.uniform(8.0, 15.0), 1),
                "loads": loads,
                "attach_in_base": [-0.6, 0.0, 0.08],
                "rope_length_m": round(r.uniform(0.8, 1.4), 2),
            }
        ]
    else:
        table["disturbance"] = [{"type": "pulley", "mass_kg": round(r.uniform(8.0, 18.0), 1)}]
    table["duration_s"] = round(duration, 1)
    return table


def main() -> None:
    ap = seed_parser(__doc__, KINDS, 12, "profiles")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="a scenario override")
    args = ap.parse_args()

    def row(seed: int, table: dict, m: dict) -> dict:
        return {
            "disturbance": table["disturbance"],
            "terrain": table.get("terrain", []),
            "vx": table["command"]["vx"],
            "time_to_goal_s": m["time_to_goal_s"],
            "distance_m": m["distance_m"],
            "observer": m.get("disturbance"),
            "grf_tracking_rms_n": m["grf_tracking_rms_n"],
            "max_torque_ratio": m["max_torque_ratio"],
        }

    seeds = select_seeds(args.first_seed, args.count, KINDS, args.kind)
    run_seeds(seeds, disturbance_profile, row, "profiles", args.json, args.set)


if __name__ == "__main__":
    main()
