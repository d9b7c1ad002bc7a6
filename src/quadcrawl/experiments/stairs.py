"""Section VII (VII-B): industrial stairs, blind vs vision vs vision + stair mode, up and down.

The course of the built-in scenario ``stairs`` (the paper's 14 cm x 48 cm steps: 4 up from x = 1 m, a landing,
4 down from x = 4.4 m, goal at x = 7.2 m), crawled at the scenario's 0.1 m/s set-point three times at the
default parameters: blind (heuristic stepping, IV-A, with the step reflex), vision with the stair mode off
(eqs. 14-16, IV-B/C) and vision with the stair mode on (VII-B: resequencing, conservative stepping, clearance
against the step edges).

Measured per run: success (the goal past the bottom, no fall), whether and when the trunk passed the top of the
up flight and the bottom of the down flight, the step reflexes and shin contacts (the paper: "the advantage of
activating the stair locomotion mode and the importance of using a vision based stepping strategy"), and the
swing feet's clearance to the step edges: every time a swing foot passes over a step's edge (the nose of a
riser, known from the course), the height of the foot's lowest point above the edge there (true positions from
the simulator), split up / down. The paper gives no numbers, only the video (HyQ climbs up and down in stair
mode; blind, the step reflex rescues stumbles on the riser).

The quick variant (``QUICK_COURSE``) crawls one 14 x 48 cm step up from x = 0.8 m, goal 0.6 m past it: the same
three modes and measurements on a course of a fifth of the length, no down flight.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import partial
from pathlib import Path

import numpy as np

from quadcrawl.experiments import Experiment, ExperimentResult

__all__ = ["EXPERIMENT", "EdgeClearance", "StairsCourse", "run", "run_stairs"]

MODES = {  # case -> (perception.mode, controller.stair_mode)
    "blind": ("blind", "auto"),
    "vision": ("vision", "off"),
    "vision+stair_mode": ("vision", "on"),
}
PAPER = {
    "stairs": "14 cm rise x 48 cm tread, up and down, in simulation (Section VII-C and its video)",
    "claim": "the stair mode on top of vision stepping climbs up and down; blind, the step reflex rescues stumbles",
}


@dataclass(frozen=True)
class StairsCourse:
    """A flight of ``count`` steps up from ``x_up`` [m], a landing, ``count`` down from ``x_down`` [m] (None: the
    up flight only), ``rise`` x ``tread`` [m]; the goal ``goal_after_m`` past the last step."""

    rise: float = 0.14
    tread: float = 0.48
    count: int = 4
    x_up: float = 1.0
    landing_m: float = 1.48
    down: bool = True
    goal_after_m: float = 1.0

    @property
    def x_top(self) -> float:
        return self.x_up + self.count * self.tread

    @property
    def x_down(self) -> float:
        return self.x_top + self.landing_m

    @property
    def x_end(self) -> float:
        return self.x_down + self.count * self.tread if self.down else self.x_top

    def edges(self) -> list[tuple[float, float, str]]:
        """(x [m], z [m] of the nose, "up" | "down") of every step's edge."""
        up = [(self.x_up + k * self.tread, (k + 1) * self.rise, "up") for k in range(self.count)]
        if not self.down:
            return up
        top = self.count * self.rise
        return up + [(self.x_down + k * self.tread, top - k * self.rise, "down") for k in range(self.count)]

    def scenario(self, perception: str, stair_mode: str, seed: int = 0, vx: float = 0.1, extra: dict | None = None):
        """The Scenario of this course."""
        from quadcrawl.sim.scenario.model import parse_scenario

        terrain = [
            {
                "type": "stairs",
                "x": self.x_up,
                "rise": self.rise,
                "tread": self.tread,
                "count": self.count,
                "direction": "up",
                "width": 2.0,
            },
        ]
        if self.down:
            terrain.append(
                {
                    "type": "stairs",
                    "x": self.x_down,
                    "rise": self.rise,
                    "tread": self.tread,
                    "count": self.count,
                    "direction": "down",
                    "width": 2.0,
                }
            )
        data = {
            "name": f"stairs-{self.rise:g}x{self.tread:g}",
            "duration_s": round(60.0 + 14.0 * (self.x_end + self.goal_after_m), 1),
            "seed": seed,
            "command": {"vx": vx},
            "goal": {"x_m": round(self.x_end + self.goal_after_m, 3)},
            "perception": {"mode": perception, **((extra or {}).get("perception", {}))},
            "controller": {"stair_mode": stair_mode} if perception != "blind" else {},
            "terrain": terrain,
        }
        return parse_scenario(data, data["name"])


class EdgeClearance:
    """Observer: the true feet at every trunk tick, and which leg swings; :meth:`clearances` the lowest point
    of each swing foot above each step edge it passes over. Also the furthest trunk x and when it was first
    reached past given marks."""

    def __init__(self, edges: list[tuple[float, float, str]], marks: dict[str, float]) -> None:
        self.edges = edges
        self.marks = marks
        self.reached: dict[str, float | None] = dict.fromkeys(marks)
        self.paths: list[tuple[int, list[np.ndarray]]] = []  # (leg, foot positions) per swing
        self._swinging: int | None = None

    def on_start(self, loop) -> None:
        self.radius = loop.controller.robot.foot_radius

    def on_tick(self, loop) -> None:
        if not loop.trunk:
            return None
        from quadcrawl.planning.state_machine import Phase

        world, pl = loop.world, loop.controller.planner
        x = float(world.truth().base_pos[0])
        for name, mark in self.marks.items():
            if self.reached[name] is None and x >= mark:
                self.reached[name] = round(world.time, 3)
        sm = getattr(pl, "sm", None)
        leg = sm.swing_leg if sm is not None and sm.phase is Phase.SWING else None
        if leg is not None:
            if leg != self._swinging:
                self.paths.append((leg, []))
            self.paths[-1][1].append(world.feet_pos_in_world()[leg].copy())
        self._swinging = leg
        return None

    def on_end(self, loop) -> None:
        pass

    def clearances(self) -> dict[str, list[float]]:
        """[m] per flight ("up", "down"): the foot's lowest point above the edge where a swing passes over it."""
        out: dict[str, list[float]] = {"up": [], "down": []}
        for _, path in self.paths:
            p = np.array(path)
            if len(p) < 2:
                continue
            for x_e, z_e, flight in self.edges:
                cross = np.flatnonzero((p[:-1, 0] < x_e) & (p[1:, 0] >= x_e))
                for k in cross:
                    w = (x_e - p[k, 0]) / (p[k + 1, 0] - p[k, 0])
                    z = p[k, 2] + w * (p[k + 1, 2] - p[k, 2]) - self.radius
                    out[flight].append(float(z - z_e))
        return out


@dataclass
class StairsRun:
    """One run's numbers."""

    metrics: dict
    reached: dict
    clearance: dict = field(default_factory=dict)


def run_stairs(course: StairsCourse, perception: str, stair_mode: str, seed: int = 0, extra: dict | None = None):
    """Simulate ``course`` closed-loop; returns (metrics, EdgeClearance observer, controller)."""
    from quadcrawl.config import ControllerParams
    from quadcrawl.controller import build_controller
    from quadcrawl.sim.loop import ClosedLoop, FallCheck, GoalCheck, scenario_commands
    from quadcrawl.sim.metrics import MetricsRecorder
    from quadcrawl.sim.world import World

    scn = course.scenario(perception, stair_mode, seed, extra=extra)
    p = scn.perception
    ctrl = build_controller(ControllerParams.from_table(scn.controller), perception_mode=p.mode, map_age_s=p.map_age_s)
    world = World(scn, ctrl.posture, robot=ctrl.robot)
    fall, goal = FallCheck(), GoalCheck(scn.goal.x_m)
    rec = MetricsRecorder(scn, fall, goal)
    marks = {"top_of_up_flight": course.x_top + 0.4}
    if course.down:
        marks["bottom_of_down_flight"] = course.x_end + 0.4
    edges = EdgeClearance(course.edges(), marks)
    ClosedLoop(world, ctrl, scenario_commands(scn)).run(scn.duration_s, [rec, fall, goal, edges])
    return rec.metrics, edges, ctrl


def _summary(values: list[float]) -> dict:
    if not values:
        return {"n": 0, "min_m": None, "p10_m": None, "median_m": None, "below_2cm": 0}
    v = np.array(values)
    return {
        "n": int(v.size),
        "min_m": round(float(v.min()), 4),
        "p10_m": round(float(np.percentile(v, 10)), 4),
        "median_m": round(float(np.median(v)), 4),
        "below_2cm": int((v < 0.02).sum()),
    }


def run(out_dir: Path, course: StairsCourse | None = None) -> ExperimentResult:
    """The three modes on ``course`` (default: the ``stairs`` scenario's) into ``out_dir``: ``stairs.png``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    course = course or StairsCourse()
    numbers: dict = {"course": {"rise_m": course.rise, "tread_m": course.tread, "steps_each_way": course.count}}
    runs = {}
    for case, (perception, stair_mode) in MODES.items():
        m, edges, _ = run_stairs(course, perception, stair_mode)
        cl = edges.clearances()
        runs[case] = cl
        numbers[case] = {
            "success": m["success"],
            "fell": m["fell"],
            "distance_m": m["distance_m"],
            "time_to_goal_s": m["time_to_goal_s"],
            "reached_s": edges.reached,
            "step_reflexes": m["reflexes"]["step"],
            "shin_contacts": m["reflexes"].get("shin"),
            "touchdowns": m["touchdowns"],
            "edge_clearance_up": _summary(cl["up"]),
            "edge_clearance_down": _summary(cl["down"]),
        }
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
    for ax, flight in zip(axes, ("up", "down"), strict=True):
        data = [runs[c][flight] or [np.nan] for c in MODES]
        ax.boxplot(data, showfliers=True)
        ax.set_xticks(range(1, len(MODES) + 1), list(MODES))
        ax.axhline(0.0, color="k", lw=0.8)
        ax.set_title(
            f"swing foot above the step edges, {flight} ({course.rise * 100:.0f} x {course.tread * 100:.0f} cm)"
        )
        ax.set_ylabel("clearance [m]")
        for i, c in enumerate(MODES, start=1):
            n = numbers[c]
            ax.annotate(
                f"{'ok' if n['success'] else 'FAIL'}\nstep rfx {n['step_reflexes']}\nshin {n['shin_contacts']}",
                (i, ax.get_ylim()[1]),
                ha="center",
                va="top",
                fontsize=8,
            )
    fig.tight_layout()
    png = out_dir / "stairs.png"
    fig.savefig(png, dpi=120)
    plt.close(fig)
    ok = numbers["vision+stair_mode"]["success"]
    flights = f"{course.count} up" + (f", {course.count} down" if course.down else " (no down flight)")
    summary = (
        f"{course.rise * 100:g} x {course.tread * 100:g} cm steps, {flights}: blind "
        f"{'reached' if numbers['blind']['success'] else 'did not reach'} the goal, vision "
        f"{'did' if numbers['vision']['success'] else 'did not'}, vision + stair mode "
        f"{'did' if ok else 'did not'}"
    )
    return ExperimentResult("stairs", numbers, PAPER, [str(png)], passed=ok, summary=summary)


QUICK_COURSE = StairsCourse(count=1, x_up=0.8, down=False, goal_after_m=0.6)  # the quick variant's course

EXPERIMENT = Experiment(
    "stairs",
    "Section VII-B: stairs 14 x 48 cm up and down, blind vs vision vs stair mode",
    run,
    quick=partial(run, course=QUICK_COURSE),
)
