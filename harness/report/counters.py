"""The one place the report reads work counters and tree statistics from a row.

Per-ray counters are divided by the rays that enter the volume box. Tree statistics are those of the tree the
renderer traverses: for wide trees (width 4/8) the wide nodes, leaf slots, depth and SAH cost, not those of the
binary tree they were collapsed from.
"""

from __future__ import annotations

import math

import pandas as pd

from harness.report.formatting import NOT_MEASURED, fmt

PER_RAY_COUNTERS = ("fetches", "box_tests", "leaves_visited", "samples", "skips")
RAYS_IN_VOLUME = "rays_in_volume"
SCENE_COUNTERS = PER_RAY_COUNTERS + ("rays_hit", RAYS_IN_VOLUME)  # averaged over a scene's views
TREE_QUALITY = ("nodes", "leaves", "max_depth", "sah_cost")
WIDE_TREE_QUALITY = ("wide_nodes", "wide_leaves", "wide_max_depth", "wide_sah_cost")


def _number(row, column) -> float:
    """A row's value as a float (NaN when absent or not a number)."""
    value = pd.to_numeric(row.get(column), errors="coerce")
    return float("nan") if value is None else float(value)


def per_ray(row) -> dict:
    """Traversal counters of a scene row per ray entering the volume (NaN where not recorded)."""
    n = _number(row, RAYS_IN_VOLUME)
    out = {}
    for k in PER_RAY_COUNTERS:
        v = _number(row, k)
        out[k] = v / n if not math.isnan(n) and n > 0 and not math.isnan(v) else float("nan")
    return out


def per_ray_cell(row) -> str:
    """'fetches / leaves / samples' per ray entering the volume, n/m where not recorded."""
    per = per_ray(row)
    return " / ".join(fmt(per[k]) for k in ("fetches", "leaves_visited", "samples"))


def is_wide(row) -> bool:
    """True for a tree traversed through wide nodes (width 4 or 8)."""
    width = _number(row, "width")
    return not math.isnan(width) and width > 2


def tree_quality(row) -> dict:
    """{'nodes', 'leaves', 'max_depth', 'sah_cost'} of the traversed tree: the binary tree's statistics, or for a
    wide tree its wide nodes, leaf slots, wide depth and wide SAH cost (NaN where the row does not record them).
    SAH cost: surface-area-weighted count of node boxes entered plus bricks tested per ray through the root box,
    the same measure for binary and wide trees."""
    columns = WIDE_TREE_QUALITY if is_wide(row) else TREE_QUALITY
    return {name: _number(row, column) for name, column in zip(TREE_QUALITY, columns)}


def tree_quality_cell(row, name: str) -> str:
    """One tree statistic of the traversed tree, formatted (n/m where not recorded)."""
    value = tree_quality(row)[name]
    return NOT_MEASURED if math.isnan(value) else fmt(value)
