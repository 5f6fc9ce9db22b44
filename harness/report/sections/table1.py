"""The paper's Table 1: LBVH construction, total frame, naive and no-empty-space times, with the cell grids beside
the LBVH and each row's frame against the fastest exact structure of its volume."""

from __future__ import annotations

import math

import pandas as pd

from harness.report import stats as report_stats
from harness.report.columns import VIEW_SET_COLUMNS
from harness.report.counters import per_ray_cell
from harness.report.document import Paragraph, Section, Table
from harness.report.footnotes import Footnotes
from harness.report.formatting import (
    NOT_MEASURED,
    builder_mode,
    fmt,
    fmt_iqr,
    image_label,
    row_key,
    setting_caption,
)
from harness.report.sections.registry import ReportContext, section
from harness.report.spread import SPREAD_LEGEND, speedup
from harness.report.summaries import grid_rows, plain_lbvh, primary_scenes

EXACT_MODES = ("range", "vote")


def table1_order(scenes: pd.DataFrame) -> pd.DataFrame:
    """Table 1's rows in reading order: per dataset, size and backend, the LBVH's modes, then the grids."""
    return scenes.assign(_v=scenes["size"].astype(float), _g=grid_rows(scenes)).sort_values(
        ["dataset", "_v", "backend", "_g", "builder", "mode"], kind="stable"
    )


def frame_vs_fastest(rows: pd.DataFrame) -> dict:
    """Per Table 1 row (by index): its frame against the fastest exact (range/vote) row of its dataset, size and
    backend: 'fastest', 'x1.42' (1.42 times that frame), or for paper mode, whose images are not exact and which
    is compared but not ranked, 'inexact, x0.87'."""
    out = {}
    for _, sub in rows.groupby(["dataset", "dims", "backend"], sort=False):
        exact = sub[sub["mode"].isin(EXACT_MODES) & sub["frame_ms"].notna()]
        best = exact["frame_ms"].min() if len(exact) else float("nan")
        for idx, r in sub.iterrows():
            if math.isnan(best) or not r["frame_ms"] > 0:
                out[idx] = NOT_MEASURED
            elif r["mode"] not in EXACT_MODES:
                out[idx] = f"inexact, x{fmt(r['frame_ms'] / best)}"
            elif r["frame_ms"] == best:
                out[idx] = "fastest"
            else:
                out[idx] = f"x{fmt(r['frame_ms'] / best)}"
    return out


@section("Table 1: LBVH and cell-grid construction and frame times", "table1")
def table1_section(sec: Section, ctx: ReportContext) -> None:
    """The paper's Table 1 (LBVH construction, total frame, naive and no-empty-space times), with the cell grids
    beside the LBVH: their rebuild, render and frame, and which structure wins the frame and by how much."""
    scenes = ctx.scenes
    if scenes.empty or not (scenes["builder_name"] == "lbvh").any():
        sec.add(Paragraph("No LBVH rows in these results, so Table 1 cannot be drawn.", note=True))
        return
    scenes = primary_scenes(scenes)
    sparse = scenes["tf"] == "sparse"
    lbvh = scenes[plain_lbvh(scenes) & sparse]
    naive = {
        row_key(r, VIEW_SET_COLUMNS): r for _, r in scenes[(scenes["builder_name"] == "naive") & sparse].iterrows()
    }
    dense = {
        row_key(r, VIEW_SET_COLUMNS + ("builder", "mode")): r
        for _, r in scenes[(plain_lbvh(scenes) | grid_rows(scenes)) & (scenes["tf"] == "dense")].iterrows()
    }
    if lbvh.empty:
        sec.add(Paragraph("No LBVH rows with the sparse transfer function in these results.", note=True))
        return
    rows = table1_order(scenes[(plain_lbvh(scenes) | grid_rows(scenes)) & sparse])
    versus = frame_vs_fastest(rows)
    notes = Footnotes()
    body = []
    for idx, r in rows.iterrows():
        n = naive.get(row_key(r, VIEW_SET_COLUMNS))
        d = dense.get(row_key(r, VIEW_SET_COLUMNS + ("builder", "mode")))
        nonempty = r["bricks_nonempty"] / r["bricks_total"] if r.get("bricks_total") else float("nan")
        body.append(
            [
                r["dataset"],
                r["dims"],
                r["backend"],
                builder_mode(r),
                int(r["views"]),
                f"{100 * nonempty:.1f}%",
                fmt_iqr(r["build_ms"], r["build_ms_iqr"]),
                fmt(r["render_ms"]),
                fmt_iqr(r["frame_ms"], r["frame_ms_iqr"]),
                versus[idx],
                fmt(n["frame_ms"]) if n is not None else NOT_MEASURED,
                fmt(d["frame_ms"]) if d is not None else NOT_MEASURED,
                f"{speedup(n, 'render_ms', r['render_ms'])} / {speedup(n, 'frame_ms', r['frame_ms'])}",
                per_ray_cell(r),
                notes.mark(report_stats.flags(r)),
            ]
        )
    images = ", ".join(dict.fromkeys(image_label(r) for _, r in rows.iterrows()))
    sec.add(
        Table(
            [
                "dataset",
                "dims",
                "backend",
                "structure/mode",
                "views",
                "non-empty bricks",
                "construction ms",
                "render ms",
                "total frame ms",
                "frame vs fastest",
                "naive ms",
                "no-empty-space ms",
                "speed-up vs naive (render / frame)",
                "per ray: fetches / leaves / samples",
                "flags",
            ],
            body,
            "Sparse transfer function. Structures: the LBVH (plain binary tree, every classification mode) "
            "and the cell grids (grid-dda: the brick grid as a macrocell grid, marched by a 3-D DDA; "
            "grid-distance<r>: the same with a Chebyshev distance field capped at r for multi-brick jumps). "
            "Construction: what a transfer-function change costs, i.e. the LBVH build or the grid rebuild "
            "(classification, cell bytes, distance passes). Total frame = construction + render (the paper "
            "rebuilds on every transfer-function change). Frame vs fastest: the row's frame over the fastest "
            "exact (range/vote) row of the same dataset, size and backend; paper mode is inexact (it can miss "
            "samples) and is not ranked, so it may be under 1. No empty space: the same structure "
            "under the dense preset, every brick non-empty. Per ray entering the volume: node fetches (LBVH) "
            "or cell bytes read (grids); leaves entered or bricks marched; samples taken. "
            f"{SPREAD_LEGEND} {NOT_MEASURED}: not measured by the suite. Images: {images}. "
            f"{setting_caption(lbvh)}.",
        )
    )
    footnote = notes.paragraph()
    if footnote:
        sec.add(footnote)
