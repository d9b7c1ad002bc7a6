"""A sweep's summary: ``summary.md`` with the success rate per grid cell and its 95 % Wilson interval, the
medians of every other numeric column per cell, and ``plots/PARAM.png``, one figure per varied parameter
(success rate against the value with Wilson intervals, and each run's distance)."""

from __future__ import annotations

import math
import re
import statistics
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from quadcrawl.sweep.expand import cell_values, toml_value
from quadcrawl.sweep.spec import SweepSpec

__all__ = ["Z95", "wilson_interval", "write_summary"]

Z95 = 1.959963984540054  # the standard normal's 97.5 % quantile
_HEADLINE = ("distance_m", "mean_speed_mps", "time_to_goal_s", "max_torque_ratio", "run_wall_s")
_BOOKKEEPING = ("run", "cell", "seed")


def wilson_interval(successes: int, n: int, z: float = Z95) -> tuple[float, float] | None:
    """The Wilson score interval of a binomial proportion: ``successes`` of ``n`` (None when n = 0).

    p = k/n; centre (p + z^2/2n) / (1 + z^2/n); half-width z / (1 + z^2/n) * sqrt(p(1-p)/n + z^2/4n^2).
    """
    if n <= 0:
        return None
    if not 0 <= successes <= n:
        raise ValueError(f"successes {successes} must be in [0, {n}]")
    p = successes / n
    z2 = z * z
    denom = 1.0 + z2 / n
    centre = (p + z2 / (2 * n)) / denom
    half = z / denom * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n))
    return max(0.0, centre - half), min(1.0, centre + half)


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def _fmt(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def _median(rows: Sequence[Mapping[str, Any]], column: str) -> float | None:
    values = [r[column] for r in rows if _is_number(r.get(column))]
    return statistics.median(values) if values else None


def _rate(rows: Sequence[Mapping[str, Any]]) -> tuple[int, int, tuple[float, float] | None]:
    ok = [r for r in rows if r.get("status") == "ok"]
    k = sum(bool(r.get("success")) for r in ok)
    return k, len(ok), wilson_interval(k, len(ok))


def _numeric_columns(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    seen: dict[str, None] = {}
    for r in rows:
        for k, v in r.items():
            if _is_number(v) and k not in _BOOKKEEPING and not k.startswith("vary."):
                seen[k] = None
    return list(seen)


def _slug(key: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", key)


def _groups(rows: Sequence[Mapping[str, Any]], column: str) -> tuple[list[tuple[Any, str, list]], bool]:
    """Rows grouped by their value of ``column``: (x position, label, rows), and whether the values are
    categories (placed at 0, 1, ...) rather than numbers. Many distinct numbers (draws) are binned into up to
    6 equal-count bins, placed at their median value."""
    distinct: list[Any] = []
    for r in rows:
        if r.get(column) not in distinct:
            distinct.append(r.get(column))
    if not all(_is_number(v) for v in distinct):
        return [(i, toml_value(v), [r for r in rows if r.get(column) == v]) for i, v in enumerate(distinct)], True
    if len(distinct) <= 8:
        return [(v, toml_value(v), [r for r in rows if r.get(column) == v]) for v in sorted(distinct)], False
    ordered = sorted(rows, key=lambda r: r[column])
    bins = min(6, len(ordered))
    out = []
    for b in range(bins):
        part = ordered[b * len(ordered) // bins : (b + 1) * len(ordered) // bins]
        if part:
            label = f"{part[0][column]:.3g}-{part[-1][column]:.3g}"
            out.append((statistics.median(r[column] for r in part), label, part))
    return out, False


def _plot(spec: SweepSpec, key: str, rows: Sequence[Mapping[str, Any]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    column = f"vary.{key}"
    groups, categorical = _groups(rows, column)
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 3.8))
    xs, rates, lo, hi = [], [], [], []
    for x, _label, part in groups:
        k, n, ci = _rate(part)
        if ci is not None:
            xs.append(x)
            rates.append(k / n)
            lo.append(k / n - ci[0])
            hi.append(ci[1] - k / n)
    ax1.errorbar(xs, rates, yerr=[lo, hi], fmt="o-", capsize=4)
    ax1.set_ylim(-0.05, 1.05)
    ax1.set_ylabel("success rate (95 % Wilson)")
    ax1.set_xlabel(key)
    where = {label: x for x, label, _ in groups}
    for success, colour in ((True, "tab:green"), (False, "tab:red")):
        pts = [
            (where[toml_value(r.get(column))] if categorical else r[column], r["distance_m"])
            for r in rows
            if _is_number(r.get("distance_m")) and bool(r.get("success")) == success
        ]
        if pts:
            ax2.scatter(*zip(*pts, strict=True), s=14, color=colour, label="succeeded" if success else "failed")
    if categorical or all(label == toml_value(x) for x, label, _ in groups):  # not binned: a tick per value
        for ax in (ax1, ax2):
            ax.set_xticks([g[0] for g in groups], [g[1] for g in groups])
    ax2.set_xlabel(key)
    ax2.set_ylabel("distance_m per run [m]")
    if ax2.collections:
        ax2.legend(loc="best", fontsize=8)
    fig.suptitle(f"{spec.name}: {key}")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def write_summary(spec: SweepSpec, rows: Sequence[Mapping[str, Any]], out_dir: Path, total: int) -> Path:
    """Write ``out_dir/summary.md`` (and ``out_dir/plots/*.png``) for ``rows`` of a sweep of ``total`` runs."""
    cells = cell_values(spec)
    by_cell: list[list[Mapping[str, Any]]] = [[] for _ in cells]
    for r in rows:
        by_cell[r["cell"]].append(r)
    crashed = [r for r in rows if r.get("status") == "crashed"]
    lines = [f"# Sweep {spec.name}", ""]
    if spec.description:
        lines += [spec.description.strip(), ""]
    base = spec.scenario or f"generator {spec.generator}"
    lines += [
        f"Scenario: {base}; {len(spec.seeds)} seeds; {len(cells)} grid cell(s); {len(rows)} of {total} runs done, "
        f"{len(crashed)} crashed. Source: `{spec.source}`.",
        "",
    ]
    if spec.sets:
        lines += ["Fixed: " + ", ".join(f"`{k}={toml_value(v)}`" for k, v in spec.sets.items()), ""]
    if spec.draws:
        shown = ", ".join(f"`{k}` {d.kind} {list(d.args)}" for k, d in spec.draws.items())
        lines += [f"Drawn per run from its seed: {shown}.", ""]
    lines += [
        "Success rate over the runs that executed (crashed runs are counted apart), with its 95 % Wilson "
        "interval; medians over the runs that executed.",
        "",
    ]
    axes = list(spec.grid)
    headline = [c for c in _HEADLINE if any(c in r for r in rows)]
    head = ["cell", *[f"`{a}`" for a in axes], "runs", "crashed", "succeeded", "rate", "95 % CI"]
    head += [f"median {c}" for c in headline]
    lines += ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    for i, (values, part) in enumerate(zip(cells, by_cell, strict=True)):
        k, n, ci = _rate(part)
        ok = [r for r in part if r.get("status") == "ok"]
        cols = [str(i), *[toml_value(values[a]) for a in axes], str(len(part))]
        cols += [str(len(part) - n), f"{k}/{n}", _fmt(k / n if n else None)]
        cols += [f"[{ci[0]:.3f}, {ci[1]:.3f}]" if ci else "-"]
        cols += [_fmt(_median(ok, c)) for c in headline]
        lines.append("| " + " | ".join(cols) + " |")
    lines.append("")

    numeric = [c for c in _numeric_columns(rows) if c not in headline]
    if numeric:
        lines += ["## Medians of every other numeric column, per cell", ""]
        lines += ["| column | " + " | ".join(f"cell {i}" for i in range(len(cells))) + " |"]
        lines += ["| --- |" + " --- |" * len(cells)]
        oks = [[r for r in part if r.get("status") == "ok"] for part in by_cell]
        for c in numeric:
            lines.append(f"| `{c}` | " + " | ".join(_fmt(_median(ok, c)) for ok in oks) + " |")
        lines.append("")

    if spec.varied and rows:
        plots = out_dir / "plots"
        plots.mkdir(exist_ok=True)
        lines += ["## Per varied parameter", ""]
        for key in spec.varied:
            name = f"{_slug(key)}.png"
            _plot(spec, key, rows, plots / name)
            lines += [f"![{key}](plots/{name})", ""]

    if crashed:
        lines += ["## Crashed runs", "", "| run | seed | error |", "| --- | --- | --- |"]
        for r in crashed[:50]:
            lines.append(f"| {r['run']} | {r['seed']} | {str(r.get('error')).replace('|', '/')} |")
        if len(crashed) > 50:
            lines.append(f"| ... | | {len(crashed) - 50} more in runs.parquet |")
        lines.append("")
    path = out_dir / "summary.md"
    path.write_text("\n".join(lines))
    return path
