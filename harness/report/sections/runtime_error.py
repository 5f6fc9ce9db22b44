"""Run time against error: this run's error points against the float64 reference (table and figure), and the
accuracy study's sweep, which is not measured by the run and says which commit it comes from."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from harness.accuracy.error_sweep import pareto_front, pareto_rows, read_rows
from harness.report.accuracy_figures import plot_runtime_vs_error
from harness.report.columns import SCENE_COLUMNS
from harness.report.document import Figure, Paragraph, Section, Table
from harness.report.formatting import (
    NOT_MEASURED,
    SCENE_HEADER,
    builder_mode,
    fmt,
    fmt_param,
    fmt_rotation,
    row_key,
    scene_cells,
)
from harness.report.preset_notes import preset_paragraph
from harness.report.provenance import age_against_run, origin_of
from harness.report.sections.registry import ReportContext, section

REGENERATE_STUDY = "python -m benchmarks.error_sweep"  # writes the sweep, the stability table and meta.json


def accuracy_rows(points: pd.DataFrame) -> list[dict]:
    """This run's error points as rows of harness.accuracy.error_sweep (its figure's input), Pareto front marked."""
    rows = [
        {
            "dataset": f"{r['dataset']} {r['dims']} {r['tf']}",
            "camera": f"{r['camera']} {fmt_rotation(r)} {r['backend']}",
            "builder": builder_mode(r),
            "mode": r["mode"],
            "step": float(r["step"]),
            "ert": float(r["ert"]) if r["ert"] else None,
            "brick_size": int(r["brick_size"]),
            "frame_ms": float(r["frame_ms"]),
            "rmse": float(r["ref_rmse"]),
            "max_abs": float(r["ref_max_abs"]),
            "psnr": float(r["ref_psnr"]),
            "frac_off": float(r["ref_frac_off"]),
            "pareto": False,
        }
        for _, r in points.iterrows()
    ]
    return pareto_front(rows)


def _points_table(points: pd.DataFrame, scenes: pd.DataFrame) -> Table:
    """This run's error points, one row per configuration with a reference error."""
    all_views = {row_key(r, SCENE_COLUMNS): r for _, r in scenes.iterrows()}
    body = []
    for _, r in points.iterrows():
        scene = all_views.get(row_key(r, SCENE_COLUMNS))
        body.append(
            [
                *scene_cells(r),
                fmt_rotation(r),
                fmt(r["frame_ms"]),
                fmt(scene["frame_ms"]) if scene is not None else NOT_MEASURED,
                int(scene["views"]) if scene is not None else NOT_MEASURED,
                fmt(r["ref_rmse"]),
                fmt(r["ref_max_abs"]),
                fmt(r["ref_psnr"]),
                f"{100 * r['ref_frac_off']:.2f}%",
                fmt(r["ref_pixels"]),
                fmt_param(r["ref_step"]),
            ]
        )
    return Table(
        [
            *SCENE_HEADER,
            "rotation",
            "frame ms, this view",
            "frame ms, all views (as Table 1)",
            "views",
            "RMSE",
            "max abs",
            "PSNR dB",
            "pixels > 1/255",
            "pixels sampled",
            "reference step",
        ],
        body,
        "This run: error against the float64 reference renderer (harness.accuracy.reference_renderer) on a fixed "
        "sample of visible pixels of the view named in 'rotation' (the first view(s) of each scene). "
        "'frame ms, this view' is that view's median and is what the figure below draws; 'all views' "
        "is the mean over the scene's views that Table 1 and the builder comparison show.",
    )


def _this_run_figure(sec: Section, ctx: ReportContext, points: pd.DataFrame) -> None:
    """The run-time-vs-error figure drawn from this run's points (every preset but dense)."""
    points = points[points["tf"] != "dense"] if not points.empty else points
    if points.empty:
        sec.add(Paragraph("No error points outside the dense preset in this run to draw the figure from.", note=True))
        return
    path = ctx.figure_path("runtime_vs_error.png")
    presets = ", ".join(sorted(set(points["tf"])))
    try:
        plot_runtime_vs_error(
            accuracy_rows(points),
            path,
            title=f"This run ({presets} presets): frame time against error to the float64 reference",
        )
    except Exception as err:  # the figure belongs to another module: report its failure, do not hide it
        sec.add(Paragraph(f"The run-time-against-error figure failed: {type(err).__name__}: {err}", note=True))
        return
    ctx.figures.append(path)
    sec.add(
        Figure(
            ctx.relative(path),
            f"This run's points ({presets} presets, one panel per scene and view): frame time against RMSE to the "
            "float64 reference; black staircase: the Pareto front per panel, its points labelled by step and "
            "brick size",
        )
    )


def _sweep(sec: Section, ctx: ReportContext) -> None:
    """The accuracy study's sweep (rows of harness.accuracy.error_sweep.write_rows, JSON): where it comes from,
    the builders it lacks, its figure and Pareto front."""
    sweep_path = ctx.accuracy_sweep
    if sweep_path is None:
        sec.add(
            Paragraph(
                "No accuracy-sweep results were given (the full step x early termination x brick size x "
                "mode sweep of harness.accuracy.error_sweep, JSON from write_rows): set accuracy_sweep in the "
                "suite's [report] table or pass --accuracy-sweep to bvhbench report.",
                note=True,
            )
        )
        return
    sweep_path = Path(sweep_path)
    if not sweep_path.is_file():
        sec.add(
            Paragraph(f"The accuracy-sweep file {sweep_path} does not exist, so the sweep is not shown.", note=True)
        )
        return
    try:
        rows = read_rows(sweep_path)
        path = ctx.figure_path("accuracy_sweep.png")
        plot_runtime_vs_error(rows, path)
    except Exception as err:  # another module's data and figure: say what failed
        sec.add(
            Paragraph(f"The accuracy sweep {sweep_path} could not be drawn: {type(err).__name__}: {err}", note=True)
        )
        return
    ctx.figures.append(path)
    age = age_against_run(sweep_path, ctx.run_commit, REGENERATE_STUDY)
    sec.add(Paragraph(f"The accuracy study ({sweep_path}, {len(rows)} points): {origin_of(sweep_path)} {age}"))
    swept = {str(r["builder"]).split("/")[0] for r in rows}
    missing = sorted(set(ctx.scenes["builder"]) - swept) if not ctx.scenes.empty else []
    if missing:
        sec.add(
            Paragraph(
                f"Builders of this run that the sweep does not cover: {', '.join(missing)}. "
                f"Regenerate it with `{REGENERATE_STUDY}` to include them.",
                note=True,
            )
        )
    sec.add(
        Figure(
            ctx.relative(path),
            f"Accuracy sweep ({sweep_path.name}, {len(rows)} points, not measured by this run: see above): "
            "frame time against RMSE to the float64 reference, Pareto front per dataset and camera",
        )
    )
    front = pareto_rows(rows)
    sec.add(
        Table(
            ["dataset", "camera", "builder", "mode", "brick size", "step", "ert", "frame ms", "RMSE", "PSNR dB"],
            [
                [
                    r["dataset"],
                    r["camera"],
                    r["builder"],
                    r.get("mode") or "-",
                    fmt(r.get("brick_size")),
                    fmt_param(r["step"]),
                    fmt_param(r["ert"]),
                    fmt(r["frame_ms"]),
                    fmt(r["rmse"]),
                    fmt(r.get("psnr")),
                ]
                for r in front
            ],
            "Pareto-optimal points of the accuracy sweep",
        )
    )


@section("Run time against error", "runtime-error")
def runtime_error_section(sec: Section, ctx: ReportContext) -> None:
    """Frame time against error to the float64 reference: this run's points and the accuracy sweep's figure."""
    configs = ctx.configs
    has_points = not configs.empty and "ref_rmse" in configs and configs["ref_rmse"].notna().any()
    points = configs[configs["ref_rmse"].notna()] if has_points else pd.DataFrame()
    if has_points:
        points = points.sort_values(["dataset", "size", "tf", "builder", "mode", "step"])
        sec.add(_points_table(points, ctx.scenes))
        presets = preset_paragraph(points["tf"])
        if presets:
            sec.add(Paragraph(presets))
        _this_run_figure(sec, ctx, points)
    else:
        notes = sorted(set(configs["ref_note"].dropna())) if "ref_note" in configs else []
        reason = (
            "; ".join(notes)
            if notes
            else "the suite has no [accuracy] table (no error against the float64 reference was measured)"
        )
        sec.add(Paragraph(f"No error-against-reference points in these results: {reason}.", note=True))
    _sweep(sec, ctx)
