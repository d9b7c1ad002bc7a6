"""Stairs with a height map, of the kinds issue 11 names, at the default parameters: seeded courses, each
validated like a user's file and run headless. The kind cycles with the seed:

    seed % 4 == 0: a flight up, a landing of 1.0-1.6 m, a flight down (straight)
    seed % 4 == 1: a flight up that turns 60-90 deg left, followed with waypoints along its centre line
    seed % 4 == 2: the same turning right
    seed % 4 == 3: a straight flight up and down as seed % 4 == 0, on a degraded map (noise, drift per step,
                   offset, dropout, latency, horizontal drift: one or two of them per course)

Rises 12-16 cm, treads 40-50 cm, 3-5 steps a flight, set-points 0.05-0.10 m/s, starts 0.8-1.2 m before the
first step with (x, y) offsets of +-2 cm and a heading of +-2 deg. Perception: ``vision`` with stair mode
``auto`` on a clean map, ``auto`` on a degraded one (``--perception`` forces one). Prints one JSON line per
course and the success rate as the last line. With ``--travel backward|left|right`` the straight flights (the
turning ones are followed with waypoints, forward only) are crossed facing away from the goal or sideways.

    python benchmarks/stairs_courses.py --count 20 --first-seed 0 [--kind KIND] [--perception M] [--travel T] [--json]
"""

from __future__ import annotations

import math
import random

from seeded_runs import TRAVELS, run_seeds, seed_parser, select_seeds, travelled

KINDS = ("up-down", "turn-left", "turn-right", "degraded")
DEGRADATIONS = ("noise_std_m", "drift_m_per_step", "offset_m", "dropout", "latency_s", "xy_drift_m_per_step")


def _draw_degradation(r: random.Random) -> dict:
    """One or two of the map's degradations, at magnitudes a real map shows (DESIGN.md's perception keys)."""
    ranges = {
        "noise_std_m": (0.005, 0.02),
        "drift_m_per_step": (0.002, 0.01),
        "offset_m": (-0.05, 0.05),
        "dropout": (0.05, 0.3),
        "latency_s": (0.05, 0.3),
        "xy_drift_m_per_step": (0.002, 0.01),
    }
    keys = r.sample(DEGRADATIONS, r.randint(1, 2))
    return {k: round(r.uniform(*ranges[k]), 4) for k in sorted(keys)}


def turning_waypoints(x0: float, tread: float, count: int, turn_deg: float) -> list[list[float]]:
    """Waypoints (x, y) along a turning flight's centre line: the middle of every second tread and of the
    last, then 1.0 m on along the final heading (the geometry of sim/terrain.py's turning stairs)."""
    d_yaw = math.radians(turn_deg) / count
    p = [x0, 0.0]
    centres = []
    for k in range(count):
        yaw = k * d_yaw
        centres.append([p[0] + math.cos(yaw) * tread / 2.0, p[1] + math.sin(yaw) * tread / 2.0])
        p = [p[0] + math.cos(yaw) * tread, p[1] + math.sin(yaw) * tread]
    picked = centres[1::2]
    if centres[-1] not in picked:
        picked.append(centres[-1])
    final = math.radians(turn_deg)
    picked.append([p[0] + math.cos(final) * 1.0, p[1] + math.sin(final) * 1.0])
    return [[round(x, 3), round(y, 3)] for x, y in picked]


def stairs_course(seed: int, perception: str | None = None) -> dict:
    """A scenario table of the kind ``KINDS[seed % 4]`` (see the module's docstring)."""
    r = random.Random(20_000 + seed)
    kind = KINDS[seed % len(KINDS)]
    vx = round(r.uniform(0.05, 0.10), 3)
    x0 = round(r.uniform(0.8, 1.2), 2)
    rise, tread, n = round(r.uniform(0.12, 0.16), 3), round(r.uniform(0.40, 0.50), 3), r.randint(3, 5)
    start = {
        "position": [round(r.uniform(-0.02, 0.02), 3), round(r.uniform(-0.02, 0.02), 3)],
        "yaw_deg": round(r.uniform(-2.0, 2.0), 1),
    }
    flight = {"type": "stairs", "x": x0, "rise": rise, "tread": tread, "count": n, "width": 1.6}
    table: dict = {"name": f"stairs-{seed}-{kind}", "start": start}
    if kind.startswith("turn"):
        turn = round(r.uniform(60.0, 90.0), 1) * (1.0 if kind == "turn-left" else -1.0)
        waypoints = turning_waypoints(x0, tread, n, turn)
        path = math.dist([0.0, 0.0], waypoints[0]) + sum(
            math.dist(a, b) for a, b in zip(waypoints, waypoints[1:], strict=False)
        )
        table["terrain"] = [{**flight, "direction": "up", "turn_deg": turn}]
        table["command"] = {"vx": vx, "waypoints": waypoints}
        table["goal"] = {"position": waypoints[-1], "radius_m": 0.4}
    else:
        landing = round(r.uniform(1.0, 1.6), 2)
        x_down = round(x0 + n * tread + landing, 3)
        goal = round(x_down + n * tread + 0.8, 3)
        path = goal
        table["terrain"] = [{**flight, "direction": "up"}, {**flight, "x": x_down, "direction": "down"}]
        table["command"] = {"vx": vx}
        table["goal"] = {"x_m": goal}
    table["perception"] = {"mode": "auto", **_draw_degradation(r)} if kind == "degraded" else {"mode": "vision"}
    if perception is not None:
        table["perception"]["mode"] = perception
    if table["perception"]["mode"] != "blind":
        table["controller"] = {"stair_mode": "auto"}
    table["duration_s"] = round(60.0 + 1.6 * path / vx, 1)  # the blind crawl's speed is ~2/3 of the set-point
    return table


def main() -> None:
    ap = seed_parser(__doc__, KINDS, 8, "courses")
    ap.add_argument("--perception", choices=("blind", "vision", "auto"), help="force this perception mode")
    ap.add_argument("--travel", choices=tuple(TRAVELS), default="forward", help="the way the robot faces")
    args = ap.parse_args()
    if args.travel != "forward" and args.kind in ("turn-left", "turn-right"):
        ap.error(f"--travel {args.travel}: the turning flights are followed with waypoints, forward only")

    def row(seed: int, table: dict, m: dict) -> dict:
        return {
            "terrain": table["terrain"],
            "command": table["command"],
            "perception": table["perception"],
            "time_to_goal_s": m["time_to_goal_s"],
            "distance_m": m["distance_m"],
            "reflexes": m["reflexes"],
            "perception_metrics": m.get("perception"),
            "max_torque_ratio": m["max_torque_ratio"],
        }

    seeds = select_seeds(args.first_seed, args.count, KINDS, args.kind)
    if args.travel != "forward":  # the straight flights only (the turning ones are followed with waypoints)
        seeds = [s for s in seeds if KINDS[s % len(KINDS)] not in ("turn-left", "turn-right")]
    run_seeds(
        seeds, lambda seed: travelled(stairs_course(seed, args.perception), args.travel), row, "courses", args.json
    )


if __name__ == "__main__":
    main()
