"""Run (or reuse) every part of the report: the experiments, the scenario matrix and the bench.

Layout under the report folder ``DIR``: ``experiments/NAME/`` (``run_experiment``'s plots and numbers.json),
``scenarios/NAME/metrics.json``, ``bench/bench.json`` and ``bench/bench.png``, each folder with its
``provenance.json`` (see :mod:`quadcrawl.report.provenance` for when a stored result is reused), and
``index.html``. A part that raises is recorded with its error (``error.txt`` holds the traceback) and the
report goes on.
"""

from __future__ import annotations

import datetime as _dt
import json
import logging
import shlex
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from quadcrawl.errors import QuadcrawlError
from quadcrawl.report.provenance import is_fresh, provenance, stored_provenance, write_provenance

__all__ = [
    "QUICK_BENCH_S",
    "QUICK_SCENARIO_S",
    "BenchPart",
    "ExperimentPart",
    "Report",
    "ScenarioPart",
    "build_report",
    "parse_names",
]

log = logging.getLogger(__name__)

QUICK_SCENARIO_S = 8.0  # [s] quick mode: each built-in scenario runs at most this long
QUICK_BENCH_S = 5.0  # [s] quick mode: the bench's simulated time (its full run: bench.BENCH_DURATION_S)


@dataclass
class Part:
    """One part of the report: ``status`` is "ran", "reused", "error" or "not run" (left out by a selection)."""

    name: str
    status: str = "not run"
    wall_s: float | None = None  # [s] the run's wall time (the stored one for a reused part)
    made_at: str | None = None  # ISO date of the run
    git: str | None = None  # git describe of the code that made it
    error: str | None = None  # one line; the traceback is in error.txt
    command: str = ""  # the command that reproduces it


@dataclass
class ExperimentPart(Part):
    description: str = ""
    quick_variant: bool = False  # the experiment's shortened variant ran (quick mode with a quick variant)
    numbers: dict = field(default_factory=dict)
    paper: dict = field(default_factory=dict)
    passed: bool | None = None
    summary: str = ""
    images: list[str] = field(default_factory=list)  # relative to the report folder
    numbers_json: str | None = None  # relative to the report folder


@dataclass
class ScenarioPart(Part):
    description: str = ""
    duration_s: float | None = None  # [s] the run's duration (shortened in quick mode)
    full_duration_s: float | None = None  # [s] the scenario's own duration_s
    metrics: dict = field(default_factory=dict)


@dataclass
class BenchPart(Part):
    duration_s: float | None = None
    figures: dict = field(default_factory=dict)
    image: str | None = None


@dataclass
class Report:
    """Everything the page shows."""

    out_dir: Path
    quick: bool
    only: list[str] | None
    scenario_selection: list[str] | None
    experiments: list[ExperimentPart]
    scenarios: list[ScenarioPart]
    bench: BenchPart
    made_at: str
    wall_s: float = 0.0

    @property
    def errors(self) -> list[Part]:
        return [p for p in (*self.experiments, *self.scenarios, self.bench) if p.status == "error"]


def _now() -> str:
    return _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M:%S UTC")


def parse_names(text: str | None, known: list[str], option: str) -> list[str] | None:
    """The comma-separated names of ``text`` (None: all), each one of ``known``; QuadcrawlError naming the
    option and the unknown name otherwise."""
    if text is None:
        return None
    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise QuadcrawlError(f"{option}: {text!r} names nothing (give names separated by commas)")
    for n in names:
        if n not in known:
            raise QuadcrawlError(f"{option}: unknown name {n!r} (available: {', '.join(sorted(known))})")
    return list(dict.fromkeys(names))


def _rel(path: Path | str, root: Path) -> str:
    p = Path(path)
    try:
        return p.resolve().relative_to(root.resolve()).as_posix()
    except ValueError:
        return str(p)


def _run_part(part: Part, folder: Path, expected: dict, files: Callable[[], list[Path]], work: Callable[[], None],
              load: Callable[[], None], progress: Callable[[str], None]) -> None:  # fmt: skip
    """Reuse the result in ``folder`` when fresh (``load`` reads it), else run ``work`` (which writes it) and
    record its provenance; an exception is recorded on ``part``."""
    folder.mkdir(parents=True, exist_ok=True)
    try:
        if is_fresh(folder, expected, files()):
            try:
                load()
            except (OSError, ValueError, KeyError, TypeError):
                log.warning("report: %s: the stored result is unreadable, running it again", part.name)
            else:
                stored = stored_provenance(folder) or {}
                part.status, part.wall_s = "reused", stored.get("wall_s")
                part.made_at, part.git = stored.get("made_at"), stored.get("git")
                progress(f"{part.name}: reused (made {part.made_at})")
                return
        (folder / "error.txt").unlink(missing_ok=True)
        t0 = time.perf_counter()
        made_at = _now()
        work()
        part.wall_s = time.perf_counter() - t0
        write_provenance(folder, expected, part.wall_s, made_at)
        stored = stored_provenance(folder) or {}
        part.status, part.made_at, part.git = "ran", made_at, stored.get("git")
        progress(f"{part.name}: ran in {part.wall_s:.1f} s")
    except Exception as exc:  # noqa: BLE001 - one part's crash must not lose the others' hours of runs
        part.status = "error"
        part.error = f"{type(exc).__name__}: {' '.join(str(exc).split())}"
        (folder / "error.txt").write_text(traceback.format_exc())
        (folder / "provenance.json").unlink(missing_ok=True)
        log.warning("report: %s failed: %s", part.name, part.error)
        progress(f"{part.name}: FAILED ({part.error}; traceback in {folder / 'error.txt'})")


def _experiment_part(name: str, root: Path, quick: bool, progress: Callable[[str], None]) -> ExperimentPart:
    from quadcrawl.experiments import EXPERIMENTS, run_experiment

    exp = EXPERIMENTS[name]
    shortened = quick and exp.quick is not None
    part = ExperimentPart(
        name=name,
        description=exp.description,
        quick_variant=shortened,
        command=f"quadcrawl experiment {name}" + (" --quick" if shortened else ""),
    )
    base = root / "experiments"
    folder = base / name
    numbers_path = folder / "numbers.json"

    def files() -> list[Path]:
        try:
            data = json.loads(numbers_path.read_text())
        except (OSError, ValueError):
            return [numbers_path]
        return [numbers_path, *(folder / f for f in data.get("files", []))]

    def load() -> None:
        data = json.loads(numbers_path.read_text())
        part.numbers, part.paper = data.get("numbers", {}), data.get("paper", {})
        part.passed, part.summary = data.get("passed"), data.get("summary", "")
        part.images = [_rel(folder / f, root) for f in data.get("files", []) if f.endswith((".png", ".svg"))]
        part.numbers_json = _rel(numbers_path, root)

    def work() -> None:
        run_experiment(name, base, quick=quick)
        load()

    _run_part(part, folder, provenance(quick, part=f"experiment {name}"), files, work, load, progress)
    return part


def _scenario_part(name: str, description: str, root: Path, quick: bool, progress) -> ScenarioPart:
    from quadcrawl.sim.runner import RunOptions, run_scenario
    from quadcrawl.sim.scenario import apply_overrides, load_scenario, shortening_sets

    scn = load_scenario(name)
    duration = min(scn.duration_s, QUICK_SCENARIO_S) if quick else scn.duration_s
    sets = shortening_sets(scn, duration)[1:] if duration < scn.duration_s else []  # [0]: the duration itself
    command = f"quadcrawl run {name}" + (f" --duration {duration:g}" if duration < scn.duration_s else "")
    part = ScenarioPart(
        name=name,
        description=description,
        duration_s=duration,
        full_duration_s=scn.duration_s,
        command=" ".join([command, *(f"--set {shlex.quote(s)}" for s in sets)]),
    )
    folder = root / "scenarios" / name
    metrics_path = folder / "metrics.json"

    def load() -> None:
        part.metrics = json.loads(metrics_path.read_text())

    def work() -> None:
        run = apply_overrides(scn, duration_s=duration, sets=sets)
        run_scenario(run, RunOptions(out_dir=folder, write_log=False))
        load()

    expected = provenance(quick, part=f"scenario {name}", duration_s=duration, sets=sets)
    _run_part(part, folder, expected, lambda: [metrics_path], work, load, progress)
    return part


def _bench_part(root: Path, quick: bool, progress) -> BenchPart:
    from quadcrawl.bench import BENCH_DURATION_S

    duration = QUICK_BENCH_S if quick else BENCH_DURATION_S
    part = BenchPart(
        name="bench",
        duration_s=duration,
        command="quadcrawl bench" + (f" --duration {duration:g}" if duration != BENCH_DURATION_S else ""),
    )
    folder = root / "bench"
    json_path, png = folder / "bench.json", folder / "bench.png"

    def load() -> None:
        part.figures = json.loads(json_path.read_text())
        part.image = _rel(png, root)

    def work() -> None:
        from quadcrawl.bench import run_bench
        from quadcrawl.report.render import plot_bench

        figures = run_bench(duration_s=duration)
        json_path.write_text(json.dumps(figures, indent=2) + "\n")
        plot_bench(figures, png)
        load()

    expected = provenance(quick, part="bench", duration_s=duration)
    _run_part(part, folder, expected, lambda: [json_path, png], work, load, progress)
    return part


def check_out_dir(out_dir: Path) -> Path:
    """``out_dir`` as a folder to write into; QuadcrawlError when it is a file or cannot be made."""
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise QuadcrawlError(f"--out: {out_dir} is a file, not a folder")
    for parent in out_dir.parents:
        if parent.exists() and not parent.is_dir():
            raise QuadcrawlError(f"--out: {parent} (in {out_dir}) is a file, not a folder")
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise QuadcrawlError(f"--out: cannot make the folder {out_dir}: {exc.strerror or exc}") from None
    return out_dir


def build_report(
    out_dir: Path | str,
    quick: bool = False,
    only: list[str] | None = None,
    scenarios: list[str] | None = None,
    bench: bool = True,
    progress: Callable[[str], None] | None = None,
) -> tuple[Report, Path]:
    """Run or reuse every experiment (``only``: just these), every built-in scenario (``scenarios``: just
    these) and the bench (unless not ``bench``), then write ``out_dir/index.html``. Returns the report and
    the page's path.

    Names are checked (QuadcrawlError naming the unknown one) before anything runs. ``quick``: each
    experiment's quick variant (where it has one), the scenarios cut to ``QUICK_SCENARIO_S`` and the bench to
    ``QUICK_BENCH_S``; reused results must come from the same mode.
    """
    from quadcrawl.experiments import EXPERIMENTS
    from quadcrawl.report.render import write_page
    from quadcrawl.sim.scenario import builtin_scenarios

    root = check_out_dir(Path(out_dir))
    builtins = builtin_scenarios()
    if only is not None:
        only = parse_names(",".join(only), list(EXPERIMENTS), "--only")
    if scenarios is not None:
        scenarios = parse_names(",".join(scenarios), list(builtins), "--scenarios")
    t0 = time.perf_counter()
    made_at = _now()
    todo = [n for n in EXPERIMENTS if only is None or n in only]
    todo_s = [n for n in sorted(builtins) if scenarios is None or n in scenarios]
    total = len(todo) + len(todo_s) + int(bench)
    count = [0]

    def say(line: str) -> None:
        count[0] += 1
        if progress is not None:
            progress(f"[{count[0]}/{total}] {line}")

    experiments = []
    for name, exp in EXPERIMENTS.items():
        if name in todo:
            experiments.append(_experiment_part(name, root, quick, lambda s: say(f"experiment {s}")))
        else:
            experiments.append(ExperimentPart(name=name, description=exp.description,
                                              command=f"quadcrawl experiment {name}"))  # fmt: skip
    rows = []
    for name in sorted(builtins):
        if name in todo_s:
            rows.append(_scenario_part(name, builtins[name], root, quick, lambda s: say(f"scenario {s}")))
        else:
            rows.append(ScenarioPart(name=name, description=builtins[name], command=f"quadcrawl run {name}"))
    bench_part = _bench_part(root, quick, say) if bench else BenchPart(name="bench", command="quadcrawl bench")
    report = Report(root, quick, only, scenarios, experiments, rows, bench_part, made_at)
    report.wall_s = time.perf_counter() - t0
    return report, write_page(report)
