"""The paper's "variable perception quality" (abstract, Sections IV-B/C): the map "degrades after a few steps,
due to sensing inaccuracies, slippage and unexpected disturbances"; blind stepping ignores it, vision uses it,
auto uses it as its measured quality allows.

HyQ crawls stairs of 12 cm x 48 cm, 3 steps up, a landing, 3 down (``StairsCourse`` of the stairs experiment),
at 0.1 m/s and the default parameters, once blind and then with perception ``vision`` and ``auto`` under each
map condition: a clean map, white noise per cell, a vertical drift per touchdown, a constant offset.
Measured per run: success (the goal past the bottom), the touchdown height error (RMS over the touchdowns of
the planned foothold's height minus the haptic touchdown height: what the foot met against what the planner
expected), the mean speed, the map's own error (metrics ``perception.map_error_rms_m``) and auto's layer
switches. The paper gives no numbers: it argues that a degraded map makes planned trajectories "inconsistent
in reality" and that the heuristic (blind) planner does not depend on it.

The default set is small (one seed, one level per kind: 9 runs, a few minutes); ``QUADCRAWL_FULL_EXPERIMENTS=1``
(or ``FULL = True``) runs three levels per kind on seeds 0-2. The quick variant: one step up (the stairs
experiment's ``QUICK_COURSE``), the clean map and the 5 cm offset, seed 0 (5 runs).
"""

from __future__ import annotations

import math
import os
from functools import partial
from pathlib import Path

import numpy as np

from quadcrawl.experiments import Experiment, ExperimentResult
from quadcrawl.experiments.stairs import QUICK_COURSE, StairsCourse, run_stairs

__all__ = ["CONDITIONS", "EXPERIMENT", "run"]

FULL = os.environ.get("QUADCRAWL_FULL_EXPERIMENTS", "") not in ("", "0")
COURSE = StairsCourse(rise=0.12, tread=0.48, count=3)
CONDITIONS_SMALL = {  # name -> perception keys
    "clean": {},
    "noise 2 cm": {"noise_std_m": 0.02},
    "drift 1 cm/step": {"drift_m_per_step": 0.01},
    "offset 5 cm": {"offset_m": 0.05},
}
CONDITIONS_FULL = {
    "clean": {},
    **{f"noise {v * 100:g} cm": {"noise_std_m": v} for v in (0.01, 0.02, 0.04)},
    **{f"drift {v * 100:g} cm/step": {"drift_m_per_step": v} for v in (0.005, 0.01, 0.02)},
    **{f"offset {v * 100:g} cm": {"offset_m": v} for v in (0.02, 0.05, 0.10)},
}
CONDITIONS = CONDITIONS_FULL if FULL else CONDITIONS_SMALL
CONDITIONS_QUICK = {name: CONDITIONS_SMALL[name] for name in ("clean", "offset 5 cm")}
SEEDS = (0, 1, 2) if FULL else (0,)
MODES = ("vision", "auto")
PAPER = {
    "claim": "the map degrades after a few steps; the heuristic planner does not need it, vision uses it "
    "according to its quality (abstract, Section IV)",
    "numbers": "none given",
}


def _one(perception: str, keys: dict, seed: int, course: StairsCourse = COURSE) -> dict:
    m, _, ctrl = run_stairs(course, perception, "auto", seed, extra={"perception": keys})
    errors = np.array(getattr(ctrl.planner, "touchdown_errors", []), dtype=float)
    perc = m.get("perception") or {}
    return {
        "success": bool(m["success"]),
        "touchdown_error_rms_m": round(float(np.sqrt(np.mean(errors**2))), 4) if errors.size else None,
        "mean_speed_mps": m["mean_speed_mps"],
        "distance_m": m["distance_m"],
        "step_reflexes": m["reflexes"]["step"],
        "map_error_rms_m": perc.get("map_error_rms_m"),
        "switches": perc.get("switches"),
    }


def _mean(rows: list[dict], key: str) -> float | None:
    vals = [r[key] for r in rows if r[key] is not None]
    return round(float(np.mean(vals)), 4) if vals else None


def run(
    out_dir: Path,
    conditions: dict[str, dict] | None = None,
    seeds: tuple[int, ...] | None = None,
    course: StairsCourse | None = None,
) -> ExperimentResult:
    """Blind, then vision and auto under each map condition (default ``CONDITIONS``) on ``course`` (default
    ``COURSE``) for ``seeds`` (default ``SEEDS``) into ``out_dir``: ``perception_quality.png``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    conditions = CONDITIONS if conditions is None else conditions
    seeds = SEEDS if seeds is None else seeds
    course = course or COURSE
    blind_rows = [_one("blind", {}, s, course) for s in seeds]
    results: dict[str, dict] = {}
    for name, keys in conditions.items():
        results[name] = {}
        for mode in MODES:
            rows = [_one(mode, keys, s, course) for s in seeds]
            results[name][mode] = {
                "success_rate": sum(r["success"] for r in rows) / len(rows),
                "touchdown_error_rms_m": _mean(rows, "touchdown_error_rms_m"),
                "mean_speed_mps": _mean(rows, "mean_speed_mps"),
                "map_error_rms_m": _mean(rows, "map_error_rms_m"),
                "switches": _mean(rows, "switches"),
                "runs": rows,
            }
    blind = {
        "success_rate": sum(r["success"] for r in blind_rows) / len(blind_rows),
        "touchdown_error_rms_m": _mean(blind_rows, "touchdown_error_rms_m"),
        "mean_speed_mps": _mean(blind_rows, "mean_speed_mps"),
        "runs": blind_rows,
    }
    numbers = {
        "course": {
            "rise_m": course.rise,
            "tread_m": course.tread,
            "steps_each_way": course.count,
            "down_flight": course.down,
        },
        "seeds": list(seeds),
        "full": FULL,
        "blind": blind,
        "conditions": results,
    }
    names = list(conditions)
    x = np.arange(len(names))
    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    for ax, key, label in zip(
        axes,
        ("success_rate", "touchdown_error_rms_m", "mean_speed_mps"),
        ("success rate", "touchdown height error RMS [m]", "mean speed [m/s]"),
        strict=True,
    ):
        for mode, marker in zip(MODES, ("o", "s"), strict=True):
            y = [results[n][mode][key] for n in names]
            ax.plot(x, [math.nan if v is None else v for v in y], marker=marker, label=mode)
        b = blind[key]
        if b is not None:
            ax.axhline(b, color="k", ls="--", label="blind")
        ax.set_xticks(x, names, rotation=30, ha="right")
        ax.set_title(label)
        ax.legend(fontsize=8)
    way = "up and down" if course.down else "up"
    fig.suptitle(f"stairs {course.count} x {course.rise * 100:.0f} x {course.tread * 100:.0f} cm {way}: map quality")
    fig.tight_layout()
    png = out_dir / "perception_quality.png"
    fig.savefig(png, dpi=120)
    plt.close(fig)
    worst_auto = min(results[n]["auto"]["success_rate"] for n in names)
    passed = worst_auto >= blind["success_rate"]  # the issue: auto does no worse than blind
    summary = f"blind success {blind['success_rate']:.0%}; auto worst {worst_auto:.0%}; vision " + ", ".join(
        f"{n}: {results[n]['vision']['success_rate']:.0%}" for n in names
    )
    return ExperimentResult("perception-quality", numbers, PAPER, [str(png)], passed=passed, summary=summary)


EXPERIMENT = Experiment(
    "perception-quality",
    "Map quality: success, touchdown height error and speed against map noise, drift and offset (blind, vision, auto)",
    run,
    quick=partial(run, conditions=CONDITIONS_QUICK, seeds=(0,), course=QUICK_COURSE),
)
