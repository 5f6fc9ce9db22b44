"""Figure 3 (the LBVH's phase times per size) and Figure 4 (construction vs rendering share of the frame)."""

from __future__ import annotations

from harness.report import figures as report_figures
from harness.report.columns import LBVH_PHASES
from harness.report.document import Figure, Paragraph, Section, Table
from harness.report.formatting import cells, fmt
from harness.report.sections.registry import ReportContext, section
from harness.report.summaries import lbvh_sparse

# CPU passes fused into another report their time in the phase that runs them (docs/ARCHITECTURE.md): morton
# inside sort; with the bottom-up refit, refit and an unshaped tree's world boxes inside split.
CPU_FUSED_INTO = {"morton": "sort", "refit": "split", "world": "split"}
LBVH_KEY = ("dataset", "dims", "backend", "mode")  # what names a row of figures 3 and 4 (sparse preset, LBVH)
FUSED_MAX_MS = 0.001  # a fusable CPU phase under 1 µs did not run on its own (no CPU pass is that short)


def phase_cell(row, phase: str) -> str:
    """A phase's median ms, or 'in split' (say) where the CPU ran it inside another phase and it reads about 0."""
    value = row[f"phase_{phase}_ms"]
    host = CPU_FUSED_INTO.get(phase)
    if row["backend"] == "cpu" and host and value == value and value < FUSED_MAX_MS:
        return f"in {host}"
    return fmt(value)


def _lbvh_rows(sec: Section, ctx: ReportContext, why_nothing: str):
    """The LBVH rows of the sparse preset that figures 3 and 4 draw, or None (and a note saying so) if there are none."""
    lbvh = lbvh_sparse(ctx.scenes)
    if lbvh.empty:
        sec.add(Paragraph(f"No LBVH rows with the sparse transfer function: {why_nothing}.", note=True))
        return None
    return lbvh


@section("Figure 3: LBVH phases per size", "figure3")
def figure3_section(sec: Section, ctx: ReportContext) -> None:
    """Figure 3: per-phase LBVH times per size, and the numbers."""
    lbvh = _lbvh_rows(sec, ctx, "nothing to break down")
    if lbvh is None:
        return
    phases = [p for p in LBVH_PHASES if f"phase_{p}_ms" in lbvh]
    path = report_figures.plot_phase_breakdown(lbvh, phases, ctx.figure_path("figure3_phases.png"))
    ctx.figures.append(path)
    sec.add(
        Figure(
            ctx.relative(path),
            "LBVH phase times per volume size (sparse preset; median over "
            "repeats, mean over views); error bars on the total: half the IQR of the build time over all repeats of all views",
        )
    )
    body = [
        [*cells(r, LBVH_KEY), *[phase_cell(r, p) for p in phases], fmt(r["build_ms"])]
        for _, r in lbvh.sort_values(["dataset", "size", "backend", "mode"]).iterrows()
    ]
    fused = ", ".join(f"{p} in {h}" for p, h in CPU_FUSED_INTO.items())
    sec.add(
        Table(
            [*LBVH_KEY, *phases, "total"],
            body,
            "Phase medians (ms). 'in sort', 'in split': on the cpu backend that pass runs fused into the named "
            f"phase ({fused}), whose time includes it; its own timer reads about 0.",
        )
    )


@section("Figure 4: construction vs rendering", "figure4")
def figure4_section(sec: Section, ctx: ReportContext) -> None:
    """Figure 4: construction vs rendering share of the LBVH frame per size."""
    lbvh = _lbvh_rows(sec, ctx, "no frame to split")
    if lbvh is None:
        return
    path = report_figures.plot_build_render_share(lbvh, ctx.figure_path("figure4_share.png"))
    ctx.figures.append(path)
    sec.add(Figure(ctx.relative(path), "Share of construction and rendering in the LBVH frame time"))
    body = [
        [*cells(r, LBVH_KEY), fmt(r["build_ms"]), fmt(r["render_ms"]), f"{100 * r['build_ms'] / r['frame_ms']:.1f}%"]
        for _, r in lbvh.sort_values(["dataset", "size", "backend", "mode"]).iterrows()
    ]
    sec.add(Table([*LBVH_KEY, "construction ms", "render ms", "construction share"], body))
