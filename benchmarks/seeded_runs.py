"""The loop the seeded benchmarks share (rough_courses, stairs_courses, disturbance_profiles): a scenario table
per seed, validated like a user's file, run headless, one JSON line per run and the success rate as the last
line."""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable, Sequence
from typing import Any

from quadcrawl.sim.runner import RunOptions, run_scenario
from quadcrawl.sim.scenario import apply_overrides, parse_scenario

# the start heading [deg] and the set-point's (vx, vy) per unit of speed that cross a course along +x
TRAVELS = {
    "forward": (0.0, (1.0, 0.0)),
    "backward": (180.0, (-1.0, 0.0)),
    "left": (-90.0, (0.0, 1.0)),
    "right": (90.0, (0.0, -1.0)),
}


def travelled(table: dict, travel: str) -> dict:
    """``table`` crossed with the robot facing the way ``travel`` says (one of :data:`TRAVELS`): the start heading
    turned, the set-point's speed (``command.vx``) along the robot's own axis for that way, the course and the goal
    as they are. A course followed with waypoints cannot be: the heading follower points the robot's front at
    them (ValueError)."""
    if travel == "forward":
        return table
    if table["command"].get("waypoints"):
        raise ValueError(f"{table['name']}: a course followed with waypoints is crossed forward only")
    turn, (kx, ky) = TRAVELS[travel]
    speed = table["command"]["vx"]
    start = {**table["start"], "yaw_deg": round(table["start"]["yaw_deg"] + turn, 1)}
    command = {**table["command"], "vx": kx * speed, "vy": ky * speed}
    return {**table, "name": f"{table['name']}-{travel}", "start": start, "command": command}


def run_table(table: dict, overrides: Sequence[str] = ()) -> dict:
    """The metrics of one run of a scenario table, with ``--set`` style ``overrides``."""
    scenario = parse_scenario(table, table["name"])
    if overrides:
        scenario = apply_overrides(scenario, sets=list(overrides))
    return run_scenario(scenario, RunOptions(write_log=False)).metrics


def seed_parser(doc: str, kinds: Sequence[str], default_count: int, what: str) -> argparse.ArgumentParser:
    """The common options: --count, --first-seed, --kind (one of ``kinds``), --json."""
    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument("--count", type=int, default=default_count, help=f"number of {what}")
    ap.add_argument("--first-seed", type=int, default=0, help=f"seed of the first of the {what}")
    ap.add_argument("--kind", choices=tuple(kinds), help="only the seeds of this kind")
    ap.add_argument("--json", action="store_true", help="print the summary as JSON on the last line")
    return ap


def select_seeds(first: int, count: int, kinds: Sequence[str], kind: str | None) -> list[int]:
    """Seeds first..first+count-1, only those of ``kind`` (the kind cycles with the seed) when given."""
    seeds = range(first, first + count)
    return [s for s in seeds if kind is None or kind not in kinds or kinds[s % len(kinds)] == kind]


def run_seeds(
    seeds: Sequence[int],
    make: Callable[[int], dict],
    row: Callable[[int, dict, dict], dict[str, Any]],
    what: str,
    as_json: bool,
    overrides: Sequence[str] = (),
) -> int:
    """Run the table ``make(seed)`` of every seed, print ``row(seed, table, metrics)`` as a JSON line each and
    the summary last; return how many succeeded."""
    ok = 0
    t0 = time.perf_counter()
    for seed in seeds:
        table = make(seed)
        m = run_table(table, overrides)
        ok += bool(m["success"])
        print(json.dumps({"seed": seed, "success": m["success"], "fell": m["fell"], **row(seed, table, m)}), flush=True)
    summary = {what: len(seeds), "succeeded": ok, "wall_s": round(time.perf_counter() - t0, 1)}
    print(json.dumps(summary) if as_json else f"{ok}/{len(seeds)} {what} succeeded ({summary})")
    return ok
