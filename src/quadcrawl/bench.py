"""``quadcrawl bench``: controller cost and simulation speed, measured on one fixed closed-loop run.

The controller's cost is given over all ticks and, separately, over its trunk ticks (250 Hz: estimation,
planner, GRF QP, IK) and its impedance-only ticks (1 kHz: the joint PD alone), besides the physics step and
the closed loop's real-time factor (simulated time / wall time, observers included)."""

from __future__ import annotations

import platform
from typing import Any

from quadcrawl.sim.runner import RunOptions, run_scenario
from quadcrawl.sim.scenario import apply_overrides, load_scenario

__all__ = ["BENCH_DURATION_S", "BENCH_SCENARIO", "format_bench", "run_bench"]

BENCH_SCENARIO = "flat"  # the fixed scenario: the blind crawl at 0.1 m/s on flat ground


BENCH_DURATION_S = 20.0  # [s] simulated in the fixed scenario


def run_bench(
    duration_s: float | None = None, scenario: str | None = None, perception_mode: str | None = None
) -> dict[str, Any]:
    """Run the bench scenario for ``duration_s`` (default 20 s) or ``scenario`` (a built-in name or a TOML
    path; default: its whole run, to its goal or its duration) once and return its figures (times in
    microseconds). ``perception_mode`` overrides the scenario's; with a height map the figures add its
    scans' cost (``height_map_scan_us``) and their share of the closed loop's wall time (``height_map_wall_share``)."""
    scn = load_scenario(scenario or BENCH_SCENARIO)
    if duration_s is not None or scenario is None:
        scn = apply_overrides(scn, duration_s=BENCH_DURATION_S if duration_s is None else duration_s)
    if perception_mode is not None:
        scn = apply_overrides(scn, perception_mode=perception_mode)
    m = run_scenario(scn, RunOptions(write_log=False)).metrics
    return {
        "scenario": scn.name,
        "sim_time_s": m["sim_time_s"],
        "controller_tick_us": m["controller_tick_us"],
        "trunk_tick_us": m["trunk_tick_us"],
        "impedance_tick_us": m["impedance_tick_us"],
        "physics_step_us": m["physics_step_us"],
        "realtime_factor": m["realtime_factor"],
        "perception": scn.perception.mode,
        "height_map_scan_us": m.get("height_map_scan_us"),
        "height_map_wall_share": m.get("height_map_wall_share"),
        "machine": f"{platform.machine()} {platform.processor() or ''}".strip(),
        "python": platform.python_version(),
    }


def format_bench(f: dict[str, Any]) -> str:
    """Human-readable table of :func:`run_bench`'s figures."""

    def row(label: str, key: str) -> str:
        st = f[key]
        if st["median"] is None:
            return f"  {label:<26} no such ticks"
        return f"  {label:<26} median {st['median']:8.1f} us   p99 {st['p99']:8.1f} us   max {st['max']:8.1f} us"

    lines = [
        f"quadcrawl bench: scenario {f['scenario']!r}, {f['sim_time_s']} s simulated",
        row("controller tick (all)", "controller_tick_us"),
        row("  trunk tick (250 Hz)", "trunk_tick_us"),
        row("  impedance tick (1 kHz)", "impedance_tick_us"),
        row("physics step", "physics_step_us"),
    ]
    if (f.get("height_map_scan_us") or {}).get("median") is not None:
        share = f.get("height_map_wall_share")
        lines.append(row("height map scan", "height_map_scan_us"))
        lines.append(
            f"  height map                 {100 * share:.1f} % of the closed loop" if share is not None else ""
        )
    lines.append(f"  closed loop                {f['realtime_factor']}x real time")
    return "\n".join(line for line in lines if line)
