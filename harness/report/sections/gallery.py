"""Gallery: the stored naive renders of each scene's first views (the reference every exact image equals)."""

from __future__ import annotations

from harness.report.document import ImageGrid, Paragraph, Section
from harness.report.formatting import fmt_rotation, setting_caption
from harness.report.sections.registry import ReportContext, section
from harness.report.summaries import primary_scenes, scene_summary


NO_RENDERS = "No renders stored with these results."


@section("Gallery", "gallery", needs="render_png", missing=NO_RENDERS)
def gallery_section(sec: Section, ctx: ReportContext) -> None:
    """The stored naive renders (equal to every exact accelerated image of the same view)."""
    items, missing = [], 0
    seen = set()
    primary = primary_scenes(scene_summary(ctx.configs))
    setting = ["dataset", "size", "backend", "step", "ert", "brick_size", "image_w", "image_h", "camera"]
    configs = ctx.configs.merge(primary[setting].drop_duplicates(), on=setting, how="inner")
    for _, r in configs.sort_values(["dataset", "size", "tf", "backend", "rot_x", "rot_y", "rot_z"]).iterrows():
        p = r["render_png"]
        if not isinstance(p, str) or p in seen:
            continue
        seen.add(p)
        if (ctx.out_dir / p).is_file():
            items.append((p, f"{r['dataset']} {r['dims']} {r['tf']} ({r['backend']}, rot {fmt_rotation(r)})"))
        else:
            missing += 1
    if items:
        sec.add(
            ImageGrid(
                items,
                f"Naive renders (the equality reference) of the first views of each scene, {setting_caption(configs)}",
            )
        )
    if missing or not items:
        sec.add(
            Paragraph(
                f"{missing} render image(s) named by the rows are not on disk next to the results."
                if missing
                else NO_RENDERS,
                note=True,
            )
        )
