"""End to end: `bvhbench run --suite tiny` writes results and a report with every section; a report renders
from a results file with no GPU rows; runs resume and skip measured configurations; the HTML report opens in
headless Chromium with every image loaded."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

import engine
from datasets_gen import cache
from harness.cli import main as cli_main
from harness.report import stats as report_stats
from harness.report.sections import SECTIONS
from harness.report.sections.runtime_error import accuracy_rows
from harness.report.summaries import config_summary
from harness.report.writer import write_report
from harness.run import runner as runner_module
from harness.run.result_row import MACHINE_ID, MACHINE_IDENTITY
from harness.run.results_store import ResultsStore, latest_rows, read_results
from harness.run.runner import run_suite
from harness.run.suite import parse_suite
from tests.helpers.cli import suite_text

CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
)
ANCHORS = [s.anchor for s in SECTIONS]
IMAGE_CHECK = (
    '<script>window.addEventListener("load",function(){var imgs=Array.prototype.slice.call('
    "document.images);var bad=imgs.filter(function(i){return !(i.complete&&i.naturalWidth>0);})"
    '.map(function(i){return i.getAttribute("src");});'
    "var page=document.body.clientWidth;var tables=Array.prototype.slice.call("
    'document.querySelectorAll("table"));var wide=tables.filter(function(t){'
    "return t.getBoundingClientRect().width>t.parentElement.clientWidth+1||"
    "t.getBoundingClientRect().right>page+1;}).map(function(t){var c=t.parentElement.previousElementSibling;"
    'return (c?c.textContent:"").slice(0,80)+" ("+Math.round(t.getBoundingClientRect().width)+" px)";});'
    'var pre=document.createElement("pre");pre.id="imgcheck";pre.textContent=JSON.stringify('
    "{total:imgs.length,broken:bad,tables:tables.length,too_wide:wide,page:page});"
    "document.body.appendChild(pre);});</script>"
)
WINDOW = "--window-size=1280,1000"
PROVENANCE_FIELDS = MACHINE_IDENTITY + (MACHINE_ID, "commit", "dirty")


@pytest.fixture(scope="module")
def tiny_report(tmp_path_factory, dataset_cache):
    """The tiny suite run through the CLI into a fresh directory."""
    out = tmp_path_factory.mktemp("tiny-report")
    assert cli_main(["run", "--suite", "tiny", "--out", str(out), "--no-progress"]) == 0
    return out


def small_suite(name: str, builders: str, extra: str = ""):
    """A one-repeat suite of the aneurism-like 48^3 volume at 16x16 pixels; builders and extra axes as TOML."""
    return parse_suite(suite_text(name, builders, extra))


def sections(html: str) -> dict:
    """{anchor: section html} of a report page."""
    parts = re.findall(r'<section id="([^"]+)">(.*?)</section>', html, flags=re.S)
    return dict(parts)


def assert_report_complete(out: Path, expect_leaves_image: bool = True) -> dict:
    """Every section is present in both files, has content, and every image it names exists."""
    html = (out / "index.html").read_text()
    md = (out / "report.md").read_text()
    found = sections(html)
    assert list(found) == ANCHORS
    for anchor in ANCHORS:
        assert f'<a id="{anchor}"></a>' in md
    for src in re.findall(r'<img src="([^"]+)"', html):
        assert (out / src).is_file(), src
    for src in re.findall(r"!\[[^\]]*\]\(([^)]+)\)", md):
        assert (out / src).is_file(), src
    for anchor in ("run", "table1", "figure3", "figure4", "builders", "equality", "runtime-error", "machine"):
        assert "<table>" in found[anchor], anchor
    for anchor in ("figure3", "figure4", "builders", "gallery"):
        assert "<img " in found[anchor], anchor
    if "<img " not in found["leaves"]:
        assert not expect_leaves_image or "pyvista could not render" in found["leaves"], found["leaves"]
    return found


def test_tiny_run_writes_rows_with_machine_and_commit(tiny_report):
    rows = read_results(tiny_report)
    assert len(rows) and (rows["status"] == "ok").all(), rows.loc[rows["status"] != "ok", "error"].tolist()
    assert not rows.duplicated(["run_id", "config_key", "repeat"]).any()
    for field in PROVENANCE_FIELDS:
        assert field in rows and rows[field].notna().all(), field
    assert {"naive", "lbvh", "embree-recast", "embree-sah", "obvhs-fastest"} <= set(rows["builder"])
    assert {"range", "vote", "paper"} <= set(rows["mode"])
    lbvh = rows[rows["builder"] == "lbvh"]
    for phase in engine.PHASES:
        assert (lbvh[f"phase_{phase}_ms"] >= 0).all()
    exact = rows[rows["mode"].isin(["range", "vote"])]
    assert exact["image_equal"].astype(bool).all()  # the exact-equality contract holds for conservative modes
    assert rows["ref_rmse"].notna().any()
    assert ResultsStore(tiny_report).part_paths() == []  # a finished run is compacted


def test_tiny_report_has_every_section(tiny_report):
    found = assert_report_complete(tiny_report)
    assert "aneurism" in found["table1"] and "nbody" in found["table1"]
    assert all(b in found["table1"] for b in ("grid-dda", "grid-distance", "fastest"))
    assert all(
        b in found["builders"]
        for b in ("obvhs-fastest", "embree-sah", "embree-recast", "ploc-r8", "grid-dda", "grid-distance")
    )
    rows = read_results(tiny_report)
    unequal = rows[~rows["image_equal"].astype(bool)]
    assert set(unequal["mode"]) <= {"paper"}  # only the paper's voting (no apron) may differ from naive
    if len(unequal):  # the tiny aneurism-like view (0,0,0) differs in 2 pixels under paper voting
        for path in unequal["diff_png"].dropna().unique():
            assert f'src="{path}"' in found["equality"]
        assert unequal["diff_png"].notna().any()


def test_runtime_error_section_draws_the_accuracy_figure_and_a_sweep_file(tiny_report, tmp_path):
    pytest.importorskip("harness.report.accuracy_figures", reason="the accuracy work's figure module is not here")
    error_sweep = pytest.importorskip(
        "harness.accuracy.error_sweep", reason="the accuracy work's sweep module is not here"
    )
    found = sections((tiny_report / "index.html").read_text())
    assert "<img " in found["runtime-error"] and "No accuracy-sweep results were given" in found["runtime-error"]
    configs = config_summary(latest_rows(read_results(tiny_report)))
    sweep = tmp_path / "sweep.json"
    error_sweep.write_rows(accuracy_rows(configs[configs["ref_rmse"].notna()]), json_path=sweep)
    out = tmp_path / "with-sweep"
    shutil.copytree(tiny_report, out)
    found = sections(write_report(out, out, accuracy_sweep=sweep).html.read_text())
    assert "Pareto-optimal points of the accuracy sweep" in found["runtime-error"]
    assert found["runtime-error"].count("<img ") == 2
    found = sections(write_report(out, out, accuracy_sweep=tmp_path / "absent.json").html.read_text())
    assert "does not exist" in found["runtime-error"]


def test_stability_section_shows_the_stress_suite_table(tiny_report, tmp_path):
    stress_suite = pytest.importorskip("harness.accuracy.stress", reason="the accuracy work's stress suite is not here")
    found = sections((tiny_report / "index.html").read_text())
    assert "No stability table was given" in found["stability"]
    table = tmp_path / "stability.json"
    stress_suite.write_stability_table([stress_suite.run_case("all empty")], table)
    out = tmp_path / "with-stability"
    shutil.copytree(tiny_report, out)
    found = sections(write_report(out, out, stability=table).html.read_text())
    assert "all empty" in found["stability"] and "1 of 1 passed" in found["stability"]
    found = sections(write_report(out, out).html.read_text())  # regenerated without naming it: kept
    assert "all empty" in found["stability"]
    found = sections(write_report(out, out, stability=tmp_path / "absent.json").html.read_text())
    assert "does not exist" in found["stability"]


def test_second_run_skips_measured_configurations(tiny_report, monkeypatch):
    before = read_results(tiny_report)
    # others may commit while the tests run: pin the commit the first run recorded
    recorded = {"commit": before["commit"].iloc[0], "dirty": bool(before["dirty"].iloc[0])}
    monkeypatch.setattr(runner_module, "commit_info", lambda: recorded)
    assert cli_main(["run", "--suite", "tiny", "--out", str(tiny_report), "--no-progress"]) == 0
    after = read_results(tiny_report)
    assert len(after) == len(before)
    assert_report_complete(tiny_report)


def test_report_from_a_results_file_with_no_gpu_rows(tiny_report, tmp_path):
    rows = read_results(tiny_report)
    cpu_only = rows[rows["backend"] == "cpu"]
    assert len(cpu_only)
    results_file = tiny_report / "cpu_only.parquet"
    cpu_only.to_parquet(results_file, index=False)
    out = tmp_path / "from-file"
    paths = write_report(results_file, out)
    assert paths.html.is_file() and paths.markdown.is_file()
    assert_report_complete(out)
    assert "cuda" not in sections(paths.html.read_text())["table1"]


def test_report_without_renders_or_accuracy_says_what_is_missing(tiny_report, tmp_path):
    rows = read_results(tiny_report)
    bare = rows.drop(columns=[c for c in rows.columns if c.startswith("ref_") or c in ("render_png", "tree_npz")])
    found = sections(write_report(bare, tmp_path).html.read_text())
    assert "No renders stored" in found["gallery"]
    assert "No saved builds" in found["leaves"]
    assert "no [accuracy] table" in found["runtime-error"]


def test_interrupted_run_keeps_finished_configurations_and_resumes(tmp_path, dataset_cache, monkeypatch):
    suite = small_suite(
        "resume",
        builders='["naive", "lbvh"]',
        extra='mode = ["range", "vote", "paper"]\nrotations = [[0, 0, 0], [30, 45, 0]]',
    )
    real_measure = runner_module.measure_interleaved
    calls = {"n": 0}

    def interrupting(frames, policy):
        calls["n"] += 1
        if calls["n"] == 2:  # the second view: its four configurations are measured together, interleaved
            raise KeyboardInterrupt
        return real_measure(frames, policy)

    monkeypatch.setattr(runner_module, "measure_interleaved", interrupting)
    monkeypatch.setattr(runner_module, "commit_info", lambda: {"commit": "pinned", "dirty": False})
    first = run_suite(suite, tmp_path, progress=False, log=lambda *_: None, backends=["cpu"])
    assert first.interrupted and first.measured == 4
    assert len(read_results(tmp_path)) == 4  # the finished rows were flushed before stopping
    assert set(read_results(tmp_path)["interleaved"]) == {4}
    monkeypatch.setattr(runner_module, "measure_interleaved", real_measure)
    second = run_suite(suite, tmp_path, progress=False, log=lambda *_: None, backends=["cpu"])
    assert not second.interrupted and second.skipped == 4 and second.measured == 4
    forced = run_suite(suite, tmp_path, force=True, progress=False, log=lambda *_: None, backends=["cpu"])
    assert forced.measured == 8
    rows = read_results(tmp_path)
    assert len(rows) == 16 and rows["run_id"].nunique() == 3


def test_suite_without_configurations_for_this_machine_is_refused(capsys, tmp_path):
    out = tmp_path / "unused"
    assert cli_main(["run", "--suite", "paper", "--backend", "cpu", "--no-progress", "--out", str(out)]) == 2
    assert "no configuration for the backends" in capsys.readouterr().err
    assert not out.exists()


def test_failing_builder_is_recorded_with_its_reason(tmp_path, dataset_cache):
    suite = small_suite("failing", builders='["naive", { name = "lbvh", refit = "sideways" }]')
    summary = run_suite(suite, tmp_path, progress=False, log=lambda *_: None, backends=["cpu"])
    assert summary.failed == 1 and summary.measured == 1
    rows = read_results(tmp_path)
    error = rows.loc[rows["status"] == "error", "error"].item()
    assert "refit" in error
    found = sections(write_report(tmp_path, tmp_path).html.read_text())
    assert "sideways" in found["run"] or "refit" in found["run"]


def _chromium_image_check(html_path: Path, tmp_path: Path) -> dict:
    """Loads a copy of the page (1280 px wide window) with a check appended; returns {'total', 'broken',
    'tables', 'too_wide', 'page'} from the dumped DOM: images that did not load, tables wider than the page."""
    probe = html_path.with_name("_imgcheck.html")
    probe.write_text(html_path.read_text().replace("</body>", IMAGE_CHECK + "</body>"))
    profile = tmp_path / "chromium-profile"
    cmd = [
        str(CHROMIUM),
        *CHROMIUM_FLAGS,
        WINDOW,
        f"--user-data-dir={profile}",
        "--virtual-time-budget=15000",
        "--dump-dom",
        probe.as_uri(),
    ]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    finally:
        probe.unlink()
        shutil.rmtree(profile, ignore_errors=True)
    match = re.search(r'<pre id="imgcheck">([^<]*)</pre>', proc.stdout)
    assert match, f"chromium printed no image check (rc {proc.returncode}): {proc.stderr[-2000:]}"
    return json.loads(match.group(1).replace("&quot;", '"'))


@pytest.mark.skipif(
    not CHROMIUM.is_file(),
    reason="Debian's chromium is not installed at /usr/bin/chromium (apt-get update && apt-get install -y chromium)",
)
def test_html_report_opens_in_headless_chromium_with_every_image_loaded_and_every_table_fitting(tiny_report, tmp_path):
    stress_suite = pytest.importorskip("harness.accuracy.stress", reason="the accuracy work's stress suite is not here")
    out = tmp_path / "with-stability"
    shutil.copytree(tiny_report, out)
    table = tmp_path / "stability.json"
    stress_suite.write_stability_table([stress_suite.run_case("all empty")], table)
    html = write_report(out, out, stability=table).html  # the stability table has the longest text cells
    result = _chromium_image_check(html, tmp_path)
    expected = len(re.findall(r"<img ", html.read_text()))
    assert result["total"] == expected > 0
    assert result["broken"] == []
    assert result["tables"] == html.read_text().count("<table>") > 10
    assert result["too_wide"] == [], result
    broken_page = tmp_path / "broken" / "index.html"
    broken_page.parent.mkdir()
    broken_page.write_text(
        '<html><body><img src="missing.png"><div style="width:300px"><table><tr><td>'
        + "x" * 400
        + "</td></tr></table></div></body></html>"
    )
    check = _chromium_image_check(broken_page, tmp_path)
    assert check["broken"] == ["missing.png"] and len(check["too_wide"]) == 1  # the checks can fail


def test_html_tables_fit_when_every_row_carries_long_timing_flags(tiny_report, tmp_path, monkeypatch):
    """On a loaded machine many rows get 'bimodal: ...' flags; the tables must still fit the page."""
    long_flags = "cap 2/3; bimodal: " + ", ".join(f"{p} {9.5 - i:.3g}x" for i, p in enumerate(engine.vocabulary.PHASES))
    monkeypatch.setattr(report_stats, "flags", lambda row: long_flags)
    out = tmp_path / "flagged"
    shutil.copytree(tiny_report, out)
    html = write_report(out, out).html
    assert html.read_text().count(long_flags.split(";")[1].strip()[:20]) > 3
    result = _chromium_image_check(html, tmp_path)
    assert result["too_wide"] == [], result


def test_runner_hands_a_memory_mapped_volume_to_the_engine_uncopied(tmp_path, dataset_cache, monkeypatch):
    """The cache memory-maps large volumes read-only; the runner gives that map to engine.Volume as it is (a
    copy would cost the volume's size in memory: 8 GB at 2048^3) and its images still equal naive's."""
    monkeypatch.setattr(cache, "MMAP_THRESHOLD_BYTES", 0)
    handed = []

    class RecordingVolume(engine.Volume):
        """engine.Volume that records what array it was given."""

        def __init__(self, array, *args, **kwargs):
            handed.append((isinstance(array, np.memmap), array.flags.writeable))
            super().__init__(array, *args, **kwargs)

    monkeypatch.setattr(engine, "Volume", RecordingVolume)
    suite = small_suite("memmap", builders='["naive", "lbvh"]', extra='mode = ["range"]')
    summary = run_suite(suite, tmp_path, progress=False, log=lambda *_: None, backends=["cpu"])
    assert summary.measured == 2 and summary.failed == 0
    assert handed == [(True, False)]
    assert read_results(tmp_path)["image_equal"].astype(bool).all()
