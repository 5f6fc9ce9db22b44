"""The vtk-fixed-point row in a run: measured beside ours, compared by PSNR (never an equality failure), shown in the
report without breaking it; an error row with the reason where VTK is installed but its offscreen window fails, and a
row "not available" with the reason, which fails nothing, where VTK is not installed."""

from __future__ import annotations

import math
import os

import pytest

from baselines import vtk_fixed_point
from harness.report.sections.headline import equality_line
from harness.report.summaries import config_summary
from harness.report.writer import write_report
from harness.run.machine_info import commit_info, machine_info
from harness.run.results_store import STATUS_UNAVAILABLE, ResultsStore, latest_rows, read_results
from harness.run.runner import run_suite
from harness.run.suite import parse_suite
from harness.run.vtk_row import IMAGE_CHECK_PSNR

SUITE = """
name = "vtk-row"
[timing]
warmup = 1
min_repeats = 2
max_repeats = 2
[accuracy]
pixels = 64
views = 1
[axes]
dataset = ["aneurism"]
size = [48]
backend = ["cpu"]
builder = ["naive", "lbvh", "vtk-fixed-point"]
image = [[32, 32]]
rotations = [[20, 30, 0]]
"""
# The aneurism-like 48^3 view measures about 35 dB (oblique view, like tests/baselines' blobs); a mis-framed image
# would be under 20.
MIN_PSNR_DB = 25.0


def test_vtk_row_is_measured_and_compared_by_psnr(tmp_path, dataset_cache):
    reason = vtk_fixed_point.offscreen_unavailable_reason()
    if reason is not None:
        pytest.skip(reason)
    summary = run_suite(parse_suite(SUITE), tmp_path, progress=False, log=lambda *a: None)
    assert summary.failed == 0, summary.errors
    rows = read_results(tmp_path)
    vtk = rows[rows["builder"] == vtk_fixed_point.NAME]
    ours = rows[rows["builder"] != vtk_fixed_point.NAME]
    assert len(vtk) == 2 and (vtk["status"] == "ok").all()
    assert (vtk["mode"] == "-").all() and (vtk["image_check"] == IMAGE_CHECK_PSNR).all()
    assert vtk["image_equal"].isna().all()
    assert (vtk["naive_psnr"] > MIN_PSNR_DB).all() and (vtk["render_ms"] > 0).all() and (vtk["frame_ms"] > 0).all()
    assert (vtk["interleaved"] == 3).all()  # timed in the same rounds as naive and the LBVH
    assert ours["image_equal"].astype(bool).all() and ours["image_check"].isna().all()
    assert not math.isnan(float(vtk["ref_psnr"].iloc[0]))  # also measured against the float64 reference
    assert "bit-identical" in equality_line(config_summary(latest_rows(rows)))
    paths = write_report(tmp_path, tmp_path / "report")
    markdown = paths.markdown.read_text()
    assert "differ from naive" not in markdown
    assert vtk_fixed_point.NAME in markdown


def test_vtk_row_without_offscreen_window_is_an_error_row_with_the_reason(tmp_path, dataset_cache, monkeypatch):
    probe = vtk_fixed_point.OffscreenProbe("no EGL display (test)", installed=True)
    monkeypatch.setattr(vtk_fixed_point, "probe_offscreen", lambda: probe)
    summary = run_suite(parse_suite(SUITE), tmp_path, progress=False, log=lambda *a: None)
    rows = read_results(tmp_path)
    vtk = rows[rows["builder"] == vtk_fixed_point.NAME]
    assert summary.failed == 1 and summary.unavailable == 0 and len(vtk) == 1 and (vtk["status"] == "error").all()
    assert "VTK reference unavailable: no EGL display (test)" in vtk["error"].iloc[0]
    assert (rows[rows["builder"] != vtk_fixed_point.NAME]["status"] == "ok").all()


def test_vtk_row_without_vtk_is_not_available_and_fails_nothing(tmp_path, dataset_cache, monkeypatch):
    """VTK not installed (the GPU machine of 2026-12-20): the probe says so, the row is recorded as not available with
    the reason, the run has no failure (`bvhbench run` exits 0), the report lists it apart from failures, and a later
    run where VTK is installed measures it (only ok rows count as measured)."""
    blocker = tmp_path / "no_vtk"
    (blocker / "vtkmodules").mkdir(parents=True)
    (blocker / "vtkmodules" / "__init__.py").write_text("raise ImportError('no vtk here (test)')\n")
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(filter(None, [str(blocker), os.environ.get("PYTHONPATH")])))
    probe = vtk_fixed_point.probe_offscreen()  # the real probe, in a child process that cannot import vtk
    assert not probe.ok and not probe.installed and "no vtk here (test)" in probe.reason, probe
    monkeypatch.setattr(vtk_fixed_point, "probe_offscreen", lambda: probe)
    out = tmp_path / "run"
    summary = run_suite(parse_suite(SUITE), out, progress=False, log=lambda *a: None)
    assert summary.failed == 0 and summary.unavailable == 1 and summary.measured == 2, summary
    rows = read_results(out)
    vtk = rows[rows["builder"] == vtk_fixed_point.NAME]
    assert len(vtk) == 1 and (vtk["status"] == STATUS_UNAVAILABLE).all()
    assert "VTK is not installed here" in vtk["error"].iloc[0]
    markdown = write_report(out, out / "report").markdown.read_text()
    assert "not available on this machine" in markdown and "0 failed" in markdown
    assert "Failed configurations" not in markdown
    store = ResultsStore(out)
    machine, commit = machine_info(), commit_info()
    done = store.measured_keys(commit["commit"], machine["machine_id"])
    assert vtk["config_key"].iloc[0] not in done and len(done) == 2  # measured again once VTK is installed
