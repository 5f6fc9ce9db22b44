"""The report's error bars and ratios against naive marching: the legend every timing table carries, speed-ups,
and Embree's render time with its per-ray enumeration."""

from __future__ import annotations

import math

from harness.report import stats as report_stats
from harness.report.formatting import NOT_MEASURED, fmt

SPREAD_LEGEND = (
    "'a ± b': a is the mean over views of the per-view medians, b half the IQR of all repeats of all "
    "views pooled (so it includes the spread between views). Flags (numbered notes under the table): 'cap k/v', "
    "k of v views stopped on the time cap or the repeat limit rather than on the spread rule; 'bimodal', a "
    f"timing's max/min over one configuration's repeats exceeds {report_stats.BIMODAL_FACTOR:g}x (see Timing "
    "statistics)."
)


def speedup(naive, column: str, value: float) -> str:
    """naive[column] / value formatted, or n/m without a naive scene or a positive value."""
    return fmt(naive[column] / value) if naive is not None and value > 0 else NOT_MEASURED


def render_with_enumeration(row) -> float:
    """A scene's render ms, plus Embree's per-ray brick enumeration where it has one."""
    return row["render_ms"] + (row["enumerate_ms"] if not math.isnan(row["enumerate_ms"]) else 0.0)
