"""Command line: ``quadcrawl run | list | bench | experiment | sweep | report | view``, a thin layer over factories.

Exit status: 0 success, 1 the scenario's success criteria failed, 2 bad input (one line on stderr).
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import os
import sys
import time
from pathlib import Path

from quadcrawl import __version__
from quadcrawl.errors import QuadcrawlError

__all__ = ["main"]


class _Progress:
    """A one-line progress bar on stderr (only on a terminal)."""

    def __init__(self, label: str) -> None:
        self.label = label
        self.t0 = time.perf_counter()
        self.last = -1

    def __call__(self, frac: float) -> None:
        pct = int(frac * 100)
        if pct == self.last:
            return
        self.last = pct
        width = 30
        filled = int(frac * width)
        elapsed = time.perf_counter() - self.t0
        eta = elapsed / frac - elapsed if frac > 0 else 0.0
        bar = "#" * filled + "-" * (width - filled)
        sys.stderr.write(f"\r{self.label} [{bar}] {pct:3d}%  {elapsed:5.1f}s elapsed, {eta:5.1f}s left ")
        if frac >= 1.0:
            sys.stderr.write("\n")
        sys.stderr.flush()


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="quadcrawl",
        description="HyQ crawling over rough terrain in MuJoCo (Focchi et al.'s heuristic framework).",
    )
    p.add_argument("--version", action="version", version=f"quadcrawl {__version__}")
    p.add_argument("-v", "--verbose", action="store_true", help="log progress of the library (INFO)")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    r = sub.add_parser(
        "run",
        help="run a scenario headless and write its metrics",
        description="Run a scenario (a built-in name or a TOML file) headless. Writes "
        "DIR/metrics.json and DIR/log.npz (and DIR/video.mp4 with --video). Exit 0 when "
        "the scenario's success criteria hold, 1 when not, 2 for bad input.",
    )
    r.add_argument("scenario", help="built-in scenario name (see 'quadcrawl list') or path to a .toml file")
    r.add_argument("--seed", type=int, help="random seed (terrain, disturbances, sensor noise)")
    r.add_argument("--duration", type=float, help="simulated duration [s] (overrides duration_s)")
    r.add_argument("--perception", choices=["blind", "vision", "auto"], help="perception mode")
    r.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a scenario field, e.g. controller.kp_joint=300 or command.vx=0.05",
    )
    r.add_argument(
        "--robot",
        help="the robot, overriding the scenario's: a built-in name (hyq, anymal_c, a1, go1, laikago)",
    )
    r.add_argument("--out", type=Path, help="output folder (default runs/SCENARIO)")
    r.add_argument("--video", action="store_true", help="write DIR/video.mp4 from a camera following the robot")
    r.add_argument(
        "--video-speed",
        type=float,
        default=1.0,
        metavar="X",
        help="the video plays X times faster than real time (rendering takes 1/X of the time; default 1)",
    )
    r.add_argument(
        "--rerun",
        type=Path,
        metavar="FILE.rrd",
        help="record the run for the Rerun viewer (trunk, feet, GRFs, CoM, support polygon, swings, reflexes, "
        "height map on the sim_time timeline); open it with 'rerun FILE.rrd' (needs quadcrawl[rerun])",
    )
    r.add_argument("--json", action="store_true", help="print the metrics JSON as the last line of stdout")
    r.add_argument("--quiet", action="store_true", help="no progress bar and no summary")

    sub.add_parser("list", help="list the built-in scenarios and experiments")

    b = sub.add_parser("bench", help="measure controller cost and simulation speed on a fixed scenario")
    b.add_argument("--json", action="store_true", help="print the figures as JSON on the last line")
    b.add_argument(
        "--duration",
        type=float,
        default=None,
        help="simulated seconds to run (default: 20 for the fixed scenario, the whole run for --scenario)",
    )
    b.add_argument(
        "--perception",
        choices=["blind", "vision", "auto"],
        default=None,
        help="perception mode (default: the scenario's); with a map the bench shows its cost",
    )
    b.add_argument(
        "--scenario",
        default=None,
        help="measure this scenario instead of the fixed one ('flat'), e.g. 'stones' for movable stones",
    )

    e = sub.add_parser("experiment", help="reproduce a figure or table of the paper")
    e.add_argument("name", help="experiment name, or 'all'")
    e.add_argument("--out", type=Path, default=Path("runs/experiments"), help="output folder")
    e.add_argument("--quick", action="store_true", help="the experiment's shortened variant, where it has one")

    rp = sub.add_parser(
        "report",
        help="run every experiment, the scenario matrix and the bench into one HTML page",
        description="Run (or reuse fresh results of) every experiment, every built-in scenario and the bench, "
        "and write DIR/index.html. A stored part is reused when the same sources (hash) made it in the same "
        "mode. Exit 0 when every part ran, 1 when some failed (the page says which), 2 for bad input.",
    )
    rp.add_argument("--out", type=Path, default=Path("runs/report"), help="output folder (default runs/report)")
    rp.add_argument(
        "--quick",
        action="store_true",
        help="shortened runs (a few minutes): the experiments' quick variants, scenarios and bench cut short",
    )
    rp.add_argument("--only", metavar="NAME,...", help="run only these experiments (the others are listed as not run)")
    rp.add_argument("--scenarios", metavar="NAME,...", help="run only these built-in scenarios in the matrix")
    rp.add_argument("--no-bench", action="store_true", help="leave the bench out (listed as not run)")

    w = sub.add_parser(
        "sweep",
        help="run a sweep: a scenario over seeds, grids and random draws, on a process pool or Ray",
        description="Run every run of a sweep file (seeds x grid, draws per seed) headless. Writes "
        "DIR/runs.parquet (a row per run, metrics flattened with dots), DIR/summary.md and DIR/plots/; "
        "an interrupted sweep resumes from DIR/runs.jsonl. Exit 0 when every run executed, 1 when some "
        "crashed, 2 for bad input.",
    )
    w.add_argument("spec", type=Path, help="sweep TOML file (see sweeps/ and the README's 'Sweeps')")
    w.add_argument("--workers", type=int, help="processes of the local pool, or CPUs of --ray local (default: all)")
    w.add_argument("--ray", metavar="ADDRESS", help="run on the Ray cluster at ADDRESS; 'local' starts one here")
    w.add_argument("--out", type=Path, help="output folder (default runs/sweeps/NAME)")
    w.add_argument("--quiet", action="store_true", help="no progress bar and no summary")

    v = sub.add_parser("view", help="open the MuJoCo viewer on a scenario (needs a display)")
    v.add_argument("scenario")
    v.add_argument("--seed", type=int)
    return p


def _load(args) -> object:
    from quadcrawl.sim.scenario import apply_overrides, load_scenario

    scn = load_scenario(args.scenario)
    return apply_overrides(
        scn,
        seed=getattr(args, "seed", None),
        duration_s=getattr(args, "duration", None),
        perception_mode=getattr(args, "perception", None),
        sets=[*(getattr(args, "set", ()) or ()), *([f"robot={args.robot}"] if getattr(args, "robot", None) else [])],
    )


def _summary(m: dict) -> str:
    status = "SUCCESS" if m["success"] else "FAILED"
    lines = [
        f"{m['scenario']} (seed {m['seed']}): {status}; fell={m['fell']}, goal_reached={m['goal_reached']}",
        f"  distance {m['distance_m']:.3f} m, mean speed {m['mean_speed_mps']:.3f} m/s, "
        f"sim {m['sim_time_s']:.1f} s in {m['wall_time_s']:.1f} s ({m['realtime_factor']}x real time)",
        f"  CoM tracking rms {m['com_tracking_rms_m']} m, GRF tracking rms {m['grf_tracking_rms_n']} N, "
        f"max torque ratio {m['max_torque_ratio']}, min stability margin {m['min_stability_margin_m']} m",
        f"  controller tick median {m['controller_tick_us']['median']} us, p99 {m['controller_tick_us']['p99']} us;"
        f" trunk ticks median {m['trunk_tick_us']['median']} us, impedance ticks {m['impedance_tick_us']['median']} us",
    ]
    lines += [f"  warning: {w}" for w in m["warnings"]]
    return "\n".join(lines)


def _make_dir(option: str, path: Path) -> None:
    """Create the folder ``path`` (and its parents) for ``option``'s output, or raise a QuadcrawlError naming the
    option, the path and why not."""
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise QuadcrawlError(f"{option}: cannot create the folder {str(path)!r}: {exc.strerror or exc}") from exc


def _cmd_run(args) -> int:
    from quadcrawl.sim.runner import RunOptions, run_scenario

    scn = _load(args)
    out = args.out or Path("runs") / scn.name
    if args.rerun is not None:
        from quadcrawl.sim.rerun_log import require_rerun

        if args.rerun.suffix != ".rrd":
            raise QuadcrawlError(f"--rerun: {str(args.rerun)!r} must name an .rrd file")
        require_rerun()  # before simulating: exit 2 when rerun-sdk is missing
    if not (math.isfinite(args.video_speed) and args.video_speed > 0.0):
        raise QuadcrawlError(f"--video-speed: must be a number > 0, got {args.video_speed!r}")
    _make_dir("--out", out)  # before simulating: a path that cannot be written names its option
    if args.rerun is not None:
        _make_dir("--rerun", args.rerun.parent)
    progress = None
    if not args.quiet and sys.stderr.isatty():
        progress = _Progress(scn.name)
    opts = RunOptions(
        out_dir=out, video=args.video, video_speed=args.video_speed, progress=progress, rerun_path=args.rerun
    )
    res = run_scenario(scn, opts)
    m = res.metrics
    if not args.quiet:
        print(_summary(m))
        print(
            f"  wrote {out / 'metrics.json'}"
            + (f", {out / 'video.mp4'}" if args.video else "")
            + (f", {args.rerun}" if args.rerun is not None else "")
        )
    if args.json:
        print(json.dumps(m))
    return 0 if m["success"] else 1


def _cmd_list(_args) -> int:
    from quadcrawl.sim.scenario import builtin_scenarios

    print("scenarios:")
    for name, desc in sorted(builtin_scenarios().items()):
        print(f"  {name:<20} {desc}")
    from quadcrawl.experiments import EXPERIMENTS

    print("experiments:")
    for name, exp in sorted(EXPERIMENTS.items()):
        print(f"  {name:<20} {exp.description}")
    from quadcrawl.robot.robots import robot_names

    print(f"robots (--robot NAME, or a robot table with a urdf): {', '.join(robot_names())}")
    return 0


def _cmd_bench(args) -> int:
    from quadcrawl.bench import format_bench, run_bench

    if args.duration is not None and args.duration <= 0:
        raise QuadcrawlError(f"--duration: {args.duration} must be > 0")
    figures = run_bench(duration_s=args.duration, scenario=args.scenario, perception_mode=args.perception)
    print(format_bench(figures))
    if args.json:
        print(json.dumps(figures))
    return 0


def _cmd_experiment(args) -> int:
    from quadcrawl.experiments import EXPERIMENTS, get_experiment, run_experiment

    names = sorted(EXPERIMENTS) if args.name == "all" else [get_experiment(args.name).name]
    ok = True
    for name in names:
        res = run_experiment(name, args.out, quick=args.quick)
        shortened = args.quick and EXPERIMENTS[name].quick is not None
        print(f"== {name}{' (quick: shortened runs)' if shortened else ''}: {res.summary}")
        for key, value in res.numbers.items():
            if not isinstance(value, dict | list):  # nested results are in numbers.json
                print(f"  {key}: {value}")
        for key, value in res.paper.items():
            print(f"  paper, {key}: {value}")
        print(f"  wrote {', '.join(res.files)} (numbers.json holds every measured number)")
        ok = ok and res.passed is not False
    return 0 if ok else 1


def _cmd_sweep(args) -> int:
    from quadcrawl.sweep import run_sweep

    try:
        res = run_sweep(args.spec, args.out, workers=args.workers, ray=args.ray, progress=not args.quiet)
    except KeyboardInterrupt:
        print("quadcrawl: interrupted; the finished runs are kept: run the same command to resume", file=sys.stderr)
        return 130
    if not args.quiet:
        ok = [r for r in res.rows if r["status"] == "ok"]
        print(
            f"sweep {args.spec}: {len(res.rows)} of {res.total} runs done ({res.executed} now, on {res.executor}), "
            f"{res.crashed} crashed, {sum(bool(r.get('success')) for r in ok)} of {len(ok)} succeeded; "
            f"wall time {res.wall_s:.1f} s"
        )
        print(f"  wrote {res.out_dir / 'runs.parquet'}, {res.out_dir / 'summary.md'}")
    return 1 if res.crashed else 0


def _cmd_report(args) -> int:
    from quadcrawl.experiments import EXPERIMENTS
    from quadcrawl.report import build_report, check_out_dir, parse_names
    from quadcrawl.sim.scenario import builtin_scenarios

    only = parse_names(args.only, list(EXPERIMENTS), "--only")  # bad input fails before anything runs
    scenarios = parse_names(args.scenarios, list(builtin_scenarios()), "--scenarios")
    check_out_dir(args.out)
    report, page = build_report(
        args.out,
        quick=args.quick,
        only=only,
        scenarios=scenarios,
        bench=not args.no_bench,
        progress=lambda s: print(s, file=sys.stderr),
    )
    print(f"wrote {page} ({report.wall_s:.0f} s)")
    for part in report.errors:
        print(f"  failed: {part.name}: {part.error}")
    return 1 if report.errors else 0


def _cmd_view(args) -> int:
    if sys.platform.startswith("linux") and not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
        raise QuadcrawlError(
            "view: no display found (DISPLAY is not set); use 'quadcrawl run SCENARIO --video' to watch a run"
        )
    from quadcrawl.sim.loop import ClosedLoop, scenario_commands
    from quadcrawl.sim.render import PassiveViewer
    from quadcrawl.sim.runner import scenario_controller
    from quadcrawl.sim.world import World

    scn = _load(args)
    ctrl = scenario_controller(scn)
    world = World(scn, ctrl.posture, robot=ctrl.robot)
    ClosedLoop(world, ctrl, scenario_commands(scn, ctrl)).run(scn.duration_s, [PassiveViewer()])
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``quadcrawl`` command."""
    args = _parser().parse_args(argv)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING, format="%(name)s: %(levelname)s: %(message)s"
    )
    handlers = {
        "run": _cmd_run,
        "list": _cmd_list,
        "bench": _cmd_bench,
        "experiment": _cmd_experiment,
        "sweep": _cmd_sweep,
        "report": _cmd_report,
        "view": _cmd_view,
    }
    try:
        return handlers[args.command](args)
    except QuadcrawlError as exc:
        print(f"quadcrawl: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"quadcrawl: error: {exc.strerror or exc}: {exc.filename or ''}".rstrip(": "), file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("quadcrawl: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
