"""The report's page: ``index.html`` from the Jinja2 templates in ``quadcrawl/report/templates/``, and the
bench's plot. Numbers are formatted here; the layout is the templates'."""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Any

__all__ = ["flatten", "plot_bench", "verdict", "write_page"]

MAX_ROWS = 60  # rows of one numbers table; the rest are in numbers.json
TICK_ROWS = (  # bench figure key -> label
    ("controller_tick_us", "controller tick (all)"),
    ("trunk_tick_us", "trunk tick (250 Hz)"),
    ("impedance_tick_us", "impedance tick (1 kHz)"),
    ("physics_step_us", "physics step"),
    ("height_map_scan_us", "height map scan"),
)


def fmt(value: Any) -> str:
    """A value as the page shows it: floats to 4 significant digits, None as n/a, short lists inline."""
    if value is None:
        return "n/a"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        if not math.isfinite(value):
            return str(value)
        return f"{value:.4g}"
    if isinstance(value, list | tuple):
        if all(not isinstance(v, dict | list | tuple) for v in value) and len(value) <= 12:
            return "[" + ", ".join(fmt(v) for v in value) + "]"
        return f"({len(value)} entries: see numbers.json)"
    return str(value)


def flatten(data: dict, prefix: str = "") -> list[tuple[str, str]]:
    """(dotted key, formatted value) rows of a nested dict, in its order."""
    rows: list[tuple[str, str]] = []
    for key, value in data.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict) and value:
            rows.extend(flatten(value, f"{name}."))
        else:
            rows.append((name, fmt(value)))
    return rows


def numbers_tables(numbers: dict, paper: dict) -> dict[str, Any]:
    """The paper's and our rows, the keys both give side by side (``both``), each table cut at MAX_ROWS."""
    ours, theirs = flatten(numbers), flatten(paper)
    ours_d = dict(ours)
    both = [(k, v, ours_d[k]) for k, v in theirs if k in ours_d]
    shared = {k for k, _, _ in both}
    ours = [(k, v) for k, v in ours if k not in shared]
    theirs = [(k, v) for k, v in theirs if k not in shared]
    return {
        "both": both,
        "paper": theirs,
        "ours": ours[:MAX_ROWS],
        "ours_left_out": max(0, len(ours) - MAX_ROWS),
    }


def verdict(part) -> tuple[str, str]:
    """(css class, words) of an experiment's verdict, from its ``passed`` (the experiment's own check)."""
    if part.status == "not run":
        return "none", "not run in this report"
    if part.status == "error":
        return "error", "failed to run"
    if part.passed is True:
        return "ok", "reproduced" + (" (shortened runs)" if part.quick_variant else "")
    if part.passed is False:
        return "bad", "differs" + (" (shortened runs)" if part.quick_variant else "")
    return "none", "no pass criterion" + (" in its shortened runs" if part.quick_variant else " given")


def scenario_outcome(part) -> tuple[str, str]:
    """(css class, words) of a scenario row."""
    m = part.metrics
    if part.status == "not run":
        return "none", "not run"
    if part.status == "error":
        return "error", "failed to run"
    if m.get("fell"):
        return "bad", "fell"
    if m.get("safe_stop"):
        return "bad", "safe stop"
    if part.duration_s is not None and part.full_duration_s is not None and part.duration_s < part.full_duration_s:
        if m.get("goal_reached"):
            return "ok", f"success (goal within {part.duration_s:g} s)"
        return "none", f"no fall; not scored (cut to {part.duration_s:g} of {part.full_duration_s:g} s)"
    if m.get("success"):
        return "ok", "success"
    return "bad", "goal not reached"


def bench_rows(figures: dict) -> list[tuple[str, str, str, str]]:
    rows = []
    for key, label in TICK_ROWS:
        st = figures.get(key) or {}
        if st.get("median") is not None:
            rows.append((label, fmt(st["median"]), fmt(st.get("p99")), fmt(st.get("max"))))
    return rows


def plot_bench(figures: dict, path: Path) -> None:
    """Bar chart of the bench's tick costs (median and p99 per kind of tick) into ``path`` (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    rows = [(label, figures[key]) for key, label in TICK_ROWS if (figures.get(key) or {}).get("median") is not None]
    y = np.arange(len(rows))
    fig, ax = plt.subplots(figsize=(8, 0.6 * len(rows) + 1.5), constrained_layout=True)
    ax.barh(y - 0.2, [r[1]["median"] for r in rows], height=0.4, label="median", color="tab:blue")
    ax.barh(y + 0.2, [r[1]["p99"] for r in rows], height=0.4, label="p99", color="tab:orange")
    ax.set_yticks(y, [r[0] for r in rows])
    ax.invert_yaxis()
    ax.set_xlabel("wall time per tick [us]")
    ax.set_title(
        f"bench: scenario {figures.get('scenario')!r}, {figures.get('sim_time_s')} s simulated, "
        f"{figures.get('realtime_factor')}x real time"
    )
    ax.legend()
    ax.grid(alpha=0.3, axis="x")
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _environment():
    import jinja2

    env = jinja2.Environment(
        loader=jinja2.PackageLoader("quadcrawl.report", "templates"),
        autoescape=jinja2.select_autoescape(["html", "j2"]),
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
    )
    env.filters["fmt"] = fmt
    env.globals.update(
        numbers_tables=numbers_tables, verdict=verdict, scenario_outcome=scenario_outcome, bench_rows=bench_rows
    )
    return env


def write_page(report) -> Path:
    """Render ``report`` into ``report.out_dir/index.html``; returns its path."""
    from quadcrawl import __version__
    from quadcrawl.report.build import QUICK_BENCH_S, QUICK_SCENARIO_S
    from quadcrawl.report.provenance import code_hash, full_experiments_switch, git_describe

    command = "quadcrawl report" + (" --quick" if report.quick else "")
    if report.only is not None:
        command += f" --only {','.join(report.only)}"
    if report.scenario_selection is not None:
        command += f" --scenarios {','.join(report.scenario_selection)}"
    if report.bench.status == "not run":
        command += " --no-bench"
    verdicts = [verdict(p)[1].split(" (")[0] for p in report.experiments]
    counts = {w: sum(v.startswith(w) for v in verdicts) for w in ("reproduced", "differs", "no pass", "not run")}
    counts["error"] = sum(p.status == "error" for p in report.experiments)
    html = (
        _environment()
        .get_template("index.html.j2")
        .render(
            r=report,
            command=command,
            version=__version__,
            code=code_hash(),
            git=git_describe(),
            full_experiments=full_experiments_switch(),
            python=sys.version.split()[0],
            quick_scenario_s=QUICK_SCENARIO_S,
            quick_bench_s=QUICK_BENCH_S,
            counts=counts,
        )
    )
    path = report.out_dir / "index.html"
    path.write_text(html, encoding="utf-8")
    return path
