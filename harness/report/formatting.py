"""How the report writes numbers, suite parameters, spreads and row labels; every section formats through here."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from engine import DEFAULT_CLASSIFICATION

NOT_MEASURED = "n/m"


def fmt(value, digits: int = 3) -> str:
    """A number with `digits` significant digits ('n/m' for missing, 'inf' kept)."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return NOT_MEASURED
    if isinstance(value, (bool, np.bool_)):
        return "yes" if value else "no"
    if isinstance(value, (int, np.integer)):
        return f"{int(value):,}"
    value = float(value)
    if math.isnan(value):
        return NOT_MEASURED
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


def fmt_rotation(row) -> str:
    """'(30, 45, 0)': a row's view rotation in degrees."""
    return f"({row['rot_x']:g}, {row['rot_y']:g}, {row['rot_z']:g})"


def times_versus(ms: float, reference_ms: float) -> str:
    """'2.1x faster than' or '1.09x slower than' for a time against a reference time."""
    if ms <= reference_ms:
        return f"{fmt(reference_ms / ms)}x faster than"
    return f"{fmt(ms / reference_ms)}x slower than"


def setting_caption(scenes: pd.DataFrame) -> str:
    """'step 0.5 voxel, early termination at opacity 0.99' for the settings present in scenes."""
    pairs = sorted({(float(s), float(e)) for s, e in zip(scenes["step"], scenes["ert"])})
    return "; ".join(f"step {s:g} voxel, early termination {'off' if not e else f'at opacity {e:g}'}" for s, e in pairs)


def row_key(row, columns) -> tuple:
    """Tuple of a row's values in columns."""
    return tuple(row[c] for c in columns)


def image_label(row) -> str:
    """'WxH camera' of a row."""
    return f"{int(row['image_w'])}x{int(row['image_h'])} {row['camera']}"


def builder_mode(row) -> str:
    """'builder/mode' of a row ('naive' alone, and any builder without a classification mode), with
    ', pre-integrated' (or the row's other sample classification) where it does not classify points."""
    label = row["builder"] if row["mode"] in ("-", None) else f"{row['builder']}/{row['mode']}"
    classification = row.get("classification") if hasattr(row, "get") else None
    if isinstance(classification, str) and classification not in ("", DEFAULT_CLASSIFICATION):
        label += f", {classification.replace('preintegrated', 'pre-integrated')}"
    return label


SCENE_HEADER = ("dataset", "dims", "tf", "backend", "builder", "mode", "step", "ert")  # a scene's identity columns


def cells(row, columns) -> list:
    """A row's values under `columns`, as they are (names, labels and counts that need no formatting)."""
    return [row[column] for column in columns]


def scene_cells(row) -> list:
    """A row's cells under SCENE_HEADER (its first six alone name the configuration without its setting)."""
    return [*cells(row, SCENE_HEADER[:6]), fmt_param(row["step"]), fmt_param(row["ert"])]
