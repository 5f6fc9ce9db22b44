"""3-D view of bricks and BVH leaves: pyvista off-screen views of the non-empty bricks and node boxes of saved
builds."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from harness.report.document import ImageGrid, Paragraph, Section
from harness.report.leaves_view import NODE_DEPTH_SHOWN, render_leaves_view
from harness.report.sections.registry import ReportContext, section

MAX_LEAF_VIEWS = 4
NO_BUILDS = "No saved builds (brick and leaf boxes) with these results."


@section("3-D view of bricks and BVH leaves", "leaves", needs="tree_npz", missing=NO_BUILDS)
def leaves_section(sec: Section, ctx: ReportContext) -> None:
    """pyvista off-screen views of the non-empty bricks and node boxes of saved builds."""
    configs = ctx.configs
    trees = configs[configs["tree_npz"].map(lambda p: isinstance(p, str) and (ctx.out_dir / p).is_file())]
    trees = trees[trees["tf"] != "dense"]
    if trees.empty:
        sec.add(Paragraph(NO_BUILDS, note=True))
        return
    trees = trees.sort_values(["size", "dataset"], kind="stable")
    lbvh = trees[(trees["builder_name"] == "lbvh") & (trees["mode"] == "range")].drop_duplicates(["dataset", "size"])
    others = trees[trees["builder_name"].str.startswith("obvhs")].drop_duplicates(["dataset", "size"]).head(1)
    chosen = pd.concat([lbvh, others]).drop_duplicates("tree_npz").head(MAX_LEAF_VIEWS)
    if chosen.empty:
        chosen = trees.drop_duplicates("tree_npz").head(1)
    items = []
    for _, r in chosen.iterrows():
        title = f"{r['dataset']} {r['dims']} {r['tf']}: {r['builder']}/{r['mode']}"
        png = ctx.figure_path("leaves_" + Path(r["tree_npz"]).stem + ".png")
        ok, reason = render_leaves_view(ctx.out_dir / r["tree_npz"], png, title)
        if not ok:
            sec.add(Paragraph(f"The 3-D view could not be rendered on this machine: {reason}", note=True))
            return
        ctx.figures.append(png)
        items.append((ctx.relative(png), title))
    sec.add(
        ImageGrid(
            items,
            "Non-empty bricks coloured by their order in the tree's leaves (Morton order for the "
            f"LBVH); black wire boxes: the tree's nodes at depth {NODE_DEPTH_SHOWN}. Rendered "
            "off-screen with pyvista (VTK EGL window).",
            wide=True,
        )
    )
