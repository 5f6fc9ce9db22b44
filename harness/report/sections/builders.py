"""Builder comparison: build time, the traversed tree's quality and render time of every builder, per volume,
backend and transfer function, with a figure of one panel per volume, backend and preset."""

from __future__ import annotations

import math

import pandas as pd

from harness.report import figures as report_figures
from harness.report import stats as report_stats
from harness.report.columns import VIEW_SET_COLUMNS
from harness.report.counters import per_ray, tree_quality_cell
from harness.report.document import Figure, Paragraph, Section, Table
from harness.report.footnotes import Footnotes
from harness.report.formatting import NOT_MEASURED, fmt, fmt_iqr, image_label, row_key, setting_caption
from harness.report.preset_notes import preset_paragraph
from harness.report.sections.registry import ReportContext, section
from harness.report.spread import SPREAD_LEGEND, render_with_enumeration, speedup
from harness.report.summaries import primary_scenes


def grid_radii(row) -> str:
    """'8 / 3.94' for a cell grid (its distance cap, the mean radius of its empty cells), n/m otherwise."""
    cap, mean = (pd.to_numeric(row.get(k), errors="coerce") for k in ("max_radius", "mean_empty_radius"))
    if cap is None or mean is None or math.isnan(cap) or math.isnan(mean):
        return NOT_MEASURED
    return f"{int(cap)} / {fmt(mean)}"


def path_label(row) -> str:
    """'bvh-wide8 (auto)': the render path of a row and how it was chosen."""
    choice = row.get("render_choice")
    if isinstance(choice, str) and choice:
        return f"{row['render_path']} ({choice})"
    return str(row["render_path"])


# The builder comparison's two tables, as (header, cell(scene row, naive scene row or None) -> text) columns:
# construction and tree quality, then rendering and the frame. A result column the runner starts recording
# is shown by adding one entry to the table it belongs to. Flags are footnotes (the cell holds their mark).
IDENTITY_COLUMNS = (
    ("builder", lambda r, n: r["builder"]),
    ("mode", lambda r, n: r["mode"]),
)
BUILD_COLUMNS = IDENTITY_COLUMNS + (
    ("build ms", lambda r, n: fmt_iqr(r["build_ms"], r["build_ms_iqr"])),
    ("classify ms", lambda r, n: fmt(r.get("phase_classify_ms"))),
    ("non-empty bricks", lambda r, n: fmt(r.get("bricks_nonempty"))),
    ("nodes", lambda r, n: tree_quality_cell(r, "nodes")),
    ("leaves", lambda r, n: tree_quality_cell(r, "leaves")),
    ("max depth", lambda r, n: tree_quality_cell(r, "max_depth")),
    ("SAH cost", lambda r, n: tree_quality_cell(r, "sah_cost")),
    ("sibling overlap", lambda r, n: fmt(r.get("overlapping_fraction"), 2)),
    ("grid cap / mean empty radius", lambda r, n: grid_radii(r)),
)
RENDER_COLUMNS = IDENTITY_COLUMNS + (
    ("render ms", lambda r, n: fmt_iqr(render_with_enumeration(r), r["render_ms_iqr"])),
    ("of it enumeration ms", lambda r, n: fmt(r.get("enumerate_ms"))),
    ("frame ms", lambda r, n: fmt_iqr(r["frame_ms"], r["frame_ms_iqr"])),
    ("render speed-up vs naive", lambda r, n: speedup(n, "render_ms", render_with_enumeration(r))),
    ("frame speed-up vs naive", lambda r, n: speedup(n, "frame_ms", r["frame_ms"])),
    ("node fetches or cell reads / ray", lambda r, n: fmt(per_ray(r)["fetches"])),
    ("box tests or DDA steps / ray", lambda r, n: fmt(per_ray(r)["box_tests"])),
    ("leaves entered or bricks marched / ray", lambda r, n: fmt(per_ray(r)["leaves_visited"])),
    ("samples / ray", lambda r, n: fmt(per_ray(r)["samples"])),
    ("jumps over empty bricks / ray", lambda r, n: fmt(per_ray(r)["skips"])),
    ("render path", lambda r, n: path_label(r)),
)
BUILDER_TABLES = (("construction and tree", BUILD_COLUMNS), ("rendering and frame", RENDER_COLUMNS))
BUILDERS_NOTE = (
    "Build ms is the construction proper: all LBVH phases; classify + rtcBuildBVH for embree-sah "
    "(Embree's own SAH tree, imported and rendered by the engine's traversal like the others); "
    "classify + commit for embree-recast (Embree's ray-tracing scene, enumerated by recasting rays "
    "from Python: it measures that loop, not a tree); classify + "
    "the obvhs builder call (process start, file I/O and import listed apart in the rows); "
    "classify + cell bytes + distance passes for the cell grids (grid-dda, grid-distance), all "
    "PLOC phases for ploc-r<radius>. Embree's render includes its per-ray brick enumeration. "
    "Tree columns are those of the tree the renderer traverses: for wide trees (lbvh-wide8, "
    "lbvh-merged-wide4/8, ...) the wide nodes, their leaf slots and the wide depth, not the binary tree they "
    "were collapsed from. SAH cost: the surface-area-weighted number of node boxes entered plus bricks "
    "tested by a random ray through the root box, the same measure for binary and wide trees "
    f"({NOT_MEASURED} for rows stored before the runner recorded it for wide trees). Counters are per ray "
    "that enters the volume box and do not depend on the backend: node fetches (binary trees: one node "
    "record per box tested; wide trees: one record per wide node entered), ray/box tests, leaves entered, "
    "samples taken and jumps over empty bricks inside leaves that hold some (min_fill < 1, cost leaves); "
    "for the cell grids, cell bytes read, DDA steps (events and jumps) and bricks marched. "
    "Render path: the path that drew the image; 'auto' marks the engine's choice by its cost model "
    "from a probe of the image (naive marching or the tree), 'forced' a path the caller fixed."
)


@section("Builder comparison", "builders")
def builders_section(sec: Section, ctx: ReportContext) -> None:
    """Build time, tree quality and render time of every builder, per volume, backend and transfer function."""
    if ctx.scenes.empty:
        sec.add(Paragraph("No successful rows: nothing to compare.", note=True))
        return
    view = primary_scenes(ctx.scenes)
    view = view[view["tf"] != "dense"] if (view["tf"] != "dense").any() else view
    path = report_figures.plot_builder_comparison(view, ctx.figure_path("builders.png"))
    ctx.figures.append(path)
    sec.add(
        Figure(
            ctx.relative(path),
            f"Build and render time per builder (log scale), one panel per volume, backend and preset "
            f"({', '.join(sorted(set(view['tf'])))}): median over repeats, mean over views; error bars: half "
            "the IQR of all repeats of all views, cut off at the bottom of the axis",
        )
    )
    presets = preset_paragraph(view["tf"])
    if presets:
        sec.add(Paragraph(presets))
    naive = {row_key(r, VIEW_SET_COLUMNS + ("tf",)): r for _, r in view[view["builder_name"] == "naive"].iterrows()}
    for (dataset, dims, backend, tf), sub in view.groupby(["dataset", "dims", "backend", "tf"], sort=True):
        ordered = sub.sort_values(["builder", "mode"])
        for part, columns in BUILDER_TABLES:
            notes = Footnotes()
            body = [
                [cell(r, naive.get(row_key(r, VIEW_SET_COLUMNS + ("tf",)))) for _, cell in columns]
                + [notes.mark(report_stats.flags(r))]
                for _, r in ordered.iterrows()
            ]
            sec.add(
                Table(
                    [header for header, _ in columns] + ["flags"],
                    body,
                    f"{dataset} {dims}, {tf} preset, {backend}: {part}. {image_label(sub.iloc[0])}, "
                    f"{int(sub['views'].max())} view(s), {setting_caption(sub)}.",
                )
            )
            footnote = notes.paragraph()
            if footnote:
                sec.add(footnote)
    sec.add(Paragraph(SPREAD_LEGEND))
    sec.add(Paragraph(BUILDERS_NOTE))
