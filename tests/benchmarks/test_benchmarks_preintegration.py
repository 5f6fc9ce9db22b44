"""The pre-integration targets benchmark (benchmarks.preintegration) on a tiny volume: its JSON names every
measured ratio and its report prints each target; nothing about the timings is asserted."""

import json

import engine
from benchmarks import preintegration


def test_tiny_run_writes_every_ratio(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("BVHBENCH_CACHE", str(tmp_path / "cache"))
    out = tmp_path / "preintegration.json"
    args = ["--datasets", "aneurism", "--size", "32", "--image", "16", "--pixels", "64", "--repeats", "1"]
    assert preintegration.main(args + ["--out", str(out)]) == 0
    (row,) = json.loads(out.read_text())["rows"]
    narrow, sparse = row["narrow"], row["sparse"]
    assert row["dataset"] == "aneurism32" and narrow["table_entries"] == 256
    assert [p["step"] for p in narrow["plain"]] == list(preintegration.PLAIN_STEPS)
    assert 0 < narrow["pixels"] <= 64 and narrow["preintegrated"]["rmse"] >= 0
    if narrow["plain_step_at_equal_rmse"] is not None:
        assert narrow["plain_step_at_equal_rmse"] in preintegration.PLAIN_STEPS
        assert narrow["speedup_at_equal_rmse"] > 0
    assert sparse["cost"] == sparse["preintegrated_ms"] / sparse["point_ms"]
    text = capsys.readouterr().out
    for target in ("pixels off by > 1/255", "time at equal error", f"sparse step {preintegration.STEP:g}"):
        assert target in text
    assert preintegration.POINT == engine.DEFAULT_CLASSIFICATION
