"""Rerun recordings (sim/rerun_log.py, ``quadcrawl run --rerun FILE.rrd``): a short run written and read back
with rerun's own reader; the entities are there and their samples stand on the simulation's clock."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from quadcrawl.cli import main
from quadcrawl.sim.runner import RunOptions, run_scenario
from quadcrawl.sim.scenario import apply_overrides, load_scenario

rr = pytest.importorskip("rerun")
rc = pytest.importorskip("rerun.chunk")

DURATION_S = 2.5  # [s] long enough for three swings of template-vision (the first lift-off near 0.9 s)

ENTITIES = (
    "/world/terrain/boxes",
    "/world/terrain/planes",
    "/world/robot/trunk",
    "/world/robot/links/trunk",
    "/world/robot/links/lf_lowerleg",
    "/world/robot/feet",
    "/world/robot/feet_ref",
    "/world/grf/measured",
    "/world/grf/planned",
    "/world/com/actual",
    "/world/com/target",
    "/world/zmp",
    "/world/external_force",
    "/world/support_polygon",
    "/world/height_map",
    "/events",
    "/plots/touchdowns",
    "/plots/reflexes/step",
    "/plots/grf_z/LF/measured",
)


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    """(rrd path, the run's log series, {entity: [chunks]}) of a short template-vision run."""
    path = tmp_path_factory.mktemp("rerun") / "run.rrd"
    scn = apply_overrides(load_scenario("template-vision"), duration_s=DURATION_S)
    res = run_scenario(scn, RunOptions(rerun_path=path, write_log=False))
    chunks: dict[str, list] = {}
    for chunk in rc.RrdReader(path).stream():
        chunks.setdefault(chunk.entity_path, []).append(chunk)
    return path, res.series, chunks


def _column(chunks, name: str) -> list:
    """A component column's rows over an entity's temporal chunks, in time order, with their sim_time [s]."""
    rows = []
    for c in chunks:
        if c.is_static:
            continue
        batch = c.to_record_batch()
        if name not in batch.schema.names:
            continue
        times = batch.column("sim_time").to_pylist()
        rows += zip((t.total_seconds() for t in times), batch.column(name).to_pylist(), strict=True)
    return sorted(rows, key=lambda r: r[0])


def test_recording_has_the_entities(recording):
    _, _, chunks = recording
    missing = [e for e in ENTITIES if e not in chunks]
    assert not missing, f"entities missing from the recording: {missing}"
    swings = [e for e in chunks if e.startswith("/world/swing/")]
    assert len(swings) >= 2, f"planned swing paths of at least two legs, got {swings}"
    # the scene's shapes are static (logged once), the robot's samples temporal on sim_time only
    assert all(c.is_static for c in chunks["/world/terrain/boxes"])
    assert any(c.is_static for c in chunks["/world/robot/trunk"])  # the trunk's box
    for entity in ("/world/robot/trunk", "/world/grf/measured", "/events", "/world/height_map"):
        for c in chunks[entity]:
            if not c.is_static:
                assert c.timeline_names == ["sim_time"], (entity, c.timeline_names)


def test_trunk_pose_is_on_the_simulation_clock(recording):
    """The trunk's Transform3D at each sim_time is the true base position the metrics logged at that tick."""
    _, series, chunks = recording
    rows = _column(chunks["/world/robot/trunk"], "Transform3D:translation")
    t = np.array([r[0] for r in rows])
    pos = np.array([r[1] for r in rows], dtype=float).reshape(-1, 3)
    assert len(t) == pytest.approx(DURATION_S * 50, abs=2)  # 50 Hz
    assert np.allclose(np.diff(t), 0.02, atol=1e-6)
    assert 0.0 < t[0] <= 0.02 and t[-1] <= DURATION_S + 1e-9
    log_t = series["t"]
    k = np.searchsorted(log_t, t - 1e-9)
    assert np.allclose(log_t[k], t, atol=1e-9), "every sample is at a trunk tick's time"
    assert np.allclose(series["base_pos"][k], pos, atol=1e-6)  # float32 in the recording


def test_grf_arrows_are_the_measured_and_planned_forces(recording):
    _, series, chunks = recording
    from quadcrawl.sim.render_forces import GRF_M_PER_N

    measured = _column(chunks["/world/grf/measured"], "Arrows3D:vectors")
    planned = _column(chunks["/world/grf/planned"], "Arrows3D:vectors")
    t = np.array([r[0] for r in measured])
    k = np.searchsorted(series["t"], t - 1e-9)
    m = np.array([r[1] for r in measured], dtype=float) / GRF_M_PER_N
    p = np.array([r[1] for r in planned], dtype=float) / GRF_M_PER_N
    true, des = series["grf_true"][k], series["grf_des"][k]
    big = np.linalg.norm(true, axis=2) >= 5.0
    assert np.allclose(m[big], true[big], atol=0.05)
    big = np.linalg.norm(des, axis=2) >= 5.0
    assert np.allclose(p[big], des[big], atol=0.05)
    # settled on four feet (0.5 s, before the first lift-off) the vertical loads carry the robot's weight
    weight = 9.81 * 85.0  # [N] HyQ
    assert float(m[np.argmin(abs(t - 0.5)), :, 2].sum()) == pytest.approx(weight, rel=0.1)


def test_zmp_lies_among_the_feet(recording):
    """The ZMP (centre of pressure of the true GRFs) is a convex combination of the feet: inside their box."""
    _, _, chunks = recording
    zmp = {t: np.array(v, dtype=float) for t, v in _column(chunks["/world/zmp"], "Points3D:positions")}
    feet = {t: np.array(v, dtype=float) for t, v in _column(chunks["/world/robot/feet"], "Points3D:positions")}
    assert len(zmp) == len(feet)
    for t, z in zmp.items():
        if len(z):
            assert np.all(z[0] >= feet[t].min(axis=0) - 1e-4) and np.all(z[0] <= feet[t].max(axis=0) + 1e-4), t


def test_events_log_the_swings(recording):
    _, _, chunks = recording
    texts = [r[1][0] for r in _column(chunks["/events"], "TextLog:text")]
    lift, touch = [s for s in texts if s.startswith("lift-off")], [s for s in texts if s.startswith("touchdown")]
    assert len(lift) >= 2 and len(touch) >= 2, texts


def test_cli_rerun_flag_errors(tmp_path, monkeypatch, capsys):
    """Bad --rerun input, or rerun-sdk missing: exit status 2 and one line naming the flag, before simulating."""
    assert main(["run", "stand", "--duration", "0.1", "--out", str(tmp_path), "--rerun", str(tmp_path / "x.txt")]) == 2
    assert "--rerun" in capsys.readouterr().err
    monkeypatch.setitem(sys.modules, "rerun", None)  # `import rerun` raises ImportError
    assert main(["run", "stand", "--duration", "0.1", "--out", str(tmp_path), "--rerun", str(tmp_path / "x.rrd")]) == 2
    err = capsys.readouterr().err
    assert "rerun-sdk is not installed" in err and "quadcrawl[rerun]" in err
    assert not (tmp_path / "metrics.json").exists()
    monkeypatch.delitem(sys.modules, "rerun")
    blocker = tmp_path / "a-file"
    blocker.write_text("")  # a file where the recording's folder should be
    assert main(["run", "stand", "--duration", "0.1", "--out", str(tmp_path), "--rerun", str(blocker / "x.rrd")]) == 2
    assert "--rerun: cannot create the folder" in capsys.readouterr().err


@pytest.mark.slow
def test_viewer_screenshot(recording, tmp_path):
    """Where a headless viewer runs (a Vulkan adapter: a GPU or Mesa's lavapipe), it opens the recording."""
    from quadcrawl.errors import QuadcrawlError
    from quadcrawl.sim.rerun_log import save_screenshot

    path, _, _ = recording
    png = tmp_path / "viewer.png"
    try:
        save_screenshot(path, png, time_s=2.0, size=(960, 540))
    except QuadcrawlError as exc:
        pytest.skip(f"no headless rerun viewer here: {exc}")
    import imageio.v2 as imageio

    img = imageio.imread(png)
    assert img.shape[0] >= 540 and img.shape[1] >= 960
    assert float(np.std(img[..., :3])) > 10.0  # not a blank frame
