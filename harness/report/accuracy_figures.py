"""Figures of the accuracy study: run time against error with the Pareto front (matplotlib, Agg).

Each builder has one colour and marker (harness.report.builder_style), its modes differ by fill, an
early-termination setting other than the most common one is drawn as a ring around the point, and a
pre-integrated point carries a black cross; each sample classification has its own Pareto front (solid for
point samples, dashed for pre-integrated segments). The legend is collected from every panel.
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path

from matplotlib.lines import Line2D

import engine
from harness.report.builder_style import builder_style, mode_fill
from harness.report.figures import agg_pyplot, readable_log_axis

RING_COLOURS = ("#000000", "#777777", "#BBBBBB")  # early-termination settings other than the most common one
RMSE_FLOOR = 1e-7  # zero errors are drawn here on the log axis
FRONT_STYLES = {"point": "-", "preintegrated": "--"}  # Pareto front line style per sample classification
AXIS_WORDS = {
    "frame_ms": "frame time (ms, median over repeats)",
    "build_ms": "build time (ms, median over repeats)",
    "render_ms": "render time (ms, median over repeats)",
    "rmse": "RMSE against the float64 reference",
    "max_abs": "largest error against the float64 reference",
    "psnr": "PSNR against the reference (dB)",
    "frac_off": "fraction of pixels off by more than 1/255",
}


def _ert_label(ert) -> str:
    """'early termination off' or 'early termination at 0.95'."""
    return "early termination off" if not ert else f"early termination at {ert:g}"


def ert_rings(rows) -> dict:
    """{ert: ring colour or None}: the most common early-termination setting has no ring, the others one each."""
    counts = Counter(r.get("ert") for r in rows)
    ordered = sorted(counts, key=lambda e: (-counts[e], e is None, -(e or 0)))
    return {e: (None if i == 0 else RING_COLOURS[min(i - 1, len(RING_COLOURS) - 1)]) for i, e in enumerate(ordered)}


def _classification(row) -> str:
    """A row's sample classification (rows of older studies classified points)."""
    return row.get("classification") or engine.DEFAULT_CLASSIFICATION


def _legend_entries(plt, builders, rings, classifications=(engine.DEFAULT_CLASSIFICATION,)) -> tuple[list, list]:
    """Legend handles and labels for every builder/mode series drawn, the rings and the Pareto front."""
    handles, labels = [], []
    for b in builders:
        colour, marker = builder_style(b)
        fill = mode_fill(b, colour)
        face = "none" if fill.get("facecolors") == "none" else colour
        handles.append(
            Line2D(
                [],
                [],
                linestyle="",
                marker=marker,
                markersize=6,
                markerfacecolor=face,
                markeredgecolor=colour,
                alpha=fill.get("alpha", 1.0),
            )
        )
        labels.append(b)
    base = next((e for e, ring in rings.items() if ring is None), None)
    for ert, ring in rings.items():
        if ring is not None:
            handles.append(
                Line2D([], [], linestyle="", marker="o", markersize=9, markerfacecolor="none", markeredgecolor=ring)
            )
            labels.append(f"ring: {_ert_label(ert)} (no ring: {_ert_label(base)[len('early termination ') :]})")
    if any(c != engine.DEFAULT_CLASSIFICATION for c in classifications):
        handles.append(Line2D([], [], linestyle="", marker="+", markersize=6, markeredgecolor="black"))
        labels.append("cross: pre-integrated segments")
    for c in classifications:
        handles.append(Line2D([], [], color="black", linewidth=1.0, linestyle=FRONT_STYLES.get(c, ":")))
        labels.append("Pareto front" if len(classifications) == 1 else f"Pareto front, {c}")
    return handles, labels


def series_label(row: dict) -> str:
    """'builder/mode' of a row, whether its builder field already names the mode or the row has a mode field."""
    builder, mode = str(row["builder"]), row.get("mode")
    return builder if "/" in builder or not mode or mode == "-" else f"{builder}/{mode}"


def plot_runtime_vs_error(rows, path, x: str = "frame_ms", y: str = "rmse", title: str | None = None) -> Path:
    """Draws one panel per (dataset, camera): ``y`` (log) against ``x`` (log), colour and marker by builder, fill
    by mode, a ring for a less common early-termination setting, the Pareto front as a black staircase with each
    of its points labelled by step and brick size (one front per sample classification); writes ``path`` (PNG, SVG or PDF by suffix)."""
    plt = agg_pyplot()
    rows = [{**r, "builder": series_label(r)} for r in rows]
    if not rows:
        raise ValueError("no rows to plot")
    groups = {}
    for r in rows:
        groups.setdefault((r["dataset"], r.get("camera", "")), []).append(r)
    builders = sorted({r["builder"] for r in rows}, key=lambda b: (b != "naive", b))
    rings = ert_rings(rows)
    classifications = sorted({_classification(r) for r in rows}, key=lambda c: c != engine.DEFAULT_CLASSIFICATION)
    n = len(groups)
    cols = min(n, 2)
    fig, axes = plt.subplots(
        (n + cols - 1) // cols,
        cols,
        figsize=(6.4 * cols, 4.8 * ((n + cols - 1) // cols)),
        squeeze=False,
        layout="constrained",
    )
    drawn = set()
    for ax, ((dataset, camera), members) in zip(axes.ravel(), sorted(groups.items())):
        for b in builders:
            colour, marker = builder_style(b)
            for ert, ring in rings.items():
                pts = [r for r in members if r["builder"] == b and r.get("ert") == ert]
                if not pts:
                    continue
                drawn.add(b)
                px = [max(r[x], 1e-6) for r in pts]
                py = [max(r[y], RMSE_FLOOR) for r in pts]
                ax.scatter(px, py, s=22, marker=marker, **mode_fill(b, colour))
                if ring is not None:
                    ax.scatter(px, py, s=70, marker="o", facecolors="none", edgecolors=ring, linewidths=0.9)
                pre = [(u, v) for u, v, r in zip(px, py, pts) if _classification(r) != engine.DEFAULT_CLASSIFICATION]
                if pre:
                    ax.scatter(*zip(*pre), s=14, marker="+", color="black", linewidths=0.7)
        for c in classifications:
            front = sorted((r for r in members if r.get("pareto") and _classification(r) == c), key=lambda r: r[x])
            if not front:
                continue
            fx = [max(r[x], 1e-6) for r in front]
            fy = [max(r[y], RMSE_FLOOR) for r in front]
            ax.step(fx, fy, where="post", color="black", linewidth=1.0, linestyle=FRONT_STYLES.get(c, ":"))
            for r, px, py in zip(front, fx, fy):
                bs = f" b{r['brick_size']}" if r.get("brick_size") else ""
                ax.annotate(f"{r['step']:g}{bs}", (px, py), fontsize=6, xytext=(3, 2), textcoords="offset points")
        readable_log_axis(ax.xaxis, [max(r[x], 1e-6) for r in members])
        readable_log_axis(ax.yaxis, [max(r[y], RMSE_FLOOR) for r in members])
        ax.set_xlabel(AXIS_WORDS.get(x, x))
        ax.set_ylabel(AXIS_WORDS.get(y, y))
        ax.set_title(f"{dataset} {camera}".strip(), fontsize=10)
        ax.grid(True, which="both", linewidth=0.3, alpha=0.5)
    for ax in axes.ravel()[n:]:
        ax.axis("off")
    handles, labels = _legend_entries(plt, [b for b in builders if b in drawn], rings, classifications)
    ncol = min(4, len(labels))
    fig.set_figheight(fig.get_figheight() + 0.18 * ((len(labels) + ncol - 1) // ncol))
    fig.legend(handles, labels, loc="outside lower center", ncol=ncol, fontsize=7, frameon=False)
    fig.suptitle(title or "Run time against error (labels on the front: step, brick size)", fontsize=11)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path
