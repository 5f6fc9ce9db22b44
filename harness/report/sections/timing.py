"""Timing statistics: per scene the frame time's median, IQR, min and repeat count over all views, the range of the
per-view medians, why repeating stopped, and every configuration with bimodal repeats."""

from __future__ import annotations

from harness.report import stats as report_stats
from harness.report.columns import SCENE_COLUMNS
from harness.report.document import Paragraph, Section, Table
from harness.report.footnotes import Footnotes
from harness.report.formatting import SCENE_HEADER, scene_cells, fmt, fmt_rotation, row_key
from harness.report.sections.registry import ReportContext, section
from harness.report.spread import SPREAD_LEGEND


@section("Timing statistics", "timing")
def timing_section(sec: Section, ctx: ReportContext) -> None:
    """Per scene: frame-time median, IQR, min and repeat count over all views, the per-view medians' range, why
    repeating stopped, and the flags; then every configuration with bimodal repeats."""
    scenes, configs = ctx.scenes, ctx.configs
    if scenes.empty:
        sec.add(Paragraph("No successful rows: no repeat statistics.", note=True))
        return
    interleaved = configs["interleaved"].max() if "interleaved" in configs else float("nan")
    sec.add(
        Paragraph(
            "Repeats of the configurations of one view (every builder and mode) are interleaved, A B C A B "
            "C ..., so drift of the machine falls on all of them alike"
            + (
                f" (up to {int(interleaved)} per round in these results)."
                if interleaved == interleaved
                else "; these results predate interleaving (measured one configuration after another)."
            )
        )
    )
    reasons = (
        configs.groupby(list(SCENE_COLUMNS), sort=False, dropna=False)["stop_reason"].agg(
            lambda v: ", ".join(f"{k} {n}" for k, n in v.value_counts().items())
        )
        if "stop_reason" in configs
        else None
    )
    notes = Footnotes()
    body = []
    for _, r in scenes.sort_values(["dataset", "size", "tf", "backend", "builder", "mode", "step", "ert"]).iterrows():
        why = reasons.get(row_key(r, SCENE_COLUMNS), "") if reasons is not None else ""
        body.append(
            [
                *scene_cells(r),
                int(r["views"]),
                fmt(r.get("frame_ms_n")),
                fmt(r["frame_ms"]),
                fmt(r.get("frame_ms_iqr")),
                fmt(r.get("frame_ms_min")),
                f"{fmt(r.get('frame_ms_view_lo'))} – {fmt(r.get('frame_ms_view_hi'))}",
                why,
                notes.mark(report_stats.flags(r)),
            ]
        )
    sec.add(
        Table(
            [
                *SCENE_HEADER,
                "views",
                "repeats",
                "frame ms (mean of view medians)",
                "IQR (all repeats)",
                "min",
                "view medians",
                "stopped by",
                "flags",
            ],
            body,
            f"Frame time per scene. {SPREAD_LEGEND}",
        )
    )
    footnote = notes.paragraph()
    if footnote:
        sec.add(footnote)
    bimodal = configs[configs["bimodal"].astype(str) != ""] if "bimodal" in configs else configs.iloc[:0]
    if bimodal.empty:
        sec.add(
            Paragraph(
                f"No configuration has bimodal repeats (max/min over "
                f"{report_stats.BIMODAL_FACTOR:g}x in any timing or phase)."
            )
        )
        return
    sec.add(
        Table(
            [
                *SCENE_HEADER[:6],
                "rotation",
                "repeats",
                "stopped by",
                "bimodal timings (max/min)",
            ],
            [
                [
                    *scene_cells(r)[:6],
                    fmt_rotation(r),
                    int(r["repeats_measured"]),
                    r.get("stop_reason"),
                    r["bimodal"],
                ]
                for _, r in bimodal.iterrows()
            ],
            f"Configurations whose repeats are bimodal: a timing's max/min over the repeats exceeds "
            f"{report_stats.BIMODAL_FACTOR:g}x, so its median is not a stable number (a stall, a background "
            "job, a cold cache)",
        )
    )
