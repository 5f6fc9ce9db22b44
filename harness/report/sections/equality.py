"""Image equality: every accelerated image against naive marching of the same view, bit for bit, the difference
images of those that differ, and external reference renderers apart, with their PSNR against naive."""

from __future__ import annotations

from harness.report.document import ImageGrid, Paragraph, Section, Table
from harness.report.external_reference import PSNR_VS_NAIVE, is_accelerated, is_external
from harness.report.formatting import SCENE_HEADER, cells, fmt, scene_cells, fmt_param, fmt_rotation
from harness.report.sections.registry import ReportContext, section

SORT = ["dataset", "size", "tf", "backend", "builder", "mode", "step", "ert"]


def external_table(scenes) -> Table | None:
    """External reference renderers: their image against naive marching by PSNR (they are not ours, so they
    are not expected to be bit-identical); None when the run has none."""
    ext = scenes[is_external(scenes)] if not scenes.empty else scenes
    if ext.empty:
        return None
    return Table(
        ["dataset", "dims", "tf", "backend", "renderer", "step", "views", "PSNR vs naive (dB)", "render ms"],
        [
            [
                *cells(r, ("dataset", "dims", "tf", "backend", "builder")),
                fmt_param(r["step"]),
                int(r["views"]),
                fmt(r.get(PSNR_VS_NAIVE)),
                fmt(r["render_ms"]),
            ]
            for _, r in ext.sort_values(SORT).iterrows()
        ],
        "External reference renderers (not ours: another sampler and compositing, so not bit-identical by design): "
        "PSNR of their image against our naive image of the same view, mean over views",
    )


@section("Image equality", "equality")
def equality_section(sec: Section, ctx: ReportContext) -> None:
    """Bitwise equality of every accelerated image with naive marching, and the difference images."""
    scenes, configs = ctx.scenes, ctx.configs
    accel = scenes[is_accelerated(scenes)] if not scenes.empty else scenes
    external = external_table(scenes)
    if accel.empty:
        sec.add(Paragraph("No accelerated configurations in these results: nothing to compare with naive.", note=True))
        if external:
            sec.add(external)
        return
    body = [
        [
            *scene_cells(r),
            f"{int(r['views_equal'])}/{int(r['views'])}",
            f"{int(r['repeats_equal'])}/{int(r['repeats_measured'])}",
            fmt(r["max_abs_diff"]),
            fmt(r["differing_pixels"]),
        ]
        for _, r in accel.sort_values(SORT).iterrows()
    ]
    sec.add(
        Table(
            [
                *SCENE_HEADER,
                "views equal",
                "repeats equal",
                "max abs diff",
                "max differing pixels",
            ],
            body,
            "Every repeat's image against the naive image of the same view, bit for bit",
        )
    )
    if external:
        sec.add(external)
    unequal = configs[is_accelerated(configs) & (configs["repeats_equal"] < configs["repeats_measured"])]
    diffs = [
        (p, r)
        for p, r in ((r.get("diff_png"), r) for _, r in unequal.iterrows())
        if isinstance(p, str) and (ctx.out_dir / p).is_file()
    ]
    if unequal.empty:
        sec.add(Paragraph("Every accelerated image equals the naive image bit for bit: there is no difference image."))
        return
    sec.add(
        Paragraph(
            f"{len(unequal)} configuration(s) differ from naive; {len(diffs)} difference image(s) stored "
            "(the run keeps a limited number). Panels: naive | accelerated | difference (black: equal; "
            "magenta: below 1/255; yellow to white: larger, scaled to the largest difference; dark red "
            "rings only mark where differing pixels are)."
        )
    )
    if diffs:
        sec.add(
            ImageGrid(
                [
                    (
                        p,
                        f"{r['dataset']}{r['size']} {r['tf']} {r['builder']}/{r['mode']} {r['backend']} "
                        f"rot{fmt_rotation(r)}: {fmt(r['differing_pixels'])} px, max {fmt(r['max_abs_diff'])}",
                    )
                    for p, r in diffs
                ]
            )
        )
