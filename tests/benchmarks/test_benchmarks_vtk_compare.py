"""benchmarks.vtk_compare on a small scene: every number it prints is there, VTK's per-sample cost uses naive's
sample positions, and our default render equals naive."""

from __future__ import annotations

import json

import pytest

from baselines.vtk_fixed_point import NAME, offscreen_unavailable_reason
from benchmarks import vtk_compare


def test_small_scene_reports_times_ratios_and_psnr(tmp_path, monkeypatch):
    reason = offscreen_unavailable_reason()
    if reason is not None:
        pytest.skip(reason)
    monkeypatch.setenv("BVHBENCH_CACHE", str(tmp_path / "cache"))
    scene = vtk_compare.Scene("aneurism", 48, "sparse", 32)
    monkeypatch.setattr(vtk_compare, "SCENES", (scene,))
    out = tmp_path / "vtk.json"
    assert vtk_compare.main(["--scenes", scene.name, "--repeats", "2", "--threads", "1", "--out", str(out)]) == 0
    with pytest.raises(SystemExit):
        vtk_compare.main(["--scenes", "nbody9-sparse-9"])
    row = json.loads(out.read_text())["rows"][0]
    r = row["threads"]["1"]
    assert row["scene"] == "aneurism48-sparse-32" and row["positions_all"] > 0
    for name in (NAME, "naive", "ours"):
        assert len(r[name]["ms"]) == 2 and 0 < r[name]["min_ms"] <= r[name]["median_ms"]
    assert r[NAME]["samples"] == r["naive"]["samples"] <= row["positions_all"]
    assert r[NAME]["ns_per_sample"] == pytest.approx(r[NAME]["min_ms"] * 1e6 / r["naive"]["samples"])
    assert r["vtk_over_naive"] == pytest.approx(r[NAME]["min_ms"] / r["naive"]["min_ms"])
    assert r["ours_equals_naive"] and r["psnr_vs_naive"] > 25.0
