"""The command line: exit statuses (0 success, 1 failed criteria, 2 bad input with one line on stderr),
--json output, list, bench, video, view without a display, experiments."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from quadcrawl.cli import main

SCENARIOS = Path(__file__).parent / "scenarios"
BUILTIN = ("stand", "push", "push-lateral", "push-longitudinal", "terrain-zoo")


@pytest.fixture(autouse=True)
def _in_tmp(tmp_path, monkeypatch):
    """Run every command from a temporary folder (the default output folder is runs/SCENARIO)."""
    monkeypatch.chdir(tmp_path)


def run_cli(args: list[str], capsys) -> tuple[int, str, str]:
    rc = main(args)
    out, err = capsys.readouterr()
    return rc, out, err


def cli_subprocess(args: list[str], env: dict | None = None, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "quadcrawl.cli", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        env={**os.environ, **(env or {})},
    )


def write(tmp_path: Path, name: str, text: str) -> str:
    path = tmp_path / name
    path.write_text(text)
    return str(path)


# -- run ---------------------------------------------------------------------------------------------------
def test_run_stand_json(tmp_path, capsys) -> None:
    out_dir = tmp_path / "out"
    rc, out, err = run_cli(["run", "stand", "--duration", "2", "--json", "--out", str(out_dir)], capsys)
    assert rc == 0, err
    m = json.loads(out.strip().splitlines()[-1])
    assert m["fell"] is False and m["success"] is True
    assert m["scenario"] == "stand" and m["sim_time_s"] == pytest.approx(2.0)
    assert json.loads((out_dir / "metrics.json").read_text()) == m
    assert (out_dir / "log.npz").is_file()
    assert "SUCCESS" in out  # the human summary comes before the JSON line


def test_run_out_that_cannot_be_a_folder_names_the_option(tmp_path, capsys) -> None:
    """--out on an existing file: exit 2, one line naming --out and the path, before simulating."""
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    assert main(["run", "stand", "--duration", "0.1", "--out", str(blocker)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("quadcrawl: error: --out: cannot create the folder") and str(blocker) in err
    assert len(err.splitlines()) == 1


def test_run_default_out_and_quiet(tmp_path, capsys) -> None:
    rc, out, _ = run_cli(["run", "stand", "--duration", "0.2", "--quiet", "--seed", "4"], capsys)
    assert rc == 0
    assert out == ""
    m = json.loads((tmp_path / "runs" / "stand" / "metrics.json").read_text())
    assert m["seed"] == 4 and m["sim_time_s"] == pytest.approx(0.2)


def test_run_that_falls_exits_1(capsys) -> None:
    path = str(SCENARIOS / "strong-lateral-push.toml")
    rc, out, _ = run_cli(["run", path, "--json", "--quiet"], capsys)
    assert rc == 1
    m = json.loads(out.strip().splitlines()[-1])
    assert m["fell"] is True and m["success"] is False


# -- bad input: exit 2, one line on stderr, no traceback ---------------------------------------------------
BAD_FILES = {
    "malformed.toml": 'name = "x"\nduration_s = = 3\n',
    "unknown-key.toml": 'name = "x"\nduration_s = 3.0\nspeed = 2\n',
    "unknown-terrain.toml": 'name = "x"\nduration_s = 3.0\nterrain = [{ type = "lava", x = 1.0 }]\n',
    "negative-duration.toml": 'name = "x"\nduration_s = -1.0\n',
    "diameter-upside-down.toml": (
        'name = "x"\nduration_s = 3.0\nterrain = [{ type = "stones", x = 1.0, length = 1.0, width = 1.0,'
        " count = 5, diameter = [0.12, 0.04] }]\n"
    ),
    "wrong-type.toml": 'name = "x"\nduration_s = "ten"\n',
}


def check_bad_input(rc: int, out: str, err: str, *words: str) -> None:
    assert rc == 2, (out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err and "Traceback" not in out
    assert lines[0].startswith("quadcrawl: error:")
    for w in words:
        assert w in lines[0], (w, lines[0])


@pytest.mark.parametrize(
    ("name", "words"),
    [
        ("malformed.toml", ("malformed TOML",)),
        ("unknown-key.toml", ("speed",)),
        ("unknown-terrain.toml", ("terrain[0].type", "lava")),
        ("negative-duration.toml", ("duration_s",)),
        ("diameter-upside-down.toml", ("terrain[0].diameter",)),
        ("wrong-type.toml", ("duration_s",)),
    ],
)
def test_bad_scenario_file_exits_2(name, words, tmp_path, capsys) -> None:
    path = write(tmp_path, name, BAD_FILES[name])
    rc, out, err = run_cli(["run", path], capsys)
    check_bad_input(rc, out, err, *words)
    assert not (tmp_path / "runs").exists()


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["run", "no-such-scenario"], ("no-such-scenario",)),
        (["run", "missing-file.toml"], ("missing-file.toml",)),
        (["run", "stand", "--set", "controller.kp_joint=-1"], ("controller.kp_joint",)),
        (["run", "stand", "--set", "controller.kp_jiont=300"], ("kp_jiont",)),
        (["run", "stand", "--set", "nonsense=1"], ("nonsense",)),
        (["run", "stand", "--set", "duration_s"], ("duration_s",)),
        (["run", "stand", "--duration", "-3"], ("duration_s",)),
        (["run", str(SCENARIOS / "cart.toml")], ("cart", "disturbance[0].attach_in_base")),
        (["run", "stand", "--perception", "vision", "--set", "perception.dropout=1"], ("perception.dropout",)),
        (["run", "stand", "--set", "perception.noise_std_m=-0.01"], ("perception.noise_std_m",)),
        (["run", "stand", "--set", "perception.resolution_m=0.07"], ("perception.resolution_m",)),
        (["bench", "--duration", "0"], ("--duration",)),
        (["bench", "--scenario", "no-such-scenario"], ("no-such-scenario",)),
        (["experiment", "nope"], ("nope",)),
    ],
)
def test_bad_arguments_exit_2(args, words, capsys) -> None:
    rc, out, err = run_cli(args, capsys)
    check_bad_input(rc, out, err, *words)


def test_bad_input_in_a_real_process() -> None:
    """The same in a separate interpreter: exit status 2 and one line on stderr, no traceback."""
    p = cli_subprocess(["run", str(SCENARIOS / "cart.toml")])
    assert p.returncode == 2, p.stderr
    assert len(p.stderr.strip().splitlines()) == 1, p.stderr
    assert "Traceback" not in p.stderr


def test_view_without_display_exits_2(monkeypatch, capsys) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    rc, out, err = run_cli(["view", "stand"], capsys)
    check_bad_input(rc, out, err, "display")


# -- list, bench, experiment -----------------------------------------------------------------------------
def test_list_shows_the_scenarios(capsys) -> None:
    rc, out, _ = run_cli(["list"], capsys)
    assert rc == 0
    lines = out.splitlines()
    for name in BUILTIN:
        assert sum(1 for line in lines if line.split()[:1] == [name]) == 1, name
    assert any(line.startswith("experiments") for line in lines)


def test_experiment_by_name_exits_0(capsys, tmp_path) -> None:
    rc, _, _ = run_cli(["experiment", "rescheduling", "--out", str(tmp_path)], capsys)
    assert rc == 0


@pytest.mark.slow
def test_experiment_all_exits_0(capsys, tmp_path) -> None:
    rc, _, _ = run_cli(["experiment", "all", "--out", str(tmp_path)], capsys)
    assert rc == 0


def test_bench_json(capsys) -> None:
    rc, out, _ = run_cli(["bench", "--json", "--duration", "1"], capsys)
    assert rc == 0
    figures = json.loads(out.strip().splitlines()[-1])
    for key in ("controller_tick_us", "trunk_tick_us", "impedance_tick_us", "physics_step_us", "realtime_factor"):
        assert key in figures
    for key in ("controller_tick_us", "trunk_tick_us", "impedance_tick_us", "physics_step_us"):
        assert set(figures[key]) >= {"median", "p99", "max"}
        assert 0 < figures[key]["median"] <= figures[key]["p99"], key
    # the human table comes first: the trunk and the impedance ticks on lines of their own
    assert any("trunk tick (250 Hz)" in line for line in out.splitlines()[:-1])
    assert any("impedance tick (1 kHz)" in line for line in out.splitlines()[:-1])
    assert figures["realtime_factor"] > 0
    assert figures["sim_time_s"] == pytest.approx(1.0)


def test_bench_of_a_scenario_runs_it_whole_by_default(tmp_path, capsys) -> None:
    scenario = tmp_path / "short.toml"
    scenario.write_text('name = "short"\nduration_s = 0.5\n')
    rc, out, _ = run_cli(["bench", "--json", "--scenario", str(scenario)], capsys)
    assert rc == 0
    figures = json.loads(out.strip().splitlines()[-1])
    assert figures["scenario"] == "short" and figures["sim_time_s"] == pytest.approx(0.5)


def test_help_explains(capsys) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["run", "--help"])
    assert exc.value.code == 0
    assert "--set" in capsys.readouterr().out


# -- video ---------------------------------------------------------------------------------------------------
def test_run_video_writes_mp4(tmp_path) -> None:
    out_dir = tmp_path / "video"
    p = cli_subprocess(
        ["run", "stand", "--duration", "1", "--video", "--quiet", "--out", str(out_dir)],
        env={"MUJOCO_GL": "egl"},
    )
    if p.returncode == 2 and "render" in p.stderr.lower():
        pytest.skip(f"no offscreen GL here: {p.stderr.strip()}")
    assert p.returncode == 0, p.stderr
    video = out_dir / "video.mp4"
    assert video.is_file() and video.stat().st_size > 1000
    assert video.read_bytes()[4:8] == b"ftyp"  # an MP4 container


@pytest.mark.parametrize("speed", ["0", "-2", "nan", "inf"])
def test_run_refuses_a_video_speed_that_is_not_a_positive_number(speed, capsys) -> None:
    code, _out, err = run_cli(["run", "stand", "--duration", "0.1", "--video", "--video-speed", speed], capsys)
    assert code == 2 and "--video-speed" in err and "Traceback" not in err


def test_video_speed_renders_a_frame_every_speed_over_fps_simulated_seconds() -> None:
    """At 30 fps, 6 s simulated: 180 frames in real time, 60 at 3x (the MP4 then plays 3x faster)."""
    from types import SimpleNamespace

    from quadcrawl.sim.render import VideoRecorder

    def frames(speed: float) -> int:
        rec = VideoRecorder(8, 8, fps=30, speed=speed)
        rec._renderer = SimpleNamespace(render=lambda loop: np.zeros((8, 8, 3), np.uint8))
        world = SimpleNamespace(time=0.0)
        for k in range(6000):  # 1 kHz ticks
            world.time = k * 1e-3
            rec.on_tick(SimpleNamespace(world=world))
        return len(rec.frames)

    assert frames(1.0) == 180 and frames(3.0) == 60


@pytest.mark.parametrize(
    ("setting", "words"),
    [
        ("controller.touchdown_ticks=3", "controller.touchdown_ticks was renamed controller.touchdown.ticks"),
        ("controller.slip_speed_mps=0.3", "renamed controller.slip.speed_mps"),
        ("controller.step_reflex.threshold_n=-3", "controller.step_reflex.threshold_n: must be > 0"),
        ("controller.slip.nonsense=1", "controller.slip.nonsense"),
    ],
)
def test_old_flat_controller_keys_and_bad_nested_values_exit_2(setting, words, capsys) -> None:
    rc, _, err = run_cli(["run", "stand", "--duration", "0.1", "--quiet", "--set", setting], capsys)
    assert rc == 2 and words in err and "Traceback" not in err


def test_contract_flat_keys_still_work(capsys) -> None:
    """The contract's `controller = { step_reflex = true, terrain_estimator = "smart" }` keys keep working."""
    args = ["run", "stand", "--duration", "0.1", "--quiet", "--set", "controller.step_reflex=false"]
    rc, _, err = run_cli([*args, "--set", "controller.terrain_estimator=affine"], capsys)
    assert rc == 0, err
