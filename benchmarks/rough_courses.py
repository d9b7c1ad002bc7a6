"""Blind steps and stairs at the default parameters and slow set-points (0.06-0.08 m/s): seeded courses of the
kind (even seeds a step of 8-12 cm up, then one of 8-12 cm down; odd seeds 3-5 stairs of 9-12 cm rise and
40-50 cm tread; starts 0.8-1.4 m before them), each validated like a user's file and run headless. Prints one
JSON line per course and the success rate as the last line. tests/test_rough_courses.py runs some of them.

    python benchmarks/rough_courses.py --count 40 --first-seed 0 [--json]
"""

from __future__ import annotations

import argparse
import json
import random
import time

from quadcrawl.sim.runner import RunOptions, run_scenario
from quadcrawl.sim.scenario import parse_scenario


def stairs(vx: float, rise: float, tread: float, count: int, x0: float) -> dict:
    """Blind stairs up from x0 [m] at vx [m/s], the goal 0.3 m past the top step (a plain scenario dict)."""
    goal = x0 + count * tread + 0.3
    return {
        "name": f"stairs-{vx}-{rise}-{tread}-{count}",
        "duration_s": 40.0 + (goal + 0.1) / vx,
        "command": {"vx": vx},
        "goal": {"x_m": goal},
        "terrain": [
            {"type": "stairs", "x": x0, "rise": rise, "tread": tread, "count": count, "direction": "up", "width": 2.0}
        ],
    }


def rough_course(seed: int) -> dict:
    """A scenario table of the kind: even seeds a step up and a step down, odd seeds blind stairs up."""
    r = random.Random(seed)
    vx = round(r.uniform(0.06, 0.08), 3)
    x0 = round(r.uniform(0.8, 1.4), 2)
    if seed % 2 == 1:
        rise, tread, n = round(r.uniform(0.09, 0.12), 3), round(r.uniform(0.40, 0.50), 3), r.randint(3, 5)
        return {**stairs(vx, rise, tread, n, x0), "name": f"rough-{seed}"}
    up, down, gap = round(r.uniform(0.08, 0.12), 3), -round(r.uniform(0.08, 0.12), 3), round(r.uniform(1.2, 1.8), 2)
    goal = x0 + gap + 1.5
    return {
        "name": f"rough-{seed}",
        "duration_s": 40.0 + (goal + 0.1) / vx,
        "command": {"vx": vx},
        "goal": {"x_m": goal},
        "terrain": [{"type": "step", "x": x0, "height": up}, {"type": "step", "x": x0 + gap, "height": down}],
    }


def run_course(table: dict) -> dict:
    """The metrics of one course (a scenario dict)."""
    return run_scenario(parse_scenario(table, table["name"]), RunOptions(write_log=False)).metrics


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=10, help="number of courses")
    ap.add_argument("--first-seed", type=int, default=0, help="seed of the first course")
    ap.add_argument("--json", action="store_true", help="print the summary as JSON on the last line")
    args = ap.parse_args()
    ok = 0
    t0 = time.perf_counter()
    for seed in range(args.first_seed, args.first_seed + args.count):
        table = rough_course(seed)
        m = run_course(table)
        ok += bool(m["success"])
        row = {
            "seed": seed,
            "success": m["success"],
            "fell": m["fell"],
            "terrain": table["terrain"],
            "vx": table["command"]["vx"],
            "time_to_goal_s": m["time_to_goal_s"],
            "reflexes": m["reflexes"],
        }
        print(json.dumps(row), flush=True)
    summary = {"courses": args.count, "succeeded": ok, "wall_s": round(time.perf_counter() - t0, 1)}
    print(json.dumps(summary) if args.json else f"{ok}/{args.count} courses succeeded ({summary})")


if __name__ == "__main__":
    main()
