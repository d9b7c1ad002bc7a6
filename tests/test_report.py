"""``quadcrawl report``: the page parses, every image it links exists, every experiment has its section, the
scenario matrix has a row per built-in; fresh results are reused, stale ones rerun; bad input exits 2.

The default suite runs the quick report on a subset (``--only rescheduling --scenarios stand``: a few seconds);
the whole quick report (every experiment's quick variant, every scenario) and the headless-browser screenshot
are slow tests.
"""

from __future__ import annotations

import json
import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path

import pytest

from quadcrawl.cli import main
from quadcrawl.experiments import EXPERIMENTS
from quadcrawl.report.provenance import PROVENANCE_FILE, is_fresh, provenance
from quadcrawl.sim.scenario import builtin_scenarios


class Page(HTMLParser):
    """What the tests read from index.html: image sources, link targets, experiment sections (with their
    status and verdict) and the matrix's rows (with their status), each by its data-* attributes."""

    def __init__(self, text: str) -> None:
        super().__init__()
        self.images: list[str] = []
        self.links: list[str] = []
        self.sections: dict[str, dict[str, str]] = {}
        self.rows: dict[str, dict[str, str]] = {}
        self.ids: set[str] = set()
        self.feed(text)
        self.close()

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        a = {k: v or "" for k, v in attrs}
        if "id" in a:
            self.ids.add(a["id"])
        if tag == "img":
            self.images.append(a["src"])
        elif tag == "a" and "href" in a:
            self.links.append(a["href"])
        elif tag == "section" and "data-experiment" in a:
            self.sections[a["data-experiment"]] = a
        elif tag == "tr" and "data-scenario" in a:
            self.rows[a["data-scenario"]] = a


def _report(args: list[str], capsys) -> tuple[int, str, str]:
    rc = main(["report", *args])
    out, err = capsys.readouterr()
    return rc, out, err


def _check_page(out: Path) -> Page:
    page = Page((out / "index.html").read_text(encoding="utf-8"))
    assert page.images, "the page shows plots"
    for src in page.images:
        assert not src.startswith(("http:", "https:", "/")), f"image {src} is not beside the page"
        assert (out / src).is_file(), f"the page links {src}, which does not exist"
    for href in page.links:
        if href.startswith("#"):
            assert href[1:] in page.ids, f"the page links {href}, which is not on it"
        else:
            assert (out / href).is_file(), f"the page links {href}, which does not exist"
    assert set(page.sections) == set(EXPERIMENTS), "a section per experiment"
    assert set(page.rows) == set(builtin_scenarios()), "a matrix row per built-in scenario"
    assert {"matrix", "bench"} <= page.ids
    return page


@pytest.fixture(scope="module")
def subset_report(tmp_path_factory):
    """The quick report on one experiment and one scenario, then again (everything fresh: reused)."""
    out = tmp_path_factory.mktemp("report")
    args = ["--quick", "--only", "rescheduling", "--scenarios", "stand", "--out", str(out)]
    first = main(["report", *args])
    html_first = (out / "index.html").read_text(encoding="utf-8")
    second = main(["report", *args])
    return out, first, html_first, second


def test_subset_report_page_and_its_reuse(subset_report) -> None:
    out, rc, html_first, _ = subset_report
    assert rc == 0
    page = Page(html_first)
    _check_page(out)
    resc = page.sections["rescheduling"]
    assert resc["data-status"] == "ran" and resc["data-verdict"] == "reproduced"  # Fig. 12's check holds
    for name in set(EXPERIMENTS) - {"rescheduling"}:
        assert page.sections[name]["data-status"] == "not run"
    assert page.rows["stand"]["data-status"] == "ran"
    assert all(page.rows[n]["data-status"] == "not run" for n in set(page.rows) - {"stand"})
    assert "Quick report" in html_first and "not</strong> the paper" in html_first  # says what quick numbers are
    assert "quadcrawl experiment rescheduling" in html_first and "quadcrawl run stand --duration 8" in html_first
    metrics = json.loads((out / "scenarios" / "stand" / "metrics.json").read_text())
    assert metrics["sim_time_s"] == pytest.approx(8.0) and metrics["success"] is True
    assert f"<td>{metrics['max_torque_ratio']:.4g}</td>" in html_first  # the row shows the run's own metrics
    bench = json.loads((out / "bench" / "bench.json").read_text())
    assert bench["sim_time_s"] == pytest.approx(5.0)
    assert "bench/bench.png" in page.images
    # the second report (same code, same mode, files there) reused every part (one test: under pytest-xdist a
    # module fixture runs once per worker that needs it)
    rc_second = subset_report[3]
    assert rc_second == 0
    page = _check_page(out)
    assert page.sections["rescheduling"]["data-status"] == "reused"
    assert page.rows["stand"]["data-status"] == "reused"
    assert "reused (made" in (out / "index.html").read_text(encoding="utf-8")


def test_freshness_rule(tmp_path) -> None:
    """Fresh: the same sources hash, mode and settings, and the files present; anything else is stale."""
    from quadcrawl.report.provenance import write_provenance

    result = tmp_path / "numbers.json"
    result.write_text("{}")
    expected = provenance(True, part="x", duration_s=8.0)
    assert not is_fresh(tmp_path, expected, [result])  # nothing stored yet
    write_provenance(tmp_path, expected, 1.0, "now")
    assert is_fresh(tmp_path, expected, [result])
    assert not is_fresh(tmp_path, provenance(False, part="x", duration_s=8.0), [result])  # quick vs full
    assert not is_fresh(tmp_path, {**expected, "duration_s": 9.0}, [result])  # another setting
    assert not is_fresh(tmp_path, expected, [result, tmp_path / "plot.png"])  # a file gone
    stored = json.loads((tmp_path / PROVENANCE_FILE).read_text())
    stored["code"] = "0" * 16  # made by other sources
    (tmp_path / PROVENANCE_FILE).write_text(json.dumps(stored))
    assert not is_fresh(tmp_path, expected, [result])


@pytest.mark.parametrize(
    "args, words",
    [
        (["--only", "rescheduling,no-such-figure"], ["--only", "no-such-figure", "rescheduling"]),
        (["--scenarios", "moon"], ["--scenarios", "moon", "flat"]),
        (["--only", ","], ["--only", "names nothing"]),
    ],
)
def test_bad_names_exit_2(tmp_path, capsys, args, words) -> None:
    rc, out, err = _report([*args, "--out", str(tmp_path / "r")], capsys)
    assert rc == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    for w in words:
        assert w in err
    assert not (tmp_path / "r").exists()  # nothing was run or written


def test_out_that_is_a_file_exits_2(tmp_path, capsys) -> None:
    target = tmp_path / "a-file"
    target.write_text("not a folder")
    for out in (target, target / "below"):
        rc, _, err = _report(["--quick", "--only", "rescheduling", "--out", str(out)], capsys)
        assert rc == 2 and "--out" in err and "is a file" in err and str(target) in err
    assert target.read_text() == "not a folder"


def test_a_crashing_part_is_recorded_and_the_report_goes_on(tmp_path, capsys, monkeypatch) -> None:
    """An experiment that raises: its section says so (error.txt holds the traceback), the others run, exit 1."""
    from dataclasses import replace

    import quadcrawl.experiments as ex

    def boom(_out):
        raise RuntimeError("deliberate failure")

    monkeypatch.setitem(ex.EXPERIMENTS, "rescheduling", replace(ex.EXPERIMENTS["rescheduling"], run=boom))
    args = ["--only", "rescheduling", "--scenarios", "terrain-zoo", "--quick", "--no-bench", "--out", str(tmp_path)]
    rc, out, _ = _report(args, capsys)
    assert rc == 1 and "deliberate failure" in out
    page = Page((tmp_path / "index.html").read_text(encoding="utf-8"))
    assert page.sections["rescheduling"]["data-status"] == "error"
    assert "deliberate failure" in (tmp_path / "experiments" / "rescheduling" / "error.txt").read_text()
    assert page.rows["terrain-zoo"]["data-status"] == "ran"
    assert not (tmp_path / "experiments" / "rescheduling" / PROVENANCE_FILE).exists()  # never reused
    assert page.ids >= {"bench"} and not (tmp_path / "bench").exists()  # --no-bench: listed, not run


@pytest.fixture(scope="module")
def quick_report(tmp_path_factory):
    out = tmp_path_factory.mktemp("quick-report")
    rc = main(["report", "--quick", "--out", str(out)])
    return out, rc


@pytest.mark.slow
def test_whole_quick_report(quick_report) -> None:
    """Every experiment's quick variant and every scenario ran; each section shows our plot and a verdict."""
    out, rc = quick_report
    assert rc == 0
    page = _check_page(out)
    for name, sec in page.sections.items():
        assert sec["data-status"] == "ran", name
        assert sec["data-verdict"].startswith(("reproduced", "differs", "no pass criterion")), name
        assert any(src.startswith(f"experiments/{name}/") for src in page.images), f"{name}: no plot"
    assert all(row["data-status"] == "ran" for row in page.rows.values())


def _chromium() -> str | None:
    return next((p for p in map(shutil.which, ("chromium", "chromium-browser", "google-chrome")) if p), None)


@pytest.mark.slow
@pytest.mark.skipif(_chromium() is None, reason="no Chromium on PATH (Debian: apt-get install chromium)")
def test_the_page_renders_in_a_headless_browser(subset_report, tmp_path) -> None:
    out = subset_report[0]
    shot = tmp_path / "report.png"
    subprocess.run(
        [_chromium(), "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars", f"--screenshot={shot}",
         "--window-size=1280,1600", (out / "index.html").resolve().as_uri()],
        capture_output=True, timeout=120, check=True,
    )  # fmt: skip
    data = shot.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    import matplotlib.image as mpimg

    img = mpimg.imread(shot)
    assert img.shape[1] == 1280
    assert img[..., :3].std() > 0.05, "the screenshot is blank"  # text, badges and plots, not a white page


def test_shortening_keeps_only_the_loads_inside_the_run() -> None:
    """A shortened wheelbarrow keeps the cart's loads that land before its new end (the scenario refuses the
    others); a run as long as the scenario's changes nothing else."""
    from quadcrawl.sim.scenario import apply_overrides, load_scenario, shortening_sets

    scn = load_scenario("wheelbarrow")  # loads at 42 s and 55 s
    assert [row[0] for row in scn.disturbance[0].loads] == [42.0, 55.0]
    cases = {8.0: (), 50.0: ((42.0, 10.0),), 160.0: ((42.0, 10.0), (55.0, 5.0))}
    for duration, loads in cases.items():
        short = apply_overrides(scn, sets=shortening_sets(scn, duration))
        assert short.duration_s == duration and short.disturbance[0].loads == loads
    assert shortening_sets(load_scenario("flat"), 8.0) == ["duration_s=8"]


def test_experiment_quick_without_a_quick_variant_runs_whole(tmp_path, capsys) -> None:
    """``experiment NAME --quick`` on an experiment whose run is already cheap (no quick variant) runs it
    whole, and numbers.json says which variant ran; the long experiments each have one."""
    assert EXPERIMENTS["rescheduling"].quick is None
    assert all(e.quick is not None for n, e in EXPERIMENTS.items() if n != "rescheduling")
    assert main(["experiment", "rescheduling", "--quick", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "(quick" not in out
    data = json.loads((tmp_path / "rescheduling" / "numbers.json").read_text())
    assert data["quick"] is False and data["passed"] is True
