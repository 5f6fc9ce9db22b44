"""Repeat statistics of the report: per configuration median, IQR, min and repeat count; per scene the spread over
all repeats of all its views (so error bars include the spread between views); and the flags a reader must see
(repeats stopped on a cap rather than on the spread rule, bimodal repeats).

A configuration's repeats are bimodal when max/min of a timing over them exceeds BIMODAL_FACTOR: a thread-pool
stall or a background job shows up like that, and its median then says little.
"""

from __future__ import annotations

import math

import pandas as pd

from harness.run.timing import STOP_SPREAD

BIMODAL_FACTOR = 5.0
BIMODAL_FLOOR_MS = 0.005  # repeats below this (a skipped phase, a cached tree) are left out of max/min
BIMODAL_MIN_MAX_MS = 0.1  # a timing whose slowest repeat is faster than this is scheduler noise, not judged


def max_over_min(values: pd.Series) -> float:
    """max/min of the timings at or above BIMODAL_FLOOR_MS (nan when fewer than two, or all under
    BIMODAL_MIN_MAX_MS)."""
    v = pd.to_numeric(values, errors="coerce").dropna()
    v = v[v >= BIMODAL_FLOOR_MS]
    if len(v) < 2 or v.max() < BIMODAL_MIN_MAX_MS:
        return float("nan")
    return float(v.max() / v.min())


def bimodal_timings(group: pd.DataFrame, columns: list[str]) -> str:
    """'sort 31x, frame_ms 6.2x' for the columns of one configuration's repeats whose max/min exceeds the factor."""
    found = []
    for col in columns:
        ratio = max_over_min(group[col])
        if not math.isnan(ratio) and ratio > BIMODAL_FACTOR:
            found.append((ratio, col.removeprefix("phase_").removesuffix("_ms") if col.startswith("phase_") else col))
    return ", ".join(f"{name} {ratio:.3g}x" for ratio, name in sorted(found, key=lambda t: (-t[0], t[1])))


def largest_max_over_min(group: pd.DataFrame, columns: list[str]) -> float:
    """The largest max/min over one configuration's repeats of any of the columns (nan when none is judged)."""
    ratios = [max_over_min(group[col]) for col in columns]
    ratios = [r for r in ratios if not math.isnan(r)]
    return max(ratios) if ratios else float("nan")


def add_repeat_stats(out: pd.DataFrame, grouped, columns: list[str]) -> None:
    """Adds {col}_iqr, {col}_min and {col}_n per configuration (grouped: the repeats grouped by configuration)."""
    for col in columns:
        out[f"{col}_iqr"] = grouped[col].quantile(0.75) - grouped[col].quantile(0.25)
        out[f"{col}_min"] = grouped[col].min()
        out[f"{col}_n"] = grouped[col].count()


def pooled_scene_spread(ok_rows: pd.DataFrame, scene_columns: list[str], columns: list[str]) -> pd.DataFrame:
    """Per scene (the configuration without its rotation): IQR, min and count over all repeats of all views, as
    columns {col}_iqr, {col}_min, {col}_n; the IQR so includes the spread between views' medians."""
    frame = ok_rows.copy()
    for col in columns:
        frame[col] = pd.to_numeric(frame[col], errors="coerce")
    grouped = frame.groupby(scene_columns, sort=False, dropna=False)
    out = pd.DataFrame(index=grouped.size().index)
    add_repeat_stats(out, grouped, columns)
    return out


def view_median_range(configs: pd.DataFrame, scene_columns: list[str], columns: list[str]) -> pd.DataFrame:
    """Per scene: lowest and highest per-view median of each column ({col}_view_lo, {col}_view_hi)."""
    grouped = configs.groupby(scene_columns, sort=False, dropna=False)
    out = pd.DataFrame(index=grouped.size().index)
    for col in columns:
        values = pd.to_numeric(configs[col], errors="coerce")
        by = values.groupby([configs[c] for c in scene_columns], sort=False, dropna=False)
        out[f"{col}_view_lo"], out[f"{col}_view_hi"] = by.min(), by.max()
    return out


def noise_counts(configs: pd.DataFrame) -> dict:
    """How noisy the machine was over a run: configurations, those whose repeats met the spread rule, those
    stopped on a cap, those with bimodal repeats, and the largest max/min among those."""
    n = len(configs)
    reasons = configs["stop_reason"] if "stop_reason" in configs else pd.Series([], dtype=object)
    bimodal = configs["bimodal"].astype(str) != "" if "bimodal" in configs else pd.Series([False] * n)
    worst = pd.to_numeric(configs.get("bimodal_max", pd.Series(dtype=float)), errors="coerce").max()
    return {
        "configs": n,
        "met_spread": int((reasons == STOP_SPREAD).sum()),
        "capped": int(reasons.map(capped).sum()),
        "bimodal": int(bimodal.sum()),
        "worst_max_over_min": float(worst) if worst == worst else float("nan"),
    }


def capped(stop_reason) -> bool:
    """True when a configuration stopped on the time cap or max repeats, not on the spread rule."""
    return isinstance(stop_reason, str) and stop_reason != STOP_SPREAD


def flags(row) -> str:
    """The flags of a scene row: 'cap k/v' (views stopped on a cap) and 'bimodal: ...' (see bimodal_timings);
    tables show them as footnotes (harness.report.footnotes)."""
    out = []
    views, capped_views = int(row.get("views", 1) or 1), int(row.get("capped_views", 0) or 0)
    if capped_views:
        out.append(f"cap {capped_views}/{views}")
    bimodal = row.get("bimodal")
    if isinstance(bimodal, str) and bimodal:
        out.append(f"bimodal: {bimodal}")
    return "; ".join(out)
