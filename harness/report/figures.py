"""The report's matplotlib figures (PNG): the paper's Figure 3 (LBVH phase breakdown per size), Figure 4
(construction vs rendering share per size) and the builder comparison chart.

Each function takes the per-scene summary frame of ``harness.report.writer`` (timings already averaged
over views) and writes one PNG; it returns the path, or None when the frame has nothing to draw.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib
import numpy as np
import pandas as pd
from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

# Okabe-Ito colours (distinguishable with the common colour-vision deficiencies), neighbours far apart.
PHASE_COLOURS = {
    "classify": "#0072B2",
    "compact": "#E69F00",
    "morton": "#009E73",
    "sort": "#D55E00",
    "split": "#CC79A7",
    "refit": "#56B4E9",
    "world": "#999999",
}
BUILD_COLOUR, RENDER_COLOUR = "#D55E00", "#0072B2"
ERROR_BAR = {"ecolor": "#222222", "elinewidth": 0.8, "capsize": 2}
DPI = 110
PANEL_WORDS = {"backend": "backend", "mode": "mode", "tf": "preset"}  # panel-title prefixes; dataset, dims alone
LOG_FLOOR_SHARE = 0.5  # a log axis starts at this share of its smallest bar; whiskers stop there


def readable_log_axis(axis, values) -> None:
    """Log scale on a matplotlib axis (ax.xaxis or ax.yaxis) with plain-number tick labels; when the data span
    less than two decades the 2 and 5 minor ticks are labelled too, so a narrow range still reads."""
    finite = np.asarray([v for v in np.ravel(values) if np.isfinite(v) and v > 0], dtype=float)
    (axis.axes.set_xscale if axis is axis.axes.xaxis else axis.axes.set_yscale)("log")
    label = FuncFormatter(lambda v, _: f"{v:g}")
    axis.set_major_formatter(label)
    if finite.size and finite.max() / finite.min() < 100:
        axis.set_minor_locator(LogLocator(base=10, subs=(2.0, 5.0)))
        axis.set_minor_formatter(label)
    else:
        axis.set_minor_formatter(NullFormatter())


def half_iqr(frame: pd.DataFrame, column: str) -> np.ndarray:
    """Half of a timing's IQR per row (the report's error bar; 0 where unknown)."""
    if f"{column}_iqr" not in frame:
        return np.zeros(len(frame))
    return np.nan_to_num(frame[f"{column}_iqr"].to_numpy(dtype=float) / 2)


def clipped_whiskers(values: np.ndarray, half: np.ndarray, floor: float) -> np.ndarray:
    """(2, n) asymmetric error bars for a log axis: the upper whisker as given, the lower one stopped at the axis
    floor, so that 'a ± b' with b >= a draws down to the axis instead of below zero."""
    values = np.asarray(values, dtype=float)
    lower = np.where(np.isfinite(values), np.minimum(half, np.maximum(values - floor, 0.0)), 0.0)
    return np.vstack([lower, np.where(np.isfinite(values), half, 0.0)])


def agg_pyplot():
    """matplotlib.pyplot on the Agg backend (every figure of the report is drawn off screen)."""
    matplotlib.use("Agg")
    # pyplot picks its backend when it is first imported, so it is imported here, after use("Agg"),
    # never at the top of a module
    import matplotlib.pyplot as plt

    return plt


def _volume_label(row) -> str:
    """'dataset NxNxN' of a scene row."""
    return f"{row['dataset']} {row['dims']}"


def _panels(frame: pd.DataFrame, by: list[str]):
    """(title, sub-frame) per distinct value of `by`, sorted."""
    out = []
    for key, sub in frame.groupby(by, sort=True):
        key = key if isinstance(key, tuple) else (key,)
        out.append((", ".join(f"{PANEL_WORDS[k]} {v}" if k in PANEL_WORDS else str(v) for k, v in zip(by, key)), sub))
    return out


def _sorted_volumes(frame: pd.DataFrame) -> pd.DataFrame:
    """Rows ordered by dataset then voxel count."""
    return frame.assign(_voxels=frame["size"].astype(float) ** 3).sort_values(["dataset", "_voxels"])


def _size_panels(scenes: pd.DataFrame, height: float):
    """A row of panels, one per backend and mode: (plt, fig, axes, [(axis, title, its rows by volume size,
    their volume labels)])."""
    plt = agg_pyplot()
    panels = _panels(scenes, ["backend", "mode"])
    fig, axes = plt.subplots(1, len(panels), figsize=(max(5.0, 4.2 * len(panels)), height), squeeze=False)
    out = []
    for ax, (title, sub) in zip(axes[0], panels):
        sub = _sorted_volumes(sub)
        out.append((ax, title, sub, [_volume_label(r) for _, r in sub.iterrows()]))
    return plt, fig, axes, out


def _save_panels(plt, fig, axes, title: str, path: Path) -> Path:
    """Writes a row of per-size panels: the legend right of the last panel, the title above; closes the figure."""
    axes[0][-1].legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return Path(path)


def plot_phase_breakdown(scenes: pd.DataFrame, phases: list[str], path: Path) -> Path | None:
    """Figure 3: stacked LBVH phase times (ms) per volume size, one panel per backend and mode."""
    if scenes.empty:
        return None
    plt, fig, axes, panels = _size_panels(scenes, 4.2)
    for ax, title, sub, labels in panels:
        x = np.arange(len(sub))
        bottom = np.zeros(len(sub))
        for phase in phases:
            values = sub[f"phase_{phase}_ms"].to_numpy(dtype=float)
            values = np.nan_to_num(values)
            ax.bar(x, values, bottom=bottom, label=phase, color=PHASE_COLOURS.get(phase))
            bottom += values
        ax.errorbar(x, bottom, yerr=half_iqr(sub, "build_ms"), fmt="none", **ERROR_BAR)
        ax.set_xticks(x, labels, rotation=20, ha="right")
        if ax is axes[0][0]:
            ax.set_ylabel("phase time (ms)")
        ax.set_title(title, fontsize=10)
    return _save_panels(plt, fig, axes, "LBVH construction: time per phase and volume size", path)


def plot_build_render_share(scenes: pd.DataFrame, path: Path) -> Path | None:
    """Figure 4: share of LBVH construction and rendering in the frame time per volume size."""
    if scenes.empty:
        return None
    plt, fig, axes, panels = _size_panels(scenes, 4.0)
    for ax, title, sub, labels in panels:
        frame = sub["frame_ms"].to_numpy(dtype=float)
        build = 100 * sub["build_ms"].to_numpy(dtype=float) / frame
        x = np.arange(len(sub))
        ax.bar(x, build, color=BUILD_COLOUR, label="construction")
        ax.bar(x, 100 - build, bottom=build, color=RENDER_COLOUR, label="rendering")
        for xi, b in zip(x, build):
            ax.text(xi, min(b + 2, 95), f"{b:.1f}%", ha="center", fontsize=8)
        ax.set_xticks(x, labels, rotation=20, ha="right")
        ax.set_ylim(0, 100)
        if ax is axes[0][0]:
            ax.set_ylabel("share of the frame time (%)")
        ax.set_title(title, fontsize=10)
    return _save_panels(plt, fig, axes, "LBVH frame: construction vs rendering share", path)


def plot_builder_comparison(scenes: pd.DataFrame, path: Path) -> Path | None:
    """Build and render time (ms, log scale) of every builder and mode, one panel per volume, backend and preset;
    lower whiskers stop at the bottom of the axis."""
    if scenes.empty:
        return None
    plt = agg_pyplot()
    panels = _panels(scenes, ["dataset", "dims", "backend", "tf"])
    cols = min(3, len(panels))
    rows = int(np.ceil(len(panels) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(5.2 * cols, 3.9 * rows), squeeze=False)
    for ax, (title, sub) in zip(axes.ravel(), panels):
        sub = sub.sort_values(["builder", "mode"])
        labels = [b if m == "-" else f"{b}/{m}" for b, m in zip(sub["builder"], sub["mode"])]
        x = np.arange(len(sub))
        build = sub["build_ms"].to_numpy(dtype=float)
        build = np.where(build > 0, build, np.nan)
        render = (sub["render_ms"] + sub["enumerate_ms"].fillna(0)).to_numpy(dtype=float)
        shown = np.concatenate([build, render])
        shown = shown[np.isfinite(shown) & (shown > 0)]
        floor = LOG_FLOOR_SHARE * shown.min() if shown.size else 1e-3
        bars = (
            (-0.2, build, "build_ms", "build", BUILD_COLOUR),
            (0.2, render, "render_ms", "render (+ Embree enumeration)", RENDER_COLOUR),
        )
        for offset, values, column, label, colour in bars:
            whiskers = clipped_whiskers(values, half_iqr(sub, column), floor)
            ax.bar(x + offset, values, 0.4, label=label, color=colour, yerr=whiskers, error_kw=ERROR_BAR)
        readable_log_axis(ax.yaxis, np.concatenate([build, render]))
        ax.set_ylim(bottom=floor)
        ax.set_xticks(x, labels, fontsize=7, rotation=35, ha="right")
        ax.set_ylabel("time (ms, log scale)")
        ax.set_title(title, fontsize=9)
    for ax in axes.ravel()[len(panels) :]:
        ax.axis("off")
    handles, labels = axes.ravel()[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper right", fontsize=8, ncol=2, frameon=False)  # clear of the bars
    fig.suptitle("Builders: build and render time", fontsize=11, x=0.01, ha="left")
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.45 / fig.get_figheight()))
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return Path(path)
