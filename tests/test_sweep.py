"""quadcrawl sweep: the sweep file's refusals, the runs it expands to and their draws, the Wilson interval in
closed form, and real sweeps on the process pool (rows, resume, a crashing run, a dying worker) and on Ray."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import pytest

from quadcrawl.cli import main
from quadcrawl.sweep import SweepError, expand, parse_spec, run_sweep, wilson_interval
from quadcrawl.sweep.execute import ProcessExecutor, crashed_row
from quadcrawl.sweep.expand import draw_value, toml_value
from quadcrawl.sweep.spec import Draw, load_spec
from quadcrawl.sweep.store import read_log

ROOT = Path(__file__).resolve().parents[1]


def _spec(text: str, tmp_path: Path, name: str = "s.toml"):
    path = tmp_path / name
    path.write_text(text)
    return load_spec(path)


# --- the sweep file ------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "named"),
    [
        ('scenario = "flat"', "seeds: is missing"),
        ('scenario = "flat"\nseeds = { first = 0 }', "seeds.count"),
        ('scenario = "flat"\nseeds = { first = 0, count = 0 }', "seeds.count: 0 must be >= 1"),
        ('scenario = "flat"\nseeds = { first = -1, count = 2 }', "seeds.first"),
        ('scenario = "flat"\nseeds = { first = 0, count = 2, step = 3 }', "unknown key 'step'"),
        ('scenario = "flat"\nseeds = [0, "a"]', "seeds[1]"),
        ('scenario = "flat"\nseeds = [0, true]', "seeds[1]"),
        ('scenario = "flat"\nseeds = [3, 3]', "listed twice"),
        ('scenario = "flat"\nseeds = []', "seeds: the list is empty"),
        ('scenario = "flat"\nseeds = 5', "seeds: 5 must be a table"),
        ("seeds = [0]", "scenario: give a scenario"),
        ('scenario = "flat"\ngenerator = "g.py:f"\nseeds = [0]', "scenario: give a scenario"),
        ('scenario = "flat"\ngenerator_ = 1\nseeds = [0]', "generator_: unknown key"),
        ('scenario = "flat"\nseeds = [0]\n[vary]\n"command.vx" = { normal = [0, 1] }', "unknown draw 'normal'"),
        ('scenario = "flat"\nseeds = [0]\n[vary]\n"command.vx" = { uniform = [0.2, 0.1] }', "upside down"),
        ('scenario = "flat"\nseeds = [0]\n[vary]\n"command.vx" = { uniform = [0.1] }', "must be [low, high]"),
        ('scenario = "flat"\nseeds = [0]\n[vary]\n"command.vx" = { uniform = [0, "x"] }', "two finite numbers"),
        ('scenario = "flat"\nseeds = [0]\n[vary]\n"terrain.0.count" = { integers = [1.5, 3] }', "two integers"),
        ('scenario = "flat"\nseeds = [0]\n[vary]\n"command.vx" = { uniform = [0, 1], choice = [1] }', "one draw"),
        ('scenario = "flat"\nseeds = [0]\n[vary]\n"command.vx" = []', "grid axis is empty"),
        ('scenario = "flat"\nseeds = [0]\n[vary]\n"command.vx" = [0.1, 0.1]', "0.1 is listed twice"),
        ('scenario = "flat"\nseeds = [0]\n[vary]\n"command.vx" = 0.1', "must be a list (a grid axis)"),
        ('scenario = "flat"\nseeds = [0]\n[vary]\nseed = [1, 2]', "vary.seed"),
        ('scenario = "flat"\nseeds = [0]\nset = 3', "set: 3 must be a table"),
        ('scenario = "flat"\nseeds = [0]\n[set]\n"command.vx" = 0.1\n[vary]\n"command.vx" = [0.1]', "also in [set]"),
        ('scenario = "flat"\nseeds = [0\n', "malformed TOML"),
    ],
)
def test_a_bad_sweep_file_is_refused_naming_the_key(tmp_path: Path, text: str, named: str) -> None:
    with pytest.raises(SweepError) as err:
        _spec(text, tmp_path)
    assert named in str(err.value)
    assert "s.toml" in str(err.value)


@pytest.mark.parametrize(
    ("text", "named"),
    [
        ('scenario = "no-such-course"\nseeds = [0]', "no-such-course"),
        ('scenario = "missing.toml"\nseeds = [0]', "missing.toml"),
        ('scenario = "flat"\nseeds = [0]\n[vary]\n"command.vxx" = [0.1]', "vxx"),
        ('scenario = "flat"\nseeds = [0]\n[vary]\n"command.vx" = ["fast"]', "command.vx"),
        ('scenario = "flat"\nseeds = [0]\n[vary]\n"terrain.3.height" = [0.1]', "terrain.3.height"),
        ('scenario = "flat"\nseeds = [0]\n[vary]\n"duration_s" = { uniform = [-5.0, -1.0] }', "duration_s"),
        ('generator = "gen.py:nope"\nseeds = [0]', "no function 'nope'"),
        ('generator = "absent.py:f"\nseeds = [0]', "file not found"),
    ],
)
def test_a_sweep_whose_runs_are_invalid_is_refused_before_running(tmp_path: Path, text: str, named: str) -> None:
    (tmp_path / "gen.py").write_text("def f(seed):\n    return {'name': 'g', 'duration_s': 1.0}\n")
    spec = _spec(text, tmp_path)
    with pytest.raises(SweepError) as err:
        expand(spec)
    assert named in str(err.value)


def test_the_cli_refuses_bad_input_with_status_2_and_one_line(tmp_path: Path, capsys) -> None:
    good = tmp_path / "good.toml"
    good.write_text('scenario = "flat"\nseeds = [0]\n')
    bad = tmp_path / "bad.toml"
    bad.write_text('scenario = "flat"\nseeds = { first = 0, count = "3" }\n')
    cases = [
        ([str(bad)], "seeds.count"),
        ([str(tmp_path / "absent.toml")], "file not found"),
        ([str(good), "--workers", "0"], "--workers: 0 must be >= 1"),
        ([str(good), "--ray", "127.0.0.1:1"], "--ray 127.0.0.1:1: "),  # nothing there (or no Ray installed)
    ]
    for args, named in cases:
        assert main(["sweep", *args, "--out", str(tmp_path / "out")]) == 2
        err = capsys.readouterr().err
        assert named in err and "Traceback" not in err
        assert len(err.strip().splitlines()) == 1


# --- the runs ------------------------------------------------------------------------------------------------


def test_runs_are_seeds_times_the_grid_with_reproducible_draws(tmp_path: Path) -> None:
    text = """
scenario = "template"
seeds = { first = 10, count = 3 }
[set]
duration_s = 5.0
[vary]
"command.vx" = [0.06, 0.08, 0.10]
"controller.step_reflex" = [true, false]
"terrain.0.angle_deg" = { uniform = [5.0, 18.0] }
"terrain.2.count" = { integers = [40, 80] }
"perception.mode" = { choice = ["blind", "vision"] }
"""
    spec = _spec(text, tmp_path)
    runs = expand(spec)
    assert len(runs) == 3 * 3 * 2
    assert [r.seed for r in runs[:7]] == [10] * 6 + [11]  # seeds outermost
    assert sorted({r.cell for r in runs}) == list(range(6))
    assert runs[1].values["command.vx"] == 0.06 and runs[1].values["controller.step_reflex"] is False
    for r in runs:
        sc = r.scenario
        assert sc["seed"] == r.seed and sc["duration_s"] == 5.0
        assert sc["command"]["vx"] == r.values["command.vx"]
        assert sc["terrain"][0]["angle_deg"] == r.values["terrain.0.angle_deg"]
        assert 5.0 <= r.values["terrain.0.angle_deg"] < 18.0
        assert sc["terrain"][2]["count"] == r.values["terrain.2.count"] and 40 <= sc["terrain"][2]["count"] <= 80
        assert sc["perception"]["mode"] == r.values["perception.mode"]
    # the same seed draws the same values in every cell; another seed other values; a second expansion the same
    for seed in (10, 11, 12):
        drawn = {tuple(r.values[k] for k in spec.draws) for r in runs if r.seed == seed}
        assert len(drawn) == 1
    assert len({r.values["terrain.0.angle_deg"] for r in runs}) == 3
    assert [(r.values, r.key) for r in expand(spec)] == [(r.values, r.key) for r in runs]
    assert len({r.key for r in runs}) == len(runs)
    # adding a varied key leaves the others' draws as they were
    more = _spec(text + '"start.yaw_deg" = { uniform = [-2.0, 2.0] }\n', tmp_path, "more.toml")
    assert [r.values["terrain.0.angle_deg"] for r in expand(more)] == [r.values["terrain.0.angle_deg"] for r in runs]


def test_draws_cover_their_range_and_both_ends_of_integers() -> None:
    ints = {draw_value(Draw("integers", (2, 4)), s, "k") for s in range(200)}
    assert ints == {2, 3, 4}
    u = [draw_value(Draw("uniform", (1.0, 3.0)), s, "k") for s in range(2000)]
    assert 1.0 <= min(u) < 1.05 and 2.95 < max(u) < 3.0
    assert abs(sum(u) / len(u) - 2.0) < 0.05  # mean (a+b)/2, sd of the mean 0.013
    picks = [draw_value(Draw("choice", ("a", "b", "c")), s, "k") for s in range(300)]
    assert {p: picks.count(p) for p in "abc"}.keys() == {"a", "b", "c"}
    assert draw_value(Draw("uniform", (1.0, 3.0)), 5, "k") != draw_value(Draw("uniform", (1.0, 3.0)), 5, "j")


@pytest.mark.parametrize(
    "value", [0.1, 1e-7, -3, True, "vision", [0.04, 0.12], [[1.5, 0.0], [2.6, 0.7]], {"vx": 0.1, "mode": "a b"}]
)
def test_values_go_through_the_set_syntax_unchanged(value) -> None:
    assert tomllib.loads(f"v = {toml_value(value)}")["v"] == value


def test_the_template_variants_sweep_is_the_benchmarks_generator() -> None:
    sys.path.insert(0, str(ROOT / "benchmarks"))
    try:
        from template_variants import variant
    finally:
        sys.path.pop(0)
    from quadcrawl.sim.scenario import parse_scenario, scenario_to_dict

    runs = expand(load_spec(ROOT / "sweeps" / "template_variants.toml"))
    assert [r.seed for r in runs] == list(range(1000, 1010))
    for r in runs[:3]:
        assert r.scenario == scenario_to_dict(parse_scenario(variant(r.seed), "x"))
    quick = expand(load_spec(ROOT / "sweeps" / "quick.toml"))
    assert len(quick) == 8 and all(r.scenario["duration_s"] <= 15.0 for r in quick)


@pytest.mark.parametrize("path", sorted((ROOT / "sweeps").glob("*.toml")), ids=lambda p: p.name)
def test_every_shipped_sweep_file_validates(path) -> None:
    """The sweep files in sweeps/ load and expand (every run's scenario validated) as `quadcrawl sweep` would."""
    runs = expand(load_spec(path))
    assert runs and len({r.key for r in runs}) == len(runs)


# --- the summary's statistics --------------------------------------------------------------------------------


def test_wilson_interval_against_hand_worked_values() -> None:
    # 8 of 10, z = 1.96: centre (0.8 + 0.192073) / 1.384146 = 0.716740, half-width
    # 1.959964 / 1.384146 * sqrt(0.016 + 0.0096037) = 0.226577 -> [0.490163, 0.943317]
    lo, hi = wilson_interval(8, 10)
    assert lo == pytest.approx(0.490163, abs=2e-6) and hi == pytest.approx(0.943317, abs=2e-6)
    # 0 of 4: [0, z^2/n / (1 + z^2/n)] = [0, 0.960365 / 1.960365] = [0, 0.489891]
    lo, hi = wilson_interval(0, 4)
    assert lo == pytest.approx(0.0, abs=1e-12) and hi == pytest.approx(0.489891, abs=2e-6)
    lo, hi = wilson_interval(4, 4)
    assert hi == pytest.approx(1.0, abs=1e-12) and lo == pytest.approx(1 - 0.489891, abs=2e-6)
    # large n: the normal approximation p +- z sqrt(p(1-p)/n)
    lo, hi = wilson_interval(5000, 10000)
    assert (hi - lo) / 2 == pytest.approx(1.959964 * math.sqrt(0.25 / 10000), rel=1e-3)
    assert wilson_interval(0, 0) is None
    with pytest.raises(ValueError):
        wilson_interval(3, 2)


# --- real sweeps ---------------------------------------------------------------------------------------------

TINY = """
scenario = "pull"
seeds = [0, 1]
[set]
duration_s = 0.5
[vary]
"disturbance.0.attach_in_base" = [[-0.6, 0.0, 0.08], [-3.0, 0.0, 0.08]]
"command.vx" = { uniform = [0.05, 0.10] }
"""


def test_a_tiny_sweep_on_the_process_pool_resumes_and_records_a_crash(tmp_path: Path, capsys) -> None:
    """Two seeds x two rope attachments, 0.5 s each: the attachment outside the trunk fails when the world is
    built (a crash inside the run), recorded with its error, the others run; the CLI says 1. Run again: nothing
    is run twice; with a row lost from the log (an interrupted sweep), only that run runs again."""
    spec = tmp_path / "tiny.toml"
    spec.write_text(TINY)
    out = tmp_path / "out"
    assert main(["sweep", str(spec), "--workers", "2", "--out", str(out)]) == 1
    assert "4 of 4 runs done (4 now" in capsys.readouterr().out

    import pyarrow.parquet as pq

    rows = pq.read_table(out / "runs.parquet").to_pylist()
    assert [r["run"] for r in rows] == [0, 1, 2, 3]
    assert [r["seed"] for r in rows] == [0, 0, 1, 1]
    assert [r["vary.disturbance.0.attach_in_base"][0] for r in rows] == [-0.6, -3.0, -0.6, -3.0]
    ok, bad = rows[0::2], rows[1::2]
    for r in ok:
        assert r["status"] == "ok" and r["error"] is None
        assert r["sim_time_s"] == pytest.approx(0.5, abs=0.01) and r["fell"] is False
        assert "reflexes.step" in r and "final_pose.x" in r and "controller_tick_us.median" in r
        assert r["scenario"] == "pull" and r["run_wall_s"] > 0
        assert json.loads(r["scenario_json"])["command"]["vx"] == r["vary.command.vx"]
    for r in bad:
        assert r["status"] == "crashed" and r["success"] is False
        assert "ScenarioError" in r["error"] and "attach_in_base" in r["error"] and "outside the trunk" in r["error"]
        assert r["distance_m"] is None
    assert rows[0]["vary.command.vx"] == rows[1]["vary.command.vx"] != rows[2]["vary.command.vx"]  # per seed
    summary = (out / "summary.md").read_text()
    assert "| 0 | [-0.6, 0.0, 0.08] | 2 | 0 | 0/2 |" in summary  # 0.5 s: the goal not reached, no fall
    assert "| 1 | [-3.0, 0.0, 0.08] | 2 | 2 | 0/0 |" in summary
    assert (out / "plots" / "command.vx.png").is_file()
    assert (out / "plots" / "disturbance.0.attach_in_base.png").is_file()

    again = run_sweep(spec, out, workers=2, progress=False)
    assert again.executed == 0 and len(again.rows) == 4 and again.crashed == 2
    log = out / "runs.jsonl"
    lines = log.read_text().splitlines()
    log.write_text("\n".join(lines[:1] + lines[2:]) + '\n{"run": 2, "key": "cut sh')  # a run lost, a cut line
    lost = json.loads(lines[1])["run"]
    resumed = run_sweep(spec, out, workers=1, progress=False)
    assert resumed.executed == 1 and len(resumed.rows) == 4
    assert [r["run"] for r in pq.read_table(out / "runs.parquet").to_pylist()] == [0, 1, 2, 3]
    assert len(read_log(log)) == 4 and lost in {r["run"] for r in read_log(log).values()}


def _dies_on_seed_1(run):
    """A task that kills its worker process for seed 1 (as a segfault would) and is quick otherwise."""
    if run.seed == 1:
        os._exit(3)
    return {**crashed_row(run, ""), "status": "ok", "error": None}


def test_a_worker_that_dies_is_one_crashed_run_and_the_others_run(tmp_path: Path) -> None:
    spec = parse_spec({"scenario": "flat", "seeds": [0, 1, 2, 3]}, "mem")
    runs = expand(spec)
    rows = list(ProcessExecutor(2, _dies_on_seed_1).rows(runs))
    by_seed = {r["seed"]: r for r in rows}
    assert sorted(by_seed) == [0, 1, 2, 3] and len(rows) == 4
    assert by_seed[1]["status"] == "crashed" and "worker process died" in by_seed[1]["error"]
    assert all(by_seed[s]["status"] == "ok" for s in (0, 2, 3))


@pytest.mark.slow  # Ray's start-up: ~12 s on the 2-core development machine
def test_a_sweep_on_ray_local_gives_the_rows_of_the_process_pool(tmp_path: Path) -> None:
    pytest.importorskip("ray")
    spec = tmp_path / "tiny.toml"
    spec.write_text('scenario = "flat"\nseeds = [0, 1]\n[set]\nduration_s = 0.5\n[vary]\n"command.vx" = [0.1]\n')
    res = run_sweep(spec, tmp_path / "ray", workers=1, ray="local", progress=False)
    assert res.executor.startswith("Ray (local") and res.crashed == 0
    pool = run_sweep(spec, tmp_path / "pool", workers=1, progress=False)
    for a, b in zip(res.rows, pool.rows, strict=True):
        for key in ("run", "seed", "vary.command.vx", "status", "distance_m", "touchdowns", "final_pose.x"):
            assert a[key] == b[key], key


@pytest.mark.slow
def test_a_killed_sweep_resumes_where_it_stopped(tmp_path: Path) -> None:
    """The CLI in a subprocess, interrupted (SIGINT) after its first finished run; run again, it runs only the
    rest, and the table has every run once. Eight runs of 4 s simulated leave the test seconds to send the signal
    after the first run (with four runs of 2 s, a loaded host let the sweep finish before the signal came)."""
    spec = tmp_path / "s.toml"
    spec.write_text('scenario = "flat"\nseeds = { first = 0, count = 8 }\n[set]\nduration_s = 4.0\n')
    out = tmp_path / "out"
    cmd = [sys.executable, "-c", "import sys; from quadcrawl.cli import main; sys.exit(main())"]
    args = ["sweep", str(spec), "--workers", "1", "--out", str(out), "--quiet"]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    # pytest-xdist's workers ignore SIGINT, and an ignored signal stays ignored in a child: give it back its default
    restore = lambda: signal.signal(signal.SIGINT, signal.SIG_DFL)  # noqa: E731
    proc = subprocess.Popen([*cmd, *args], env=env, start_new_session=True, preexec_fn=restore)
    log = out / "runs.jsonl"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not (log.is_file() and log.read_text().count("\n") >= 1):
        time.sleep(0.2)
    os.killpg(proc.pid, signal.SIGINT)
    assert proc.wait(timeout=60) == 130
    done = len(read_log(log))
    assert 1 <= done < 8
    res = run_sweep(spec, out, workers=1, progress=False)
    assert res.executed == 8 - done and len(res.rows) == 8 and res.crashed == 0


def test_the_readmes_sweep_example_is_sweeps_quick() -> None:
    readme = (ROOT / "README.md").read_text()
    section = readme.split("## Sweeps", 1)[1].split("\n## ", 1)[0]
    example = tomllib.loads(section.split("```toml\n", 1)[1].split("```", 1)[0])
    quick = tomllib.loads((ROOT / "sweeps" / "quick.toml").read_text())
    quick.pop("description")
    assert example == quick
