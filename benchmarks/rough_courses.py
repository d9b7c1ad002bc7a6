"""Blind courses of the kinds issue 10 names, at the default parameters and set-points of 0.05-0.12 m/s:
seeded courses, each validated like a user's file and run headless. The kind cycles with the seed:

    seed % 4 == 0: a step of 8-12 cm up, 1.2-1.8 m on, a step of 8-12 cm down
    seed % 4 == 1: 3-5 stairs up, 10-12 cm rise, 40-50 cm tread
    seed % 4 == 2: 3-5 stairs down, 10-12 cm rise, 40-50 cm tread (from a landing of the same height)
    seed % 4 == 3: a ramp of 15-22 deg up, 0.8-1.5 m level, a ramp of 15-22 deg down

starting 0.8-1.4 m before the first element, at (x, y) offsets of +-2 cm and a heading of +-2 deg. With
``--kind ramp-22``: the built-in 22 deg ramp from perturbed starts (start, CoM margin, step height). Prints one
JSON line per course and the success rate as the last line. tests/test_rough_courses.py runs some of them.
With ``--travel backward|left|right`` the robot crosses the same course facing away from the goal (at -vx) or
sideways (at vy = +-vx, its start heading turned by -+90 deg).

    python benchmarks/rough_courses.py --count 40 --first-seed 0 [--kind KIND] [--travel TRAVEL] [--json]
"""

from __future__ import annotations

import random
import tomllib
from importlib import resources

from seeded_runs import TRAVELS, run_seeds, run_table, seed_parser, select_seeds, travelled

from quadcrawl.config import ControllerParams

KINDS = ("steps", "stairs-up", "stairs-down", "ramps")
RAMP_START_KIND = "ramp-22"  # the built-in 22 deg ramp from perturbed starts (see ramp_start)


def _course(name: str, vx: float, goal: float, terrain: list[dict], start: tuple[float, float, float]) -> dict:
    """A scenario table: the goal ``goal`` [m] along x at ``vx`` [m/s], with 40 s of slack."""
    return {
        "name": name,
        "duration_s": round(40.0 + (goal + 0.1) / vx, 1),
        "command": {"vx": vx},
        "goal": {"x_m": goal},
        "start": {"position": [start[0], start[1]], "yaw_deg": start[2]},
        "terrain": terrain,
    }


def stairs(vx: float, rise: float, tread: float, count: int, x0: float, direction: str = "up") -> dict:
    """Blind stairs from x0 [m] at vx [m/s], the goal 0.3 m past the last step (a plain scenario dict); down
    stairs start from a landing as high as the flight."""
    goal = x0 + count * tread + 0.3
    flight = {"type": "stairs", "x": x0, "rise": rise, "tread": tread, "count": count, "direction": direction}
    terrain = [{**flight, "width": 2.0}]
    if direction == "down":  # the landing the flight goes down from: a step up at the start
        terrain = [{"type": "step", "x": -1.0, "height": round(count * rise, 4)}, *terrain]
    return _course(f"stairs-{direction}-{vx}-{rise}-{tread}-{count}", vx, goal, terrain, (0.0, 0.0, 0.0))


def rough_course(seed: int) -> dict:
    """A scenario table of the kind ``KINDS[seed % 4]`` (see the module's docstring)."""
    r = random.Random(seed)
    kind = KINDS[seed % len(KINDS)]
    vx = round(r.uniform(0.05, 0.12), 3)
    x0 = round(r.uniform(0.8, 1.4), 2)
    start = (round(r.uniform(-0.02, 0.02), 3), round(r.uniform(-0.02, 0.02), 3), round(r.uniform(-2.0, 2.0), 1))
    name = f"rough-{seed}-{kind}"
    if kind.startswith("stairs"):
        rise, tread, n = round(r.uniform(0.10, 0.12), 3), round(r.uniform(0.40, 0.50), 3), r.randint(3, 5)
        table = stairs(vx, rise, tread, n, x0, kind.removeprefix("stairs-"))
        return {**table, "name": name, "start": _course(name, vx, 0.0, [], start)["start"]}
    if kind == "steps":
        up, down = round(r.uniform(0.08, 0.12), 3), -round(r.uniform(0.08, 0.12), 3)
        gap = round(r.uniform(1.2, 1.8), 2)
        terrain = [{"type": "step", "x": x0, "height": up}, {"type": "step", "x": x0 + gap, "height": down}]
        return _course(name, vx, x0 + gap + 1.5, terrain, start)
    up, down = round(r.uniform(15.0, 22.0), 1), -round(r.uniform(15.0, 22.0), 1)
    length, level = round(r.uniform(1.5, 2.5), 2), round(r.uniform(0.8, 1.5), 2)
    x_down = round(x0 + length + level, 2)
    terrain = [
        {"type": "ramp", "x": x0, "length": length, "width": 2.0, "angle_deg": up},
        {"type": "ramp", "x": x_down, "length": length, "width": 2.0, "angle_deg": down},
    ]
    return _course(name, vx, x_down + length + 1.0, terrain, start)


def ramp_start(seed: int) -> dict:
    """The built-in ``ramp`` (22 deg up, 1 m level, 22 deg down, 0.1 m/s) from a perturbed start: (x, y) +-2 cm,
    heading +-2 deg, the CoM margin d and the step height within 15 % of their defaults, drawn from ``seed``."""
    r = random.Random(10_000 + seed)
    with resources.files("quadcrawl").joinpath("scenarios", "ramp.toml").open("rb") as f:
        table = tomllib.load(f)
    table["name"] = f"ramp-start-{seed}"
    table["start"] = {
        "position": [round(r.uniform(-0.02, 0.02), 3), round(r.uniform(-0.02, 0.02), 3)],
        "yaw_deg": round(r.uniform(-2.0, 2.0), 1),
    }
    defaults = ControllerParams()
    table["controller"] = {  # the defaults +-15 %
        "com_margin_m": round(defaults.com_margin_m * r.uniform(0.85, 1.15), 3),
        "stepping": {"step_height_m": round(defaults.stepping.step_height_m * r.uniform(0.85, 1.15), 3)},
    }
    return table


def run_course(table: dict) -> dict:
    """The metrics of one course (a scenario dict)."""
    return run_table(table)


def main() -> None:
    ap = seed_parser(__doc__, (*KINDS, RAMP_START_KIND), 10, "courses")
    ap.add_argument("--travel", choices=tuple(TRAVELS), default="forward", help="the way the robot faces")
    args = ap.parse_args()
    base = ramp_start if args.kind == RAMP_START_KIND else rough_course

    def make(seed: int) -> dict:
        return travelled(base(seed), args.travel)

    def row(seed: int, table: dict, m: dict) -> dict:
        return {
            "terrain": table["terrain"],
            "vx": table["command"]["vx"],
            "vy": table["command"].get("vy", 0.0),
            "start": table["start"],
            "controller": table.get("controller"),
            "time_to_goal_s": m["time_to_goal_s"],
            "reflexes": m["reflexes"],
            "max_torque_ratio": m["max_torque_ratio"],
        }

    seeds = select_seeds(args.first_seed, args.count, KINDS, args.kind)
    run_seeds(seeds, make, row, "courses", args.json)


if __name__ == "__main__":
    main()
