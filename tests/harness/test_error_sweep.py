"""Run time against error: a tiny sweep (rows, equality with naive, error falling with the step),
the Pareto front, row files and the figure."""

import csv
import json
import math

import numpy as np
import pytest

import engine
from benchmarks import error_sweep as bench_error_sweep
from engine.scenes import band_tf, blob_volume, ramp_tf
from harness.accuracy.error_sweep import (
    ROW_FIELDS,
    SweepConfig,
    SweepScene,
    available_builders,
    pareto_front,
    pareto_rows,
    read_rows,
    run_sweep,
    write_rows,
)
from harness.report.accuracy_figures import plot_runtime_vs_error


@pytest.fixture(scope="module")
def sweep_rows():
    """naive, lbvh (and embree where embreex imports) on one 24x20x22 scene, 12x12 pixels."""
    arr = blob_volume((22, 20, 24), seed=3, count=5, radius=3.0)
    scene = SweepScene("blobs", arr, ramp_tf(30), {"rot": lambda v: engine.OrthoCamera.fit(v, 12, 12, (20, 30, 0))})
    builders = tuple(b for b in available_builders(include_obvhs=False) if b in ("naive", "lbvh", "embree"))
    config = SweepConfig(
        steps=(1.0, 0.5, 0.25),
        erts=(None, 0.95),
        brick_sizes=(4, 8),
        modes=("paper", "vote", "range"),
        builders=builders,
        repeats=1,
        reference_step=1 / 16,
    )
    return run_sweep([scene], config), builders


def test_rows_cover_the_axes(sweep_rows):
    rows, builders = sweep_rows
    accelerated = len(builders) - 1
    assert len(rows) == len(engine.CLASSIFICATIONS) * 3 * 2 * (1 + accelerated * 2 * 3)
    assert {r["classification"] for r in rows} == set(engine.CLASSIFICATIONS)
    for r in rows:
        assert set(ROW_FIELDS) <= set(r)
        assert r["frame_ms"] >= r["render_ms"] >= 0 and r["rmse"] >= 0 and r["reference_step"] == 1 / 16
    naive = [r for r in rows if r["builder"] == "naive"]
    assert all(r["mode"] is None and r["brick_size"] is None for r in naive)
    assert {r["brick_size"] for r in rows if r["builder"] == "lbvh"} == {4, 8}


def test_conservative_modes_equal_naive(sweep_rows):
    rows, _ = sweep_rows
    exact = [r for r in rows if r["mode"] in ("vote", "range")]
    assert exact and all(r["equal_to_naive"] for r in exact)
    for r in rows:
        assert r["equal_to_naive"] == (r["pixels_differing_from_naive"] == 0)


@pytest.mark.parametrize("classification", engine.CLASSIFICATIONS)
def test_error_falls_with_the_step(sweep_rows, classification):
    rows, _ = sweep_rows
    naive = [r for r in rows if r["builder"] == "naive" and r["classification"] == classification]
    off = {r["step"]: r["rmse"] for r in naive if r["ert"] is None}
    early = {r["step"]: r["rmse"] for r in naive if r["ert"] == 0.95}
    if classification == engine.DEFAULT_CLASSIFICATION:
        assert off[1.0] > off[0.5] > off[0.25] > 0
    else:  # on this smooth ramp the segments' error is mostly the ray ends' (first order, irregular)
        assert off[1.0] > off[0.25] > 0
    assert all(early[s] >= off[s] - 1e-9 for s in off)  # early termination only adds error


def test_segments_see_a_thin_band_that_points_alias():
    """Both classifications approximate the reference's continuous model; on a TF band thinner than the
    value change over one step, point samples alias it and segments integrate it: far closer at large steps."""
    arr = blob_volume((22, 20, 24), seed=3, count=5, radius=3.0)
    cams = {"rot": lambda v: engine.OrthoCamera.fit(v, 12, 12, (20, 30, 0))}
    scene = SweepScene("blobs-band", arr, band_tf(120, 4, (0.0, 255.0)), cams)
    config = SweepConfig(steps=(1.0, 0.5), erts=(None,), builders=("naive",), repeats=1, reference_step=1 / 16)
    rows = run_sweep([scene], config)
    rmse = {(r["classification"], r["step"]): r["rmse"] for r in rows}
    assert all(rmse["preintegrated", s] < rmse["point", s] / 5 for s in (1.0, 0.5))


def test_pareto_front_of_the_sweep(sweep_rows):
    """One front per sample classification, each undominated among the rows of its classification."""
    rows, _ = sweep_rows
    front = [r for r in rows if r["pareto"]]
    assert {r["classification"] for r in front} == set(engine.CLASSIFICATIONS)
    for r in front:
        assert not any(
            o["frame_ms"] <= r["frame_ms"]
            and o["rmse"] <= r["rmse"]
            and (o["frame_ms"] < r["frame_ms"] or o["rmse"] < r["rmse"])
            for o in rows
            if o["classification"] == r["classification"]
        )
    order = list(engine.CLASSIFICATIONS)
    assert pareto_rows(rows) == sorted(front, key=lambda r: (order.index(r["classification"]), r["frame_ms"]))


def test_pareto_front_by_hand():
    pts = [(1, 5), (2, 3), (2, 4), (3, 3), (4, 1), (5, 1), (0.5, 9), (2, 3)]
    rows = [{"dataset": "d", "camera": "c", "frame_ms": x, "rmse": y} for x, y in pts]
    rows.append({"dataset": "e", "camera": "c", "frame_ms": 9, "rmse": 9})
    pareto_front(rows)
    assert [r["pareto"] for r in rows] == [True, True, False, False, True, False, True, True, True]


def test_row_files_round_trip(sweep_rows, tmp_path):
    rows, _ = sweep_rows
    rows = [dict(r) for r in rows]
    rows[0]["psnr"] = math.inf
    write_rows(rows, tmp_path / "rows.json", tmp_path / "rows.csv")
    back = read_rows(tmp_path / "rows.json")
    assert len(back) == len(rows) and back[0]["psnr"] == math.inf
    assert [r["pareto"] for r in back] == [r["pareto"] for r in rows]
    json.loads((tmp_path / "rows.json").read_text())  # strict JSON: no bare Infinity/NaN
    with open(tmp_path / "rows.csv") as f:
        table = list(csv.DictReader(f))
    assert len(table) == len(rows) and list(table[0]) == list(ROW_FIELDS)
    assert table[0]["mode"] == "" and float(table[0]["rmse"]) == pytest.approx(rows[0]["rmse"])


def test_figure(sweep_rows, tmp_path):
    rows, _ = sweep_rows
    path = plot_runtime_vs_error(rows, tmp_path / "fig.png")
    assert path.stat().st_size > 10_000
    other = [dict(r, ert=0.5, rmse=0.0) for r in rows[:3]]  # an unlisted ert and zero error still draw
    plot_runtime_vs_error(other, tmp_path / "fig2.png", title="t")
    with pytest.raises(ValueError, match="no rows"):
        plot_runtime_vs_error([], tmp_path / "none.png")


def test_available_builders_start_with_naive_and_lbvh():
    names = available_builders()
    assert names[:2] == ["naive", "lbvh"]
    assert all(n in ("embree",) or n.startswith("obvhs-") for n in names[2:])
    assert np.all([n not in available_builders(include_obvhs=False) for n in names if n.startswith("obvhs")])


def test_bench_script_quick(tmp_path, monkeypatch):
    """benchmarks.error_sweep --quick writes every output file."""
    monkeypatch.setenv("BVHBENCH_CACHE", str(tmp_path / "cache"))
    out = tmp_path / "accuracy"
    assert (
        bench_error_sweep.main(
            [
                "--quick",
                "--size",
                "32",
                "--image",
                "16",
                "--repeats",
                "1",
                "--no-stress",
                "--datasets",
                "aneurism",
                "--builders",
                "naive,lbvh",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    for name in (
        "error_sweep.json",
        "error_sweep.csv",
        "runtime_vs_error.png",
        "pareto.md",
        "errors_per_step.json",
        "errors_per_step.md",
        "meta.json",
    ):
        assert (out / name).is_file(), name
    rows = read_rows(out / "error_sweep.json")
    assert {r["builder"] for r in rows} == {"naive", "lbvh"} and any(r["pareto"] for r in rows)
    summary = json.loads((out / "errors_per_step.json").read_text())
    steps = [(r["classification"], r["step"]) for r in summary[0]["naive"]]
    assert steps == [(c, s) for c in engine.CLASSIFICATIONS for s in (1.0, 0.25)]
    assert {r["dataset"] for r in rows} == {"aneurism32", "aneurism32-narrow"}
    assert {(r["dataset"], r["classification"]) for r in rows if r["pareto"]} == {
        (d, c) for d in ("aneurism32", "aneurism32-narrow") for c in engine.CLASSIFICATIONS
    }
