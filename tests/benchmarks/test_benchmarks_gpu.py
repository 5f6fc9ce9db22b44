"""`python -m benchmarks.gpu` end to end on the CPU backend at tiny sizes: every section is written,
the exactness checks hold, and every target of the GPU issue is evaluated (none is asserted:
timings are not tested)."""

import json

import pytest

import engine
from benchmarks import gpu
from benchmarks.gpu import GRID_RADII, PLOC_RADII, SHAPES


def run_bench(out, *args) -> dict:
    """bench-gpu on the CPU backend (one repeat, volumes generated on the CPU) with `args`; its JSON."""
    rc = gpu.main(["--backend", "cpu", "--repeats", "1", "--generate-on", "cpu", *args, "--out", str(out)])
    assert rc == 0
    return json.loads(out.read_text())


@pytest.fixture(scope="module")
def bench_result(tmp_path_factory):
    return run_bench(tmp_path_factory.mktemp("bench_gpu") / "bench.json", "--sizes", "16", "24", "--image", "24")


def test_every_section_is_written(bench_result):
    assert bench_result["ceilings"]["copy_gbs"] > 0
    assert [r["size"] for r in bench_result["rows"]] == [16, 24]
    for row in bench_result["rows"]:
        assert set(row["builds"]) == {"range/bottom_up", "range/walk_to_root", "vote/bottom_up", "paper/bottom_up"}
        for b in row["builds"].values():
            assert b["bricks_nonempty"] <= b["bricks_total"] == row["bricks_total"]
            assert b["build_ms"] >= b["post_classify_ms"] >= 0
        assert row["bare_sort_ms"] > 0
        assert row["render"]["naive"]["samples"] >= row["render"]["bvh"]["samples"]
        assert 0.0 <= row["render"]["samples_skipped_fraction"] <= 1.0
        assert row["dense"]["bricks_nonempty"] == row["bricks_total"]
    assert bench_result["rows"][0]["render"]["brick_size_16"]["bvh_ms"] > 0
    assert "render" in bench_result["rows"][0]["dense"]
    for row in bench_result["rows"]:
        assert set(row["shapes"]) == set(SHAPES)
        binary = row["shapes"]["binary"]
        assert binary["shape_ms"] == 0.0 and binary["forced"]["path"] == "bvh"
        for name, sh in row["shapes"].items():
            assert sh["forced"]["choice"] == "forced" and sh["auto"]["choice"] == "auto"
            assert sh["forced"]["per_ray"]["samples"] > 0 and sh["leaves"] >= 1
            if "wide" in name:
                assert sh["forced"]["path"] == f"bvh-wide{SHAPES[name]['width']}" and sh["wide_nodes"] >= 1


def test_grid_rows_are_written(bench_result):
    for row in bench_result["rows"]:
        assert len(row["grids"]) == len(GRID_RADII) and "grid-dda" in row["grids"]
        for g in row["grids"].values():
            assert g["render"]["path"] == "grid" and g["equals_naive_bitwise"]
            assert g["build_ms"] >= g["phases_ms"]["classify"] >= 0 and g["render"]["per_ray"]["samples"] > 0
        assert row["grids"]["grid-dda"]["phases_ms"]["distance"] == 0.0
    names = [t["target"] for t in bench_result["targets"]]
    assert "grid-distance8 rebuild / LBVH range rebuild 24^3" in names and "every grid's image == naive 16^3" in names


def test_ploc_rows_are_written(bench_result):
    for row in bench_result["rows"]:
        assert set(row["ploc"]) == {f"ploc-r{r}" for r in PLOC_RADII}
        for p in row["ploc"].values():
            assert p["equals_naive_bitwise"] and p["sah_cost"] > 0 and p["build_ms"] >= p["phases_ms"]["cluster"] >= 0
            assert p["render"]["path"] in ("bvh", "bvh-ordered") and p["render"]["per_ray"]["samples"] > 0
    names = [t["target"] for t in bench_result["targets"]]
    assert "ploc-r8 SAH / LBVH SAH 16^3" in names and "ploc-r16 image == naive 24^3" in names


def test_exactness_checks_hold(bench_result):
    for row in bench_result["rows"]:
        assert row["deterministic_trees"]
        assert row["render"]["bvh_equals_naive_bitwise"]
        for sh in row["shapes"].values():
            assert sh["forced_equals_naive_bitwise"] and sh["auto_equals_naive_bitwise"]
    d = bench_result["rows"][0]["dense"]["render"]
    assert d["default_path"] in ("naive", "bvh")
    assert d["default_equals_naive_bitwise"] and d["forced_equals_naive_bitwise"]


def test_targets_are_evaluated(bench_result):
    names = [t["target"] for t in bench_result["targets"]]
    for prefix in (
        "vote classify 16^3",
        "paper classify 24^3",
        "range rebuild 24^3",
        "BVH over naive 16^3",
        "frame 24^3",
        "identical trees",
        "dense default frame / naive 16^3",
        "sort / bare sort 16^3",
        "best shape",
        "extra build of",
        "every shape's image == naive 24^3",
    ):
        assert any(n.startswith(prefix) for n in names), prefix
    for t in bench_result["targets"]:
        assert t["pass"] == (t["value"] >= t["bound"] if t["kind"] == ">=" else t["value"] <= t["bound"])
        assert (t["off_by"] is None) == t["pass"]


def test_missing_backend_is_a_clear_error(capsys, monkeypatch):
    monkeypatch.setattr(engine, "available_backends", lambda: ["cpu"])
    assert gpu.main(["--backend", "cuda", "--sizes", "16"]) == 2
    assert "cuda backend is not available" in capsys.readouterr().err


def test_skipped_sections_leave_no_rows_or_targets(tmp_path):
    args = ("--sizes", "16", "--image", "16", "--compare-image", "0", "--skip", "ploc", "grids")
    result = run_bench(tmp_path / "bench.json", *args)
    assert result["settings"]["skipped"] == ["ploc", "grids"]
    row = result["rows"][0]
    assert "shapes" in row and "ploc" not in row and "grids" not in row
    names = [t["target"] for t in result["targets"]]
    assert not any("ploc" in n or "grid" in n for n in names) and any("shape" in n for n in names)
