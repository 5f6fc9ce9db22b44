"""Report Table 1 and the builder comparison with cell grids beside the LBVH: their rebuild, render, frame,
per-ray counters and each row's frame against the fastest exact structure (synthetic rows, fixed values)."""

from __future__ import annotations

from harness.report.writer import build_document
from harness.report.document import Table
from tests.helpers.rows import config, frame, rows_of

RAYS = 100


def _counted(builder, mode, frame_ms, fetches, leaves, samples, **extra):
    """Three repeats of a configuration with these per-ray counters (over RAYS rays in the volume)."""
    per = {
        "fetches": [fetches * RAYS] * 3,
        "box_tests": [fetches * RAYS] * 3,
        "leaves_visited": [leaves * RAYS] * 3,
        "samples": [samples * RAYS] * 3,
        "rays_in_volume": [RAYS] * 3,
    }
    per.update({k: [v] * 3 for k, v in extra.items()})
    return rows_of(config(builder, mode), [frame_ms] * 3, **per)


def _document(tmp_path):
    rows = frame(
        rows_of(config("naive", None), [30.0] * 3),
        _counted("lbvh", "range", 10.0, 180.0, 11.5, 124.0),
        _counted(
            "lbvh",
            "paper",
            9.6,
            170.0,
            11.0,
            120.0,
            image_equal=[False] * 3,
            differing_pixels=[2] * 3,
            max_abs_diff=[0.01] * 3,
        ),
        _counted("grid-dda", "range", 8.0, 250.0, 11.7, 124.0, max_radius=1, mean_empty_radius=1.0),
        _counted("grid-distance", "range", 12.0, 88.0, 11.7, 124.0, max_radius=8, mean_empty_radius=3.94),
        _counted("ploc-r8", "range", 11.0, 179.0, 11.5, 124.0),
    )
    doc, _ = build_document(rows, tmp_path)
    return doc


def _tables(doc, anchor):
    section = next(s for s in doc.sections if s.anchor == anchor)
    return [b for b in section.blocks if isinstance(b, Table)]


def test_table1_shows_the_grids_beside_the_lbvh_and_who_wins_the_frame(tmp_path):
    (table,) = _tables(_document(tmp_path), "table1")
    col = {name: i for i, name in enumerate(table.columns)}
    got = {r[col["structure/mode"]]: r for r in table.rows}
    # the LBVH's modes first, then the grids; PLOC and naive are not Table 1 rows
    assert list(got) == ["lbvh/paper", "lbvh/range", "grid-dda/range", "grid-distance/range"]
    assert [got[k][col["frame vs fastest"]] for k in got] == ["inexact, x1.20", "x1.25", "fastest", "x1.50"]
    dda = got["grid-dda/range"]
    assert dda[col["construction ms"]] == "0.800" and dda[col["render ms"]] == "7.20"
    assert dda[col["total frame ms"]] == "8" and dda[col["naive ms"]] == "30"
    assert dda[col["speed-up vs naive (render / frame)"]] == "3.75 / 3.75"
    assert dda[col["per ray: fetches / leaves / samples"]] == "250 / 11.7 / 124"
    assert got["grid-distance/range"][col["per ray: fetches / leaves / samples"]] == "88 / 11.7 / 124"
    assert got["lbvh/range"][col["no-empty-space ms"]] == "n/m"


def test_builder_tables_name_grid_counters_and_radii(tmp_path):
    build, render = _tables(_document(tmp_path), "builders")
    radius = build.columns.index("grid cap / mean empty radius")
    by_builder = {r[0]: r for r in build.rows}
    assert by_builder["grid-distance"][radius] == "8 / 3.94" and by_builder["grid-dda"][radius] == "1 / 1"
    assert by_builder["lbvh"][radius] == "n/m"
    reads = render.columns.index("node fetches or cell reads / ray")
    assert {r[0]: r[reads] for r in render.rows}["grid-distance"] == "88"
