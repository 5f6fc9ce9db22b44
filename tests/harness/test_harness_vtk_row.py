"""The vtk-fixed-point row in a run: measured beside ours, compared by PSNR (never an equality failure), shown in the
report without breaking it, and an error row with the reason where VTK's offscreen window is missing."""

from __future__ import annotations

import math

import pytest

from baselines import vtk_fixed_point
from harness.report.sections.headline import equality_line
from harness.report.summaries import config_summary
from harness.report.writer import write_report
from harness.run.results_store import latest_rows, read_results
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
    monkeypatch.setattr(vtk_fixed_point, "offscreen_unavailable_reason", lambda: "no EGL display (test)")
    summary = run_suite(parse_suite(SUITE), tmp_path, progress=False, log=lambda *a: None)
    rows = read_results(tmp_path)
    vtk = rows[rows["builder"] == vtk_fixed_point.NAME]
    assert summary.failed == 1 and len(vtk) == 1 and (vtk["status"] == "error").all()
    assert "VTK reference unavailable: no EGL display (test)" in vtk["error"].iloc[0]
    assert (rows[rows["builder"] != vtk_fixed_point.NAME]["status"] == "ok").all()
