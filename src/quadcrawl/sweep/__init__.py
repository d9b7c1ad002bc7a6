"""Sweeps: many headless runs of one scenario over seeds, grids and random draws, on a process pool or Ray.

``quadcrawl sweep SPEC.toml [--workers N] [--ray ADDRESS|local] [--out DIR]`` and :func:`run_sweep`:

- :mod:`.spec` reads the sweep file (format in the README, "Sweeps") and checks its form;
- :mod:`.expand` makes the runs (seeds x grid cells, each run's draws from its seed) and validates each
  run's scenario through the ``--set`` language;
- :mod:`.execute` runs each run as one task of :func:`~.execute.run_one` on a local process pool or on
  Ray, a crash being a row with its error;
- :mod:`.store` appends each finished row to ``DIR/runs.jsonl`` (what resuming reads) and writes
  ``DIR/runs.parquet`` from it;
- :mod:`.summary` writes ``DIR/summary.md``: success rates per cell with 95 % Wilson intervals, medians, a
  plot per varied parameter.
"""

from __future__ import annotations

import os
import shutil
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from quadcrawl.sweep.execute import ProcessExecutor, RayExecutor, RunFn, run_one
from quadcrawl.sweep.expand import Run, expand
from quadcrawl.sweep.spec import SweepError, SweepSpec, load_spec, parse_spec
from quadcrawl.sweep.store import LOG_NAME, PARQUET_NAME, append_row, read_log, write_parquet
from quadcrawl.sweep.summary import wilson_interval, write_summary

__all__ = [
    "Run",
    "SweepError",
    "SweepResult",
    "SweepSpec",
    "expand",
    "load_spec",
    "parse_spec",
    "run_one",
    "run_sweep",
    "wilson_interval",
]


@dataclass
class SweepResult:
    """What a sweep left in ``out_dir``: a row per run done (in run order), how many ran now, how many
    crashed (now or before), the wall time of this invocation [s]."""

    out_dir: Path
    rows: list[dict[str, Any]]
    total: int
    executed: int
    crashed: int
    wall_s: float
    executor: str

    @property
    def complete(self) -> bool:
        return len(self.rows) == self.total


def _restamp(row: dict[str, Any], run: Run) -> dict[str, Any]:
    """A logged row under the current sweep's bookkeeping (the scenario is the same; its place may not be)."""
    kept = {k: v for k, v in row.items() if not k.startswith("vary.") and k not in ("run", "seed", "cell")}
    return {
        "run": run.index,
        "seed": run.seed,
        "cell": run.cell,
        **{f"vary.{k}": v for k, v in run.values.items()},
        **kept,
    }


def run_sweep(
    spec: str | Path | SweepSpec,
    out_dir: str | Path | None = None,
    *,
    workers: int | None = None,
    ray: str | None = None,
    progress: bool = True,
    fn: RunFn = run_one,
) -> SweepResult:
    """Run the sweep ``spec`` (a file or a parsed spec) into ``out_dir`` (default ``runs/sweeps/NAME``),
    skipping the runs its log already holds. ``workers``: processes of the local pool (default: the CPU
    count) or, with ``ray``, the CPUs of a local Ray (``ray="local"``) or the runs in flight on a cluster
    (``ray="ADDRESS"``). Raises :class:`SweepError` for bad input before any run starts."""
    t0 = time.perf_counter()
    if not isinstance(spec, SweepSpec):
        spec = load_spec(spec)
    if workers is not None and workers < 1:
        raise SweepError(f"--workers: {workers} must be >= 1")
    runs = expand(spec)
    out = Path(out_dir) if out_dir is not None else Path("runs") / "sweeps" / spec.name
    out.mkdir(parents=True, exist_ok=True)
    copy = out / "sweep.toml"
    if Path(spec.source).is_file() and not (copy.exists() and copy.samefile(spec.source)):
        shutil.copyfile(spec.source, copy)  # what was run, beside its results
    log_path = out / LOG_NAME
    logged = read_log(log_path)
    todo = [r for r in runs if r.key not in logged]
    executor = RayExecutor(ray, workers, fn) if ray is not None else ProcessExecutor(workers or os.cpu_count() or 1, fn)
    from tqdm import tqdm

    bar = tqdm(
        total=len(runs),
        initial=len(runs) - len(todo),
        desc=f"sweep {spec.name}",
        unit="run",
        file=sys.stderr,
        disable=not progress,
        dynamic_ncols=True,
    )
    executed = 0
    try:
        with log_path.open("a+", encoding="utf-8") as fh:
            if fh.tell() > 0:
                fh.seek(fh.tell() - 1)
                if fh.read(1) != "\n":
                    fh.write("\n")  # after the line an interruption cut short
            for row in executor.rows(todo):
                append_row(fh, row)
                logged[row["key"]] = row
                executed += 1
                bar.update(1)
                if row["status"] == "crashed":
                    bar.set_postfix_str(f"crashed {sum(r['status'] == 'crashed' for r in logged.values())}")
    finally:
        bar.close()
        executor.close()
        rows = [_restamp(logged[r.key], r) for r in runs if r.key in logged]
        write_parquet(rows, out / PARQUET_NAME)
        write_summary(spec, rows, out, len(runs))
    crashed = sum(r["status"] == "crashed" for r in rows)
    return SweepResult(out, rows, len(runs), executed, crashed, time.perf_counter() - t0, executor.label)
