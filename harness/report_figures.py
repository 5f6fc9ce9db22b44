"""The report's matplotlib figures (PNG): the paper's Figure 3 (LBVH phase breakdown per size), Figure 4
(construction vs rendering share per size) and the builder comparison chart.

Each function takes the per-scene summary frame of ``harness.report`` (timings already averaged
over views) and writes one PNG; it returns the path, or None when the frame has nothing to draw.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

PHASE_COLOURS = {"classify": "#4c72b0", "compact": "#55a868", "morton": "#c44e52", "sort": "#8172b2",
                 "split": "#ccb974", "refit": "#64b5cd", "world": "#8c8c8c"}
DPI = 110


def _pyplot():
    """matplotlib.pyplot on the Agg backend."""
    import matplotlib

    matplotlib.use("Agg")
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
        out.append((", ".join(f"{k}={v}" for k, v in zip(by, key)), sub))
    return out


def _sorted_volumes(frame: pd.DataFrame) -> pd.DataFrame:
    """Rows ordered by dataset then voxel count."""
    return frame.assign(_voxels=frame["size"].astype(float) ** 3).sort_values(["dataset", "_voxels"])


def plot_phase_breakdown(scenes: pd.DataFrame, phases: list[str], path: Path) -> Path | None:
    """Figure 3: stacked LBVH phase times (ms) per volume size, one panel per backend and mode."""
    if scenes.empty:
        return None
    plt = _pyplot()
    panels = _panels(scenes, ["backend", "mode"])
    fig, axes = plt.subplots(1, len(panels), figsize=(max(5.0, 4.2 * len(panels)), 4.2), squeeze=False)
    for ax, (title, sub) in zip(axes[0], panels):
        sub = _sorted_volumes(sub)
        labels = [_volume_label(r) for _, r in sub.iterrows()]
        x = np.arange(len(sub))
        bottom = np.zeros(len(sub))
        for phase in phases:
            values = sub[f"phase_{phase}_ms"].to_numpy(dtype=float)
            values = np.nan_to_num(values)
            ax.bar(x, values, bottom=bottom, label=phase, color=PHASE_COLOURS.get(phase))
            bottom += values
        ax.set_xticks(x, labels, rotation=20, ha="right")
        ax.set_ylabel("ms (median, mean over views)")
        ax.set_title(title, fontsize=10)
    axes[0][-1].legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    fig.suptitle("LBVH construction: time per phase and volume size", fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return Path(path)


def plot_build_render_share(scenes: pd.DataFrame, path: Path) -> Path | None:
    """Figure 4: share of LBVH construction and rendering in the frame time per volume size."""
    if scenes.empty:
        return None
    plt = _pyplot()
    panels = _panels(scenes, ["backend", "mode"])
    fig, axes = plt.subplots(1, len(panels), figsize=(max(5.0, 4.2 * len(panels)), 4.0), squeeze=False)
    for ax, (title, sub) in zip(axes[0], panels):
        sub = _sorted_volumes(sub)
        labels = [_volume_label(r) for _, r in sub.iterrows()]
        frame = sub["frame_ms"].to_numpy(dtype=float)
        build = 100 * sub["build_ms"].to_numpy(dtype=float) / frame
        x = np.arange(len(sub))
        ax.bar(x, build, color="#c44e52", label="construction")
        ax.bar(x, 100 - build, bottom=build, color="#4c72b0", label="rendering")
        for xi, b in zip(x, build):
            ax.text(xi, min(b + 2, 95), f"{b:.1f}%", ha="center", fontsize=8)
        ax.set_xticks(x, labels, rotation=20, ha="right")
        ax.set_ylim(0, 100)
        ax.set_ylabel("% of frame time")
        ax.set_title(title, fontsize=10)
    axes[0][-1].legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    fig.suptitle("LBVH frame: construction vs rendering share", fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return Path(path)


def plot_builder_comparison(scenes: pd.DataFrame, path: Path) -> Path | None:
    """Build and render time (ms, log scale) of every builder and mode, one panel per volume and backend."""
    if scenes.empty:
        return None
    plt = _pyplot()
    panels = _panels(scenes, ["dataset", "dims", "backend"])
    cols = min(3, len(panels))
    rows = int(np.ceil(len(panels) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(5.2 * cols, 3.9 * rows), squeeze=False)
    for ax, (title, sub) in zip(axes.ravel(), panels):
        sub = sub.sort_values(["builder", "mode"])
        labels = [b if m == "-" else f"{b}/{m}" for b, m in zip(sub["builder"], sub["mode"])]
        x = np.arange(len(sub))
        build = sub["build_ms"].to_numpy(dtype=float)
        render = (sub["render_ms"] + sub["enumerate_ms"].fillna(0)).to_numpy(dtype=float)
        ax.bar(x - 0.2, np.where(build > 0, build, np.nan), 0.4, label="build", color="#c44e52")
        ax.bar(x + 0.2, render, 0.4, label="render (+ Embree enumeration)", color="#4c72b0")
        ax.set_yscale("log")
        ax.set_xticks(x, labels, fontsize=7, rotation=35, ha="right")
        ax.set_ylabel("ms")
        ax.set_title(title, fontsize=9)
    for ax in axes.ravel()[len(panels):]:
        ax.axis("off")
    axes.ravel()[0].legend(fontsize=7)
    fig.suptitle("Builders: build and render time (median, mean over views)", fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return Path(path)
