"""From stored repeats to the frames the sections read: one row per configuration, one per scene (a configuration
without its rotation, timings averaged over views), and the scene subsets several sections share.

Timings are the median over a configuration's repeats, then the mean over its views (rotations), as the paper
averages over its rotation sweep; their error bars are half the IQR of all repeats of all views pooled, so they
include the spread between views.
"""

from __future__ import annotations

import math

import pandas as pd

from engine import DEFAULT_CLASSIFICATION

from harness.report import stats as report_stats
from harness.report.columns import SCENE_COLUMNS, TIMING_COLUMNS
from harness.report.counters import SCENE_COUNTERS
from harness.run.results_store import STATUS_OK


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
    out["bimodal_max"] = grouped.apply(lambda g: report_stats.largest_max_over_min(g, timing), include_groups=False)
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
        or c in SCENE_COUNTERS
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


def point_classified(frame: pd.DataFrame) -> pd.DataFrame:
    """Rows that classify points, the default (rows of older stores carry no classification): the headline
    compares like with like, and pre-integrated rows have their own error fronts."""
    if "classification" not in frame or frame.empty:
        return frame
    c = frame["classification"]
    return frame[c.isna() | (c == DEFAULT_CLASSIFICATION)]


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


def plain_lbvh(scenes: pd.DataFrame) -> pd.Series:
    """Rows of the suite's plain `lbvh` builder (the paper's one brick per leaf); tree-shape variants carry their
    own labels and appear in the builder comparison instead."""
    return (scenes["builder_name"] == "lbvh") & (scenes["builder"] == "lbvh")


def grid_rows(scenes: pd.DataFrame) -> pd.Series:
    """Rows of the cell-grid builders (grid-dda, grid-distance and their labelled variants)."""
    return scenes["builder_name"].astype(str).str.startswith("grid-")


def lbvh_sparse(scenes: pd.DataFrame) -> pd.DataFrame:
    """Plain-LBVH scenes under the sparse preset at each volume's primary setting."""
    if scenes.empty:
        return scenes
    scenes = primary_scenes(scenes)
    return scenes[plain_lbvh(scenes) & (scenes["tf"] == "sparse")]


def shared_cpu_rows(rows: pd.DataFrame) -> pd.DataFrame:
    """Rows of cpu-backend configurations timed while more than one cluster worker of their host held CPU."""
    if rows.empty or "cpu_workers_on_host" not in rows:
        return rows.iloc[0:0]
    workers = pd.to_numeric(rows["cpu_workers_on_host"], errors="coerce")
    return rows[(rows["backend"] == "cpu") & (workers > 1)]
