"""The report writer: from result rows to ``index.html`` and ``report.md`` with PNG figures.

Sections: run summary, the paper's Table 1, Figure 3 (phase breakdown per size), Figure 4
(construction vs rendering share), builder comparison, image equality with difference images,
run time against error, the accuracy study's stability table, a gallery of renders, the 3-D view of bricks and BVH leaves, and the
machine and commit the rows came from. Every section is always present; one whose inputs are
missing says which and why. Timings are the median over a configuration's repeats, then the
mean over its views (rotations), as the paper averages over its rotation sweep; their error
bars are half the IQR of all repeats of all views pooled, so they include the spread between
views. The timing-statistics section gives median, IQR, min and repeat count per scene and
flags configurations stopped on a cap or with bimodal repeats (harness.report.stats).
"""

from __future__ import annotations

import json
import math
import shutil
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from engine import PHASES
from harness.report import figures as report_figures
from harness.report import stats as report_stats
from harness.report.document import Document, Figure, ImageGrid, Paragraph, Section, Table, to_markdown
from harness.report.html_page import to_html
from harness.run.results_store import STATUS_OK, latest_rows, read_results
from harness.run.vtk_row import IMAGE_CHECK_PSNR

LBVH_PHASES = tuple(PHASES)  # the engine's phase list, in pipeline order
TIMING_COLUMNS = ("build_ms", "render_ms", "enumerate_ms", "frame_ms")
SCENE_COLUMNS = (
    "dataset",
    "size",
    "dims",
    "dtype",
    "seed",
    "tf",
    "builder",
    "builder_name",
    "builder_options",
    "backend",
    "mode",
    "brick_size",
    "step",
    "ert",
    "image_w",
    "image_h",
    "camera",
)
VIEW_SET_COLUMNS = (
    "dataset",
    "size",
    "dtype",
    "seed",
    "backend",
    "brick_size",
    "step",
    "ert",
    "image_w",
    "image_h",
    "camera",
)
MACHINE_COLUMNS = (
    "hostname",
    "cpu",
    "cpu_count",
    "engine_threads",
    "gpu",
    "gpu_driver",
    "backends",
    "os",
    "python",
    "gpu_device",
    "cpu_workers_on_host",
)  # the last two: cluster rows only (harness.run.cluster)
SECTIONS = (
    ("Headline", "headline"),
    ("Run", "run"),
    ("Table 1: LBVH and cell-grid construction and frame times", "table1"),
    ("Figure 3: LBVH phases per size", "figure3"),
    ("Figure 4: construction vs rendering", "figure4"),
    ("Builder comparison", "builders"),
    ("Timing statistics", "timing"),
    ("Image equality", "equality"),
    ("Run time against error", "runtime-error"),
    ("Numerical stability", "stability"),
    ("Gallery", "gallery"),
    ("3-D view of bricks and BVH leaves", "leaves"),
    ("Machine and commit", "machine"),
)
NOT_MEASURED = "n/m"
MAX_LEAF_VIEWS = 4
FIGURES_DIR = "figures"
SPREAD_LEGEND = (
    "'a ± b': a is the mean over views of the per-view medians, b half the IQR of all repeats of all "
    "views pooled (so it includes the spread between views). Flags: 'cap k/v', k of v views stopped on "
    "the time cap or the repeat limit rather than on the spread rule; 'bimodal', a timing's max/min "
    f"over one configuration's repeats exceeds {report_stats.BIMODAL_FACTOR:g}x (see Timing "
    "statistics)."
)


@dataclass
class ReportPaths:
    """The files a report wrote."""

    html: Path
    markdown: Path
    figures: list


def fmt(value, digits: int = 3) -> str:
    """A number with `digits` significant digits ('n/m' for missing, 'inf' kept)."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return NOT_MEASURED
    if isinstance(value, (bool, np.bool_)):
        return "yes" if value else "no"
    if isinstance(value, (int, np.integer)):
        return f"{int(value):,}"
    value = float(value)
    if math.isinf(value):
        return "inf"
    if value.is_integer() and abs(value) < 1e15:
        return f"{int(value):,}"
    magnitude = int(math.floor(math.log10(abs(value))))
    decimals = max(0, digits - 1 - magnitude)
    return f"{value:,.{decimals}f}"


def fmt_param(value) -> str:
    """A suite parameter (step, early-termination opacity) as written in the suite; 0 or missing is 'off'."""
    if value is None or (isinstance(value, float) and math.isnan(value)) or value == 0:
        return "off"
    return f"{float(value):g}"


def fmt_iqr(median, iqr) -> str:
    """'median ± IQR/2' for a timing."""
    if median is None or (isinstance(median, float) and math.isnan(median)):
        return NOT_MEASURED
    return f"{fmt(median)} ± {fmt(iqr / 2, 2)}" if iqr and not math.isnan(iqr) else fmt(median)


def _bool_series(series: pd.Series) -> pd.Series:
    """A column of booleans that may have been stored as objects."""
    return series.map(lambda v: bool(v) if v is not None and not (isinstance(v, float) and math.isnan(v)) else False)


def config_summary(rows: pd.DataFrame) -> pd.DataFrame:
    """One row per configuration (successful rows only): median and IQR of the timings, median phases,
    repeat count, equality over repeats, and the configuration's first non-null value of every other column."""
    ok = rows[rows["status"] == STATUS_OK].copy()
    if ok.empty:
        return pd.DataFrame()
    ok["image_equal"] = _bool_series(ok["image_equal"])
    phases = [c for c in ok.columns if c.startswith("phase_") and c.endswith("_ms")]
    timing = [c for c in TIMING_COLUMNS if c in ok] + phases
    for col in timing:
        ok[col] = pd.to_numeric(ok[col], errors="coerce")
    grouped = ok.groupby("config_key", sort=False)
    out = grouped.first()
    out[timing] = grouped[timing].median()
    report_stats.add_repeat_stats(out, grouped, [c for c in TIMING_COLUMNS if c in ok])
    out["bimodal"] = grouped.apply(lambda g: report_stats.bimodal_timings(g, timing), include_groups=False)
    out["repeats_measured"] = grouped.size()
    out["repeats_equal"] = grouped["image_equal"].sum()
    out["max_abs_diff"] = pd.to_numeric(grouped["max_abs_diff"].max(), errors="coerce")
    out["differing_pixels"] = pd.to_numeric(grouped["differing_pixels"].max(), errors="coerce")
    return out.reset_index()


def scene_summary(configs: pd.DataFrame, ok_rows: pd.DataFrame | None = None) -> pd.DataFrame:
    """One row per scene (configuration without its rotation): timings averaged over views (the mean of the
    per-view medians), view counts, equality counts, and the scene's first non-null value of every other column.

    With ok_rows (the successful repeats), a timing's IQR, min and repeat count are those of all repeats of all
    views pooled, so its error bar includes the spread between views; without, the views' IQRs are averaged.
    Also the lowest and highest per-view median, the views stopped on a cap and the bimodal flags."""
    if configs.empty:
        return pd.DataFrame()
    numeric = [
        c
        for c in configs.columns
        if c.startswith("phase_")
        or c in TIMING_COLUMNS
        or c in tuple(f"{t}_iqr" for t in TIMING_COLUMNS)
        or c in ("samples", "rays_hit", "fetches", "box_tests", "leaves_visited", "skips", "rays_in_volume")
    ]
    frame = configs.copy()
    for col in numeric:
        frame[col] = pd.to_numeric(frame[col], errors="coerce")
    frame["all_equal"] = frame["repeats_equal"] == frame["repeats_measured"]
    grouped = frame.groupby(list(SCENE_COLUMNS), sort=False, dropna=False)
    out = grouped.first()
    out[numeric] = grouped[numeric].mean()
    out["views"] = grouped.size()
    out["views_equal"] = grouped["all_equal"].sum()
    out["repeats_measured"] = grouped["repeats_measured"].sum()
    out["repeats_equal"] = grouped["repeats_equal"].sum()
    out["max_abs_diff"] = grouped["max_abs_diff"].max()
    out["differing_pixels"] = grouped["differing_pixels"].max()
    out["capped_views"] = (
        grouped["stop_reason"].agg(lambda v: sum(report_stats.capped(x) for x in v)) if "stop_reason" in frame else 0
    )
    out["bimodal"] = (
        grouped["bimodal"].agg(lambda v: "; ".join(dict.fromkeys(x for x in v if x))) if "bimodal" in frame else ""
    )
    timings = [c for c in TIMING_COLUMNS if c in frame]
    out = out.join(report_stats.view_median_range(frame, list(SCENE_COLUMNS), timings))
    if ok_rows is not None and not ok_rows.empty:
        pooled = report_stats.pooled_scene_spread(ok_rows, list(SCENE_COLUMNS), timings)
        out = out.drop(columns=[c for c in pooled.columns if c in out]).join(pooled)
    return out.reset_index()


def primary_scenes(scenes: pd.DataFrame) -> pd.DataFrame:
    """Scenes at each volume's primary sampling setting: the (step, ert, brick size, image, camera) with the
    most configurations; other settings (step or early-termination sweeps) belong to the run-time-vs-error
    section and would otherwise repeat rows in the tables and figures."""
    if scenes.empty:
        return scenes
    setting = ["step", "ert", "brick_size", "image_w", "image_h", "camera"]
    volume = ["dataset", "size", "dtype", "seed", "backend"]
    counts = scenes.groupby(volume + setting, dropna=False)["views"].sum().reset_index()
    counts = counts.sort_values("views", ascending=False, kind="stable").drop_duplicates(volume)
    return scenes.merge(counts[volume + setting], on=volume + setting, how="inner")


def _setting_caption(scenes: pd.DataFrame) -> str:
    """'step 0.5 voxel, early termination at 0.99' for the settings present in scenes."""
    pairs = sorted({(float(s), float(e)) for s, e in zip(scenes["step"], scenes["ert"])})
    return "; ".join(f"step {s:g} voxel, early termination {'off' if not e else f'at opacity {e:g}'}" for s, e in pairs)


def _key(row, columns) -> tuple:
    """Tuple of a row's values in columns."""
    return tuple(row[c] for c in columns)


def _image(row) -> str:
    """'WxH camera' of a row."""
    return f"{int(row['image_w'])}x{int(row['image_h'])} {row['camera']}"


def _builder_mode(r) -> str:
    """'builder/mode' of a row ('naive' alone)."""
    return r["builder"] if r["mode"] == "-" else f"{r['builder']}/{r['mode']}"


def headline_winners(scenes: pd.DataFrame) -> list[dict]:
    """Per volume and backend (sparse preset, primary setting): the accelerated builder/mode with the lowest frame
    time among those whose images equal naive marching (paper mode is not exact and cannot win), its frame ms
    and half-IQR, naive's and the runner-up's frame ms, and whether the runner-up is within the spread (the two
    error bars overlap)."""
    if scenes.empty:
        return []
    view = primary_scenes(scenes)
    view = view[view["tf"] == "sparse"]
    out = []
    for (dataset, size, dims, backend), sub in view.groupby(["dataset", "size", "dims", "backend"], sort=True):
        naive = sub[sub["builder_name"] == "naive"]
        exact = sub["repeats_equal"] == sub["repeats_measured"] if "repeats_equal" in sub else True
        accel = sub[(sub["builder_name"] != "naive") & sub["frame_ms"].notna() & (sub["mode"] != "paper") & exact]
        accel = accel.sort_values("frame_ms", kind="stable")
        if accel.empty:
            continue
        best = accel.iloc[0]
        half = lambda r: (r.get("frame_ms_iqr") or 0.0) / 2  # noqa: E731
        row = {
            "dataset": dataset,
            "size": size,
            "dims": dims,
            "backend": backend,
            "winner": _builder_mode(best),
            "frame_ms": float(best["frame_ms"]),
            "naive_ms": float(naive["frame_ms"].iloc[0]) if len(naive) else None,
            "runner_up": None,
            "runner_up_ms": None,
            "tie": False,
        }
        if len(accel) > 1:
            second = accel.iloc[1]
            row.update(
                runner_up=_builder_mode(second),
                runner_up_ms=float(second["frame_ms"]),
                tie=bool(best["frame_ms"] + half(best) >= second["frame_ms"] - half(second)),
            )
        out.append(row)
    return sorted(out, key=lambda r: (r["dataset"], float(r["size"]), r["backend"]))


def bitwise_checked(frame: pd.DataFrame) -> pd.DataFrame:
    """Rows whose images are compared with naive bit for bit: all but the external reference rows (vtk-fixed-point),
    whose images are compared by PSNR (harness.run.vtk_row) and so are never equality failures."""
    if frame.empty or "image_check" not in frame:
        return frame
    return frame[frame["image_check"] != IMAGE_CHECK_PSNR]


def equality_line(configs: pd.DataFrame) -> str:
    """One sentence: how many range/vote images (configuration x view) equal naive bit for bit, and how many
    paper-mode configurations differ and by how many pixels at most."""
    configs = bitwise_checked(configs)
    if configs.empty:
        return "No accelerated images in these results."
    accel = configs[configs["builder_name"] != "naive"]
    if accel.empty:
        return "No accelerated images in these results."
    equal = accel["repeats_equal"] == accel["repeats_measured"]
    exact = accel["mode"].isin(["range", "vote"])
    n_exact, n_exact_equal = int(exact.sum()), int((exact & equal).sum())
    builders = sorted(set(accel.loc[exact, "builder"]))
    if n_exact and n_exact_equal == n_exact:
        text = (
            f"All {n_exact} range/vote configurations (every view) of {', '.join(builders)} give images "
            "bit-identical to naive marching"
        )
    elif n_exact:
        text = (
            f"{n_exact - n_exact_equal} of {n_exact} range/vote configurations DIFFER from naive marching "
            "(they must not: see Image equality)"
        )
    else:
        text = "No range/vote configurations in these results"
    paper = accel[accel["mode"] == "paper"]
    if len(paper):
        differ = paper[paper["repeats_equal"] < paper["repeats_measured"]]
        if len(differ):
            text += (
                f"; {len(differ)} of {len(paper)} paper-mode configurations differ "
                f"({fmt(differ['differing_pixels'].max())} px at most, max abs "
                f"{fmt(differ['max_abs_diff'].max())})"
            )
        else:
            text += f"; all {len(paper)} paper-mode configurations are bit-identical too"
    return text + "."


def _times(ms: float, reference_ms: float) -> str:
    """'2.1x faster than' or '1.09x slower than' for a time against a reference time."""
    if ms <= reference_ms:
        return f"{fmt(reference_ms / ms)}x faster than"
    return f"{fmt(ms / reference_ms)}x slower than"


def _headline_section(sec: Section, scenes: pd.DataFrame, configs: pd.DataFrame) -> None:
    """Per dataset: who wins the frame and by how much against naive and the runner-up; then the equality line."""
    winners = headline_winners(scenes)
    if not winners:
        sec.add(Paragraph("No accelerated configuration under the sparse preset: no frame to win.", note=True))
    for w in winners:
        versus = [
            f"{_times(w['frame_ms'], w['naive_ms'])} naive ({fmt(w['naive_ms'])} ms)"
            if w["naive_ms"]
            else "naive not measured"
        ]
        if w["runner_up"]:
            margin = w["runner_up_ms"] / w["frame_ms"]
            versus.append(
                f"{fmt(margin)}x ahead of the runner-up {w['runner_up']} ({fmt(w['runner_up_ms'])} ms"
                + (", within the spread: a tie)" if w["tie"] else ")")
            )
        sec.add(
            Paragraph(
                f"{w['dataset']} {w['dims']} ({w['backend']}): {w['winner']} wins the frame at "
                f"{fmt(w['frame_ms'])} ms, " + " and ".join(versus) + "."
            )
        )
    sec.add(Paragraph(equality_line(configs)))
    sec.add(
        Paragraph(
            "Frame = build + render, sparse preset, each volume's main sampling setting, mean over views "
            "(Table 1 and the builder comparison have the details; Timing statistics the spread)."
        )
    )


def _run_section(sec: Section, rows: pd.DataFrame, latest: pd.DataFrame, configs: pd.DataFrame) -> None:
    """Suites, runs, counts, timing policy, and failed configurations."""
    runs = (
        rows.groupby("run_id")
        .agg(
            suite=("suite", "first"),
            first=("measured_at", "min"),
            last=("measured_at", "max"),
            rows=("config_key", "size"),
        )
        .reset_index()
    )
    ok = latest[latest["status"] == STATUS_OK]
    failed = latest[latest["status"] != STATUS_OK].drop_duplicates("config_key")
    sec.add(
        Paragraph(
            f"{configs.shape[0]} configurations measured ({len(ok)} timed repeats), {len(failed)} failed, "
            f"from {len(runs)} run(s) of suite(s) {', '.join(sorted(rows['suite'].astype(str).unique()))}. "
            "Each configuration's latest run is used. A frame is one build of the accelerator plus one "
            "render; timings are medians over repeats, averaged over views."
        )
    )
    sec.add(
        Table(
            ["run", "suite", "first row", "last row", "rows"],
            [[r.run_id, r.suite, r.first, r.last, r.rows] for r in runs.itertuples()],
            "Runs in the store",
        )
    )
    if "timing_policy" in rows:
        policies = sorted(set(rows["timing_policy"].dropna().astype(str)))
        for policy in policies:
            p = json.loads(policy)
            sec.add(
                Paragraph(
                    f"Timing method: {p['warmup']} warm-up frame(s), then repeats until IQR/median of {p['key']} is under "
                    f"{100 * p['target_spread']:g} % (at least {p['min_repeats']}, at most {p['max_repeats']} repeats, "
                    f"or until {p['time_cap_s']:g} s per configuration). Generation and upload are outside every "
                    "frame; GPU phases and renders are timed with device events by the engine."
                )
            )
    if not configs.empty and "stop_reason" in configs:
        reasons = configs["stop_reason"].value_counts()
        sec.add(Paragraph("Repeats stopped by: " + ", ".join(f"{k} ({v})" for k, v in reasons.items()) + "."))
    shared = shared_cpu_rows(latest)
    if len(shared):
        hosts = shared.groupby("hostname")["cpu_workers_on_host"].max()
        sec.add(
            Paragraph(
                f"Shared CPU: {shared['config_key'].nunique()} cpu-backend configurations were timed while several "
                "cluster workers of their host could time cpu configurations at once ("
                + ", ".join(f"{h}: {int(n)} workers" for h, n in hosts.items())
                + "; `bvhbench run --cluster` with --cpu-workers-per-host above 1). Their timings disturb each other; "
                "the rows carry cpu_workers_on_host."
            )
        )
    if len(failed):
        sec.add(
            Table(
                ["dataset", "size", "tf", "builder", "mode", "backend", "rotation", "error"],
                [
                    [
                        r["dataset"],
                        r["size"],
                        r["tf"],
                        r["builder"],
                        r["mode"],
                        r["backend"],
                        f"({r['rot_x']:g}, {r['rot_y']:g}, {r['rot_z']:g})",
                        r["error"],
                    ]
                    for _, r in failed.iterrows()
                ],
                "Failed configurations (no timings; the reason is recorded)",
            )
        )


def shared_cpu_rows(rows: pd.DataFrame) -> pd.DataFrame:
    """Rows of cpu-backend configurations timed while more than one cluster worker of their host held CPU."""
    if rows.empty or "cpu_workers_on_host" not in rows:
        return rows.iloc[0:0]
    workers = pd.to_numeric(rows["cpu_workers_on_host"], errors="coerce")
    return rows[(rows["backend"] == "cpu") & (workers > 1)]


def _grid_rows(scenes: pd.DataFrame) -> pd.Series:
    """Rows of the cell-grid builders (grid-dda, grid-distance and their labelled variants)."""
    return scenes["builder_name"].astype(str).str.startswith("grid-")


def _table1_order(scenes: pd.DataFrame) -> pd.DataFrame:
    """Table 1's rows in reading order: per dataset, size and backend, the LBVH's modes, then the grids."""
    return scenes.assign(_v=scenes["size"].astype(float), _g=_grid_rows(scenes)).sort_values(
        ["dataset", "_v", "backend", "_g", "builder", "mode"], kind="stable"
    )


def _frame_vs_fastest(rows: pd.DataFrame) -> dict:
    """Per Table 1 row (by index): its frame against the fastest exact (range/vote) row of its dataset, size and
    backend: 'fastest', or 'x1.42' (1.42 times that frame; paper mode is not exact and is compared, not ranked)."""
    out = {}
    for _, sub in rows.groupby(["dataset", "dims", "backend"], sort=False):
        exact = sub[sub["mode"].isin(["range", "vote"]) & sub["frame_ms"].notna()]
        best = exact["frame_ms"].min() if len(exact) else float("nan")
        for idx, r in sub.iterrows():
            if math.isnan(best) or not r["frame_ms"] > 0:
                out[idx] = NOT_MEASURED
            elif r["mode"] in ("range", "vote") and r["frame_ms"] == best:
                out[idx] = "fastest"
            else:
                out[idx] = f"x{fmt(r['frame_ms'] / best)}"
    return out


def _per_ray_cell(r) -> str:
    """'fetches / leaves / samples' per ray entering the volume, n/m where not recorded."""
    per = _per_ray(r)
    return " / ".join(
        NOT_MEASURED if math.isnan(per[k]) else fmt(per[k]) for k in ("fetches", "leaves_visited", "samples")
    )


def _table1_section(sec: Section, scenes: pd.DataFrame) -> None:
    """The paper's Table 1 (LBVH construction, total frame, naive and no-empty-space times), with the cell grids
    beside the LBVH: their rebuild, render and frame, and which structure wins the frame and by how much."""
    if scenes.empty or not (scenes["builder_name"] == "lbvh").any():
        sec.add(Paragraph("No LBVH rows in these results, so Table 1 cannot be drawn.", note=True))
        return
    scenes = primary_scenes(scenes)
    sparse = scenes["tf"] == "sparse"
    lbvh = scenes[_plain_lbvh(scenes) & sparse]
    naive = {_key(r, VIEW_SET_COLUMNS): r for _, r in scenes[(scenes["builder_name"] == "naive") & sparse].iterrows()}
    dense = {
        _key(r, VIEW_SET_COLUMNS + ("builder", "mode")): r
        for _, r in scenes[(_plain_lbvh(scenes) | _grid_rows(scenes)) & (scenes["tf"] == "dense")].iterrows()
    }
    if lbvh.empty:
        sec.add(Paragraph("No LBVH rows with the sparse transfer function in these results.", note=True))
        return
    rows = _table1_order(scenes[(_plain_lbvh(scenes) | _grid_rows(scenes)) & sparse])
    versus = _frame_vs_fastest(rows)
    body = []
    for idx, r in rows.iterrows():
        n = naive.get(_key(r, VIEW_SET_COLUMNS))
        d = dense.get(_key(r, VIEW_SET_COLUMNS + ("builder", "mode")))
        nonempty = r["bricks_nonempty"] / r["bricks_total"] if r.get("bricks_total") else float("nan")
        body.append(
            [
                r["dataset"],
                r["dims"],
                r["backend"],
                _builder_mode(r),
                int(r["views"]),
                f"{100 * nonempty:.1f}%",
                fmt_iqr(r["build_ms"], r["build_ms_iqr"]),
                fmt(r["render_ms"]),
                fmt_iqr(r["frame_ms"], r["frame_ms_iqr"]),
                versus[idx],
                fmt(n["frame_ms"]) if n is not None else NOT_MEASURED,
                fmt(d["frame_ms"]) if d is not None else NOT_MEASURED,
                f"{_speedup(n, 'render_ms', r['render_ms'])} / {_speedup(n, 'frame_ms', r['frame_ms'])}",
                _per_ray_cell(r),
                report_stats.flags(r),
            ]
        )
    images = ", ".join(dict.fromkeys(_image(r) for _, r in rows.iterrows()))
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
            "exact (range/vote) row of the same dataset, size and backend. No empty space: the same structure "
            "under the dense preset, every brick non-empty. Per ray entering the volume: node fetches (LBVH) "
            "or cell bytes read (grids); leaves entered or bricks marched; samples taken. "
            f"{SPREAD_LEGEND} {NOT_MEASURED}: not measured by the suite. Images: {images}. "
            f"{_setting_caption(lbvh)}.",
        )
    )


def _plain_lbvh(scenes: pd.DataFrame) -> pd.Series:
    """Rows of the suite's plain `lbvh` builder (the engine's default tree shape); tree-shape
    variants carry their own labels and appear in the builder comparison instead."""
    return (scenes["builder_name"] == "lbvh") & (scenes["builder"] == "lbvh")


def _lbvh_sparse(scenes: pd.DataFrame) -> pd.DataFrame:
    """LBVH scenes under the sparse preset at each volume's primary setting."""
    if scenes.empty:
        return scenes
    scenes = primary_scenes(scenes)
    return scenes[_plain_lbvh(scenes) & (scenes["tf"] == "sparse")]


def _figure3_section(sec: Section, scenes: pd.DataFrame, out_dir: Path, figures: list) -> None:
    """Figure 3: per-phase LBVH times per size, and the numbers."""
    lbvh = _lbvh_sparse(scenes)
    if lbvh.empty:
        sec.add(Paragraph("No LBVH rows with the sparse transfer function: nothing to break down.", note=True))
        return
    phases = [p for p in LBVH_PHASES if f"phase_{p}_ms" in lbvh]
    path = report_figures.plot_phase_breakdown(lbvh, phases, out_dir / FIGURES_DIR / "figure3_phases.png")
    figures.append(path)
    sec.add(
        Figure(
            str(path.relative_to(out_dir)),
            "LBVH phase times per volume size (sparse preset; median over "
            "repeats, mean over views); error bars on the total: half the IQR of the build time over all repeats of all views",
        )
    )
    body = [
        [
            r["dataset"],
            r["dims"],
            r["backend"],
            r["mode"],
            *[fmt(r[f"phase_{p}_ms"]) for p in phases],
            fmt(r["build_ms"]),
        ]
        for _, r in lbvh.sort_values(["dataset", "size", "backend", "mode"]).iterrows()
    ]
    sec.add(Table(["dataset", "dims", "backend", "mode", *phases, "total"], body, "Phase medians (ms)"))


def _figure4_section(sec: Section, scenes: pd.DataFrame, out_dir: Path, figures: list) -> None:
    """Figure 4: construction vs rendering share of the LBVH frame per size."""
    lbvh = _lbvh_sparse(scenes)
    if lbvh.empty:
        sec.add(Paragraph("No LBVH rows with the sparse transfer function: no frame to split.", note=True))
        return
    path = report_figures.plot_build_render_share(lbvh, out_dir / FIGURES_DIR / "figure4_share.png")
    figures.append(path)
    sec.add(Figure(str(path.relative_to(out_dir)), "Share of construction and rendering in the LBVH frame time"))
    body = [
        [
            r["dataset"],
            r["dims"],
            r["backend"],
            r["mode"],
            fmt(r["build_ms"]),
            fmt(r["render_ms"]),
            f"{100 * r['build_ms'] / r['frame_ms']:.1f}%",
        ]
        for _, r in lbvh.sort_values(["dataset", "size", "backend", "mode"]).iterrows()
    ]
    sec.add(Table(["dataset", "dims", "backend", "mode", "construction ms", "render ms", "construction share"], body))


def _render_with_enumeration(r) -> float:
    """A scene's render ms, plus Embree's per-ray brick enumeration where it has one."""
    return r["render_ms"] + (r["enumerate_ms"] if not math.isnan(r["enumerate_ms"]) else 0.0)


def _speedup(naive, column: str, value: float) -> str:
    """naive[column] / value formatted, or n/m without a naive scene or a positive value."""
    return fmt(naive[column] / value) if naive is not None and value > 0 else NOT_MEASURED


# The builder comparison's two tables, as (header, cell(scene row, naive scene row or None) -> text) columns:
# construction and tree quality, then rendering and the frame. A result column the runner starts recording
# (traversal counters per hit ray, say) is shown by adding one entry to the table it belongs to.
IDENTITY_COLUMNS = (
    ("builder", lambda r, n: r["builder"]),
    ("mode", lambda r, n: r["mode"]),
)
BUILD_COLUMNS = IDENTITY_COLUMNS + (
    ("build ms", lambda r, n: fmt_iqr(r["build_ms"], r["build_ms_iqr"])),
    ("classify ms", lambda r, n: fmt(r.get("phase_classify_ms"))),
    ("non-empty bricks", lambda r, n: fmt(r.get("bricks_nonempty"))),
    ("nodes", lambda r, n: fmt(r.get("nodes"))),
    ("leaves", lambda r, n: fmt(r.get("leaves"))),
    ("max depth", lambda r, n: fmt(r.get("max_depth"))),
    ("SAH cost", lambda r, n: fmt(r.get("sah_cost"))),
    ("sibling overlap", lambda r, n: fmt(r.get("overlapping_fraction"), 2)),
    ("grid cap / mean empty radius", lambda r, n: _grid_radii(r)),
    ("flags", lambda r, n: report_stats.flags(r)),
)
RENDER_COLUMNS = IDENTITY_COLUMNS + (
    ("render ms", lambda r, n: fmt_iqr(_render_with_enumeration(r), r["render_ms_iqr"])),
    ("of it enumeration ms", lambda r, n: fmt(r.get("enumerate_ms"))),
    ("frame ms", lambda r, n: fmt_iqr(r["frame_ms"], r["frame_ms_iqr"])),
    ("render speed-up vs naive", lambda r, n: _speedup(n, "render_ms", _render_with_enumeration(r))),
    ("frame speed-up vs naive", lambda r, n: _speedup(n, "frame_ms", r["frame_ms"])),
    ("node fetches or cell reads / ray", lambda r, n: fmt(_per_ray(r)["fetches"])),
    ("box tests or DDA steps / ray", lambda r, n: fmt(_per_ray(r)["box_tests"])),
    ("leaves entered or bricks marched / ray", lambda r, n: fmt(_per_ray(r)["leaves_visited"])),
    ("samples / ray", lambda r, n: fmt(_per_ray(r)["samples"])),
    ("jumps over empty bricks / ray", lambda r, n: fmt(_per_ray(r)["skips"])),
    ("render path", lambda r, n: _path_label(r)),
)
BUILDER_TABLES = (("construction and tree", BUILD_COLUMNS), ("rendering and frame", RENDER_COLUMNS))


def _grid_radii(row) -> str:
    """'8 / 3.94' for a cell grid (its distance cap, the mean radius of its empty cells), n/m otherwise."""
    cap, mean = (pd.to_numeric(row.get(k), errors="coerce") for k in ("max_radius", "mean_empty_radius"))
    if cap is None or mean is None or math.isnan(cap) or math.isnan(mean):
        return NOT_MEASURED
    return f"{int(cap)} / {fmt(mean)}"


def _builders_section(sec: Section, scenes: pd.DataFrame, out_dir: Path, figures: list) -> None:
    """Build time, tree quality and render time of every builder, per volume, backend and transfer function."""
    if scenes.empty:
        sec.add(Paragraph("No successful rows: nothing to compare.", note=True))
        return
    view = primary_scenes(scenes)
    view = view[view["tf"] != "dense"] if (view["tf"] != "dense").any() else view
    path = report_figures.plot_builder_comparison(view, out_dir / FIGURES_DIR / "builders.png")
    figures.append(path)
    sec.add(
        Figure(
            str(path.relative_to(out_dir)),
            "Build and render time per builder (log scale): median over "
            "repeats, mean over views; error bars: half the IQR of all repeats of all views",
        )
    )
    naive = {_key(r, VIEW_SET_COLUMNS + ("tf",)): r for _, r in view[view["builder_name"] == "naive"].iterrows()}
    for (dataset, dims, backend, tf), sub in view.groupby(["dataset", "dims", "backend", "tf"], sort=True):
        ordered = sub.sort_values(["builder", "mode"])
        for part, columns in BUILDER_TABLES:
            body = [
                [cell(r, naive.get(_key(r, VIEW_SET_COLUMNS + ("tf",)))) for _, cell in columns]
                for _, r in ordered.iterrows()
            ]
            sec.add(
                Table(
                    [header for header, _ in columns],
                    body,
                    f"{dataset} {dims}, {tf} preset, {backend}: {part}. {_image(sub.iloc[0])}, "
                    f"{int(sub['views'].max())} view(s), {_setting_caption(sub)}.",
                )
            )
    sec.add(Paragraph(SPREAD_LEGEND))
    sec.add(
        Paragraph(
            "Build ms is the construction proper: all LBVH phases; classify + rtcBuildBVH for embree-sah "
            "(Embree's own SAH tree, imported and rendered by the engine's traversal like the others); "
            "classify + commit for embree-recast (Embree's ray-tracing scene, enumerated by recasting rays "
            "from Python: it measures that loop, not a tree); classify + "
            "the obvhs builder call (process start, file I/O and import listed apart in the rows); "
            "classify + cell bytes + distance passes for the cell grids (grid-dda, grid-distance), all "
            "PLOC phases for ploc-r<radius>. Embree's "
            "render includes its per-ray brick enumeration. Counters are per ray that enters the volume box "
            "and do not depend on the backend: node fetches (binary trees: one node record per box tested; "
            "wide trees: one record per wide node entered), ray/box tests, leaves entered, samples taken and "
            "jumps over empty bricks inside leaves that hold some (min_fill < 1, cost leaves); "
            "for the cell grids, cell bytes read, DDA steps (events and jumps) and bricks marched. "
            "Render path: the path that drew the image; 'auto' marks the engine's choice by its cost model "
            "from a probe of the image (naive marching or the tree), 'forced' a path the caller fixed."
        )
    )


PER_RAY_COUNTERS = ("fetches", "box_tests", "leaves_visited", "samples", "skips")


def _per_ray(row) -> dict:
    """Traversal counters of a scene row per ray entering the volume (NaN where not recorded)."""
    n = pd.to_numeric(row.get("rays_in_volume"), errors="coerce")
    out = {}
    for k in PER_RAY_COUNTERS:
        v = pd.to_numeric(row.get(k), errors="coerce")
        out[k] = v / n if n and not math.isnan(n) and n > 0 and not math.isnan(v) else float("nan")
    return out


def _path_label(row) -> str:
    """'bvh-wide8 (auto)': the render path of a row and how it was chosen."""
    choice = row.get("render_choice")
    if isinstance(choice, str) and choice:
        return f"{row['render_path']} ({choice})"
    return str(row["render_path"])


def _timing_section(sec: Section, scenes: pd.DataFrame, configs: pd.DataFrame) -> None:
    """Per scene: frame-time median, IQR, min and repeat count over all views, the per-view medians' range, why
    repeating stopped, and the flags; then every configuration with bimodal repeats."""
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
    body = []
    for _, r in scenes.sort_values(["dataset", "size", "tf", "backend", "builder", "mode", "step", "ert"]).iterrows():
        why = reasons.get(_key(r, SCENE_COLUMNS), "") if reasons is not None else ""
        body.append(
            [
                r["dataset"],
                r["dims"],
                r["tf"],
                r["backend"],
                r["builder"],
                r["mode"],
                fmt_param(r["step"]),
                fmt_param(r["ert"]),
                int(r["views"]),
                fmt(r.get("frame_ms_n")),
                fmt(r["frame_ms"]),
                fmt(r.get("frame_ms_iqr")),
                fmt(r.get("frame_ms_min")),
                f"{fmt(r.get('frame_ms_view_lo'))} – {fmt(r.get('frame_ms_view_hi'))}",
                why,
                report_stats.flags(r),
            ]
        )
    sec.add(
        Table(
            [
                "dataset",
                "dims",
                "tf",
                "backend",
                "builder",
                "mode",
                "step",
                "ert",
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
                "dataset",
                "dims",
                "tf",
                "backend",
                "builder",
                "mode",
                "rotation",
                "repeats",
                "stopped by",
                "bimodal timings (max/min)",
            ],
            [
                [
                    r["dataset"],
                    r["dims"],
                    r["tf"],
                    r["backend"],
                    r["builder"],
                    r["mode"],
                    f"({r['rot_x']:g},{r['rot_y']:g},{r['rot_z']:g})",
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


def _equality_section(sec: Section, scenes: pd.DataFrame, configs: pd.DataFrame, out_dir: Path) -> None:
    """Bitwise equality of every accelerated image with naive marching, and the difference images."""
    scenes, configs = bitwise_checked(scenes), bitwise_checked(configs)
    accel = scenes[scenes["builder_name"] != "naive"] if not scenes.empty else scenes
    if accel.empty:
        sec.add(Paragraph("No accelerated configurations in these results: nothing to compare with naive.", note=True))
        return
    body = [
        [
            r["dataset"],
            r["dims"],
            r["tf"],
            r["backend"],
            r["builder"],
            r["mode"],
            fmt_param(r["step"]),
            fmt_param(r["ert"]),
            f"{int(r['views_equal'])}/{int(r['views'])}",
            f"{int(r['repeats_equal'])}/{int(r['repeats_measured'])}",
            fmt(r["max_abs_diff"]),
            fmt(r["differing_pixels"]),
        ]
        for _, r in accel.sort_values(["dataset", "size", "tf", "backend", "builder", "mode", "step", "ert"]).iterrows()
    ]
    sec.add(
        Table(
            [
                "dataset",
                "dims",
                "tf",
                "backend",
                "builder",
                "mode",
                "step",
                "ert",
                "views equal",
                "repeats equal",
                "max abs diff",
                "max differing pixels",
            ],
            body,
            "Every repeat's image against the naive image of the same view, bit for bit",
        )
    )
    unequal = configs[(configs["builder_name"] != "naive") & (configs["repeats_equal"] < configs["repeats_measured"])]
    diffs = [
        (p, r)
        for p, r in ((r.get("diff_png"), r) for _, r in unequal.iterrows())
        if isinstance(p, str) and (out_dir / p).is_file()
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
                        f"rot({r['rot_x']:g},{r['rot_y']:g},{r['rot_z']:g}): {fmt(r['differing_pixels'])} px, "
                        f"max {fmt(r['max_abs_diff'])}",
                    )
                    for p, r in diffs
                ]
            )
        )


def _runtime_error_section(
    sec: Section, configs: pd.DataFrame, scenes: pd.DataFrame, out_dir: Path, figures: list, accuracy_sweep=None
) -> None:
    """Frame time against error to the float64 reference: this run's points and the accuracy sweep's figure."""
    has_points = not configs.empty and "ref_rmse" in configs and configs["ref_rmse"].notna().any()
    if has_points:
        pts = configs[configs["ref_rmse"].notna()].sort_values(["dataset", "size", "tf", "builder", "mode", "step"])
        all_views = {_key(r, SCENE_COLUMNS): r for _, r in scenes.iterrows()}
        body = []
        for _, r in pts.iterrows():
            scene = all_views.get(_key(r, SCENE_COLUMNS))
            body.append(
                [
                    r["dataset"],
                    r["dims"],
                    r["tf"],
                    r["backend"],
                    r["builder"],
                    r["mode"],
                    fmt_param(r["step"]),
                    fmt_param(r["ert"]),
                    f"({r['rot_x']:g},{r['rot_y']:g},{r['rot_z']:g})",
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
        sec.add(
            Table(
                [
                    "dataset",
                    "dims",
                    "tf",
                    "backend",
                    "builder",
                    "mode",
                    "step",
                    "ert",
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
        )
    else:
        notes = sorted(set(configs["ref_note"].dropna())) if "ref_note" in configs else []
        reason = (
            "; ".join(notes)
            if notes
            else "the suite has no [accuracy] table (no error against the float64 reference was measured)"
        )
        sec.add(Paragraph(f"No error-against-reference points in these results: {reason}.", note=True))
    _accuracy_figure(sec, configs[configs["ref_rmse"].notna()] if has_points else pd.DataFrame(), out_dir, figures)
    _accuracy_sweep(sec, accuracy_sweep, out_dir, figures)


def _accuracy_rows(points: pd.DataFrame) -> list[dict]:
    """This run's error points as rows of harness.accuracy.error_sweep (its figure's input), Pareto front marked."""
    rows = [
        {
            "dataset": f"{r['dataset']} {r['dims']} {r['tf']}",
            "camera": f"{r['camera']} ({r['rot_x']:g},{r['rot_y']:g},{r['rot_z']:g}) {r['backend']}",
            "builder": r["builder"] if r["mode"] == "-" else f"{r['builder']}/{r['mode']}",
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
    from harness.accuracy.error_sweep import pareto_front

    return pareto_front(rows)


def _accuracy_figure(sec: Section, points: pd.DataFrame, out_dir: Path, figures: list) -> None:
    """The run-time-vs-error figure of the accuracy work (harness.report.accuracy_figures) drawn from this run's points."""
    try:
        from harness.report.accuracy_figures import plot_runtime_vs_error

        rows = _accuracy_rows(points) if not points.empty else []
    except ImportError as err:
        sec.add(
            Paragraph(
                "The run-time-against-error figure comes from harness.report.accuracy_figures."
                f"plot_runtime_vs_error and harness.accuracy.error_sweep, which are not available here ({err}); "
                "the numbers above are this run's measurements.",
                note=True,
            )
        )
        return
    rows = [r for r in rows if not r["dataset"].endswith(" dense")]
    if not rows:
        sec.add(
            Paragraph(
                "No error points of a sparse scene in this run to draw the run-time-against-error figure from.",
                note=True,
            )
        )
        return
    path = out_dir / FIGURES_DIR / "runtime_vs_error.png"
    try:
        plot_runtime_vs_error(
            rows,
            path,
            title="This run: frame time against error to the float64 reference (labels on the front: step, brick size)",
        )
    except Exception as err:  # the figure belongs to another module: report its failure, do not hide it
        sec.add(
            Paragraph(
                f"harness.report.accuracy_figures.plot_runtime_vs_error failed on this run's points: "
                f"{type(err).__name__}: {err}",
                note=True,
            )
        )
        return
    figures.append(Path(path))
    sec.add(
        Figure(
            str(Path(path).relative_to(out_dir)),
            "This run's points (sparse scenes): frame time against "
            "RMSE to the float64 reference; black staircase: the Pareto front per scene",
        )
    )


def _accuracy_sweep(sec: Section, sweep_path, out_dir: Path, figures: list) -> None:
    """The accuracy study's sweep (rows of harness.accuracy.error_sweep.write_rows, JSON): its figure and Pareto front."""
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
        from harness.report.accuracy_figures import plot_runtime_vs_error
        from harness.accuracy.error_sweep import pareto_rows, read_rows

        rows = read_rows(sweep_path)
        path = out_dir / FIGURES_DIR / "accuracy_sweep.png"
        plot_runtime_vs_error(rows, path)
    except Exception as err:  # another module's data and figure: say what failed
        sec.add(
            Paragraph(f"The accuracy sweep {sweep_path} could not be drawn: {type(err).__name__}: {err}", note=True)
        )
        return
    figures.append(Path(path))
    sec.add(Paragraph(f"The accuracy study ({sweep_path}, {len(rows)} points): {_origin_of(sweep_path)}"))
    sec.add(
        Figure(
            str(Path(path).relative_to(out_dir)),
            f"Accuracy sweep ({sweep_path.name}, {len(rows)} points): "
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


def _origin_of(data_path: Path) -> str:
    """Where an accuracy-study file came from, from the meta.json beside it (commit, machine, size, time)."""
    meta_path = data_path.with_name("meta.json")
    try:
        meta = json.loads(meta_path.read_text())
    except (OSError, ValueError):
        return "no meta.json beside it, so its commit and machine are not known."
    commit = str(meta.get("commit", "unknown"))[:10] + (" (dirty)" if meta.get("dirty") else "")
    machine = meta.get("machine", {})
    device = machine.get("cpu", {}).get("device") if isinstance(machine.get("cpu"), dict) else machine.get("cpu")
    return (
        f"commit {commit}, {machine.get('platform', 'unknown platform')}, {device or 'unknown device'}; "
        f"volumes {meta.get('datasets', '?')} at {meta.get('size', '?')}^3, images {meta.get('image', '?')} px, "
        f"{fmt(meta.get('seconds'))} s."
    )


def _stability_section(sec: Section, stability_path) -> None:
    """The stress suite's stability table (harness.accuracy.stress.write_stability_table JSON)."""
    if stability_path is None:
        sec.add(
            Paragraph(
                "No stability table was given (harness.accuracy.stress.write_stability_table JSON): set "
                "stability in the suite's [report] table or pass --stability to bvhbench report.",
                note=True,
            )
        )
        return
    stability_path = Path(stability_path)
    try:
        table = json.loads(stability_path.read_text())["rows"]
    except FileNotFoundError:
        sec.add(Paragraph(f"The stability table {stability_path} does not exist, so it is not shown.", note=True))
        return
    except (OSError, ValueError, KeyError, TypeError) as err:
        sec.add(
            Paragraph(f"The stability table {stability_path} could not be read: {type(err).__name__}: {err}", note=True)
        )
        return
    passed = sum(1 for r in table if r.get("passed"))
    sec.add(
        Paragraph(
            f"Adversarial stress cases of the accuracy study ({stability_path}): {passed} of {len(table)} "
            f"passed; {_origin_of(stability_path)}"
        )
    )
    sec.add(
        Table(
            ["case", "expectation", "result", "passed"],
            [[r.get("case"), r.get("expectation"), r.get("result"), fmt(bool(r.get("passed")))] for r in table],
            "Case, expectation and result",
        )
    )


def _gallery_section(sec: Section, configs: pd.DataFrame, out_dir: Path) -> None:
    """The stored naive renders (equal to every exact accelerated image of the same view)."""
    if configs.empty or "render_png" not in configs:
        sec.add(Paragraph("No renders stored with these results.", note=True))
        return
    items, missing = [], 0
    seen = set()
    primary = primary_scenes(scene_summary(configs))
    setting = ["dataset", "size", "backend", "step", "ert", "brick_size", "image_w", "image_h", "camera"]
    configs = configs.merge(primary[setting].drop_duplicates(), on=setting, how="inner")
    for _, r in configs.sort_values(["dataset", "size", "tf", "backend", "rot_x", "rot_y", "rot_z"]).iterrows():
        p = r["render_png"]
        if not isinstance(p, str) or p in seen:
            continue
        seen.add(p)
        if (out_dir / p).is_file():
            items.append(
                (
                    p,
                    f"{r['dataset']} {r['dims']} {r['tf']} ({r['backend']}, "
                    f"rot {r['rot_x']:g},{r['rot_y']:g},{r['rot_z']:g})",
                )
            )
        else:
            missing += 1
    if items:
        sec.add(
            ImageGrid(
                items,
                f"Naive renders (the equality reference) of the first views of each scene, {_setting_caption(configs)}",
            )
        )
    if missing or not items:
        sec.add(
            Paragraph(
                f"{missing} render image(s) named by the rows are not on disk next to the results."
                if missing
                else "No renders stored with these results.",
                note=True,
            )
        )


def _leaves_section(sec: Section, configs: pd.DataFrame, out_dir: Path, figures: list) -> None:
    """pyvista off-screen views of the non-empty bricks and node boxes of saved builds."""
    from harness.report.leaves_view import NODE_DEPTH_SHOWN, render_leaves_view

    if configs.empty or "tree_npz" not in configs:
        sec.add(Paragraph("No saved builds (brick and leaf boxes) with these results.", note=True))
        return
    trees = configs[configs["tree_npz"].map(lambda p: isinstance(p, str) and (out_dir / p).is_file())]
    trees = trees[trees["tf"] != "dense"]
    if trees.empty:
        sec.add(Paragraph("No saved builds (brick and leaf boxes) with these results.", note=True))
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
        png = out_dir / FIGURES_DIR / ("leaves_" + Path(r["tree_npz"]).stem + ".png")
        ok, reason = render_leaves_view(out_dir / r["tree_npz"], png, title)
        if not ok:
            sec.add(Paragraph(f"The 3-D view could not be rendered on this machine: {reason}", note=True))
            return
        figures.append(png)
        items.append((str(png.relative_to(out_dir)), title))
    sec.add(
        ImageGrid(
            items,
            "Non-empty bricks coloured by their order in the tree's leaves (Morton order for the "
            f"LBVH); black wire boxes: the tree's nodes at depth {NODE_DEPTH_SHOWN}. Rendered "
            "off-screen with pyvista (VTK EGL window).",
            wide=True,
        )
    )


def _machine_section(sec: Section, latest: pd.DataFrame) -> None:
    """The machines and commits the rows came from."""
    cols = [c for c in MACHINE_COLUMNS if c in latest]
    machines = latest.groupby(cols, dropna=False).size().reset_index(name="rows")
    sec.add(
        Table(
            [*cols, "rows"], [[*(str(v) for v in r[:-1]), r[-1]] for r in machines.itertuples(index=False)], "Machines"
        )
    )
    commits = (
        latest.groupby(["commit", "dirty"], dropna=False)
        .agg(rows=("config_key", "size"), first=("measured_at", "min"), last=("measured_at", "max"))
        .reset_index()
    )
    sec.add(
        Table(
            ["commit", "dirty (uncommitted changes)", "rows", "first row", "last row"],
            [[r.commit, fmt(bool(r.dirty)), r.rows, r.first, r.last] for r in commits.itertuples()],
            "Commits",
        )
    )


def _copy_artefacts(configs: pd.DataFrame, source: Path, out_dir: Path) -> None:
    """Copies the renders, difference images and saved builds the rows name from source into out_dir."""
    if source.resolve() == out_dir.resolve() or configs.empty:
        return
    for col in ("render_png", "diff_png", "tree_npz"):
        if col not in configs:
            continue
        for rel in configs[col].dropna().unique():
            src, dst = source / rel, out_dir / rel
            if src.is_file() and not dst.exists():
                dst.parent.mkdir(parents=True, exist_ok=True)
                shutil.copy2(src, dst)


def build_document(
    rows: pd.DataFrame, out_dir: Path, title: str | None = None, accuracy_sweep=None, stability=None
) -> tuple[Document, list]:
    """The report document of a set of rows (figures are written under out_dir/figures); returns (doc, figures).

    accuracy_sweep: a JSON file of harness.accuracy.error_sweep rows for the run-time-vs-error section; stability: the
    stress suite's stability-table JSON."""
    out_dir = Path(out_dir)
    (out_dir / FIGURES_DIR).mkdir(parents=True, exist_ok=True)
    latest = latest_rows(rows)
    configs = config_summary(latest)
    scenes = scene_summary(configs, latest[latest["status"] == STATUS_OK])
    suites = ", ".join(sorted(rows["suite"].astype(str).unique()))
    doc = Document(
        title or f"bvhbench report: {suites}",
        f"Generated {time.strftime('%Y-%m-%d %H:%M:%S')} from {len(rows)} stored rows.",
    )
    figures: list = []
    builders = {
        "headline": lambda s: _headline_section(s, scenes, configs),
        "run": lambda s: _run_section(s, rows, latest, configs),
        "table1": lambda s: _table1_section(s, scenes),
        "figure3": lambda s: _figure3_section(s, scenes, out_dir, figures),
        "figure4": lambda s: _figure4_section(s, scenes, out_dir, figures),
        "builders": lambda s: _builders_section(s, scenes, out_dir, figures),
        "timing": lambda s: _timing_section(s, scenes, configs),
        "equality": lambda s: _equality_section(s, scenes, configs, out_dir),
        "runtime-error": lambda s: _runtime_error_section(s, configs, scenes, out_dir, figures, accuracy_sweep),
        "stability": lambda s: _stability_section(s, stability),
        "gallery": lambda s: _gallery_section(s, configs, out_dir),
        "leaves": lambda s: _leaves_section(s, configs, out_dir, figures),
        "machine": lambda s: _machine_section(s, latest),
    }
    for name, anchor in SECTIONS:
        builders[anchor](doc.section(name, anchor))
    return doc, figures


REPORT_INPUTS = "report_inputs.json"


def _report_inputs(out_dir: Path, accuracy_sweep, stability) -> tuple:
    """The accuracy-sweep and stability files of a report: the ones given, else the ones the previous report in
    out_dir used (recorded in report_inputs.json), so regenerating a report keeps its sections; records them."""
    record = out_dir / REPORT_INPUTS
    try:
        previous = json.loads(record.read_text())
    except (OSError, ValueError):
        previous = {}
    accuracy_sweep = accuracy_sweep or previous.get("accuracy_sweep")
    stability = stability or previous.get("stability")
    used = {
        "accuracy_sweep": str(Path(accuracy_sweep).resolve()) if accuracy_sweep else None,
        "stability": str(Path(stability).resolve()) if stability else None,
    }
    record.write_text(json.dumps(used, indent=1) + "\n")
    return (Path(accuracy_sweep) if accuracy_sweep else None), (Path(stability) if stability else None)


def write_report(results, out_dir, title: str | None = None, accuracy_sweep=None, stability=None) -> ReportPaths:
    """Writes index.html and report.md (and figures) for `results` (a DataFrame, a .parquet file or a results
    directory) into out_dir; renders and saved builds named by the rows are taken from the results directory;
    accuracy_sweep and stability optionally name the accuracy study's sweep rows and stability table (JSON); when
    not given, those the previous report in out_dir used are used again."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    if isinstance(results, pd.DataFrame):
        rows, source = results, out_dir
    else:
        rows = read_results(results)
        source = Path(results) if Path(results).is_dir() else Path(results).parent
    if rows.empty:
        raise ValueError(f"no result rows in {results if not isinstance(results, pd.DataFrame) else 'the frame'}")
    accuracy_sweep, stability = _report_inputs(out_dir, accuracy_sweep, stability)
    _copy_artefacts(latest_rows(rows), source, out_dir)
    doc, figures = build_document(rows, out_dir, title, accuracy_sweep, stability)
    html = out_dir / "index.html"
    markdown = out_dir / "report.md"
    html.write_text(to_html(doc))
    markdown.write_text(to_markdown(doc))
    return ReportPaths(html, markdown, [Path(f) for f in figures if f])
