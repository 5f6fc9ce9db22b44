"""Figures of the accuracy study: run time against error with the Pareto front (matplotlib, Agg)."""

from __future__ import annotations

from pathlib import Path

ERT_MARKERS = {None: "o", 0.99: "s", 0.95: "^"}
OTHER_MARKERS = ("D", "v", "P", "X", "*", "<", ">")
OKABE_ITO = ("#000000", "#E69F00", "#56B4E9", "#009E73", "#0072B2", "#D55E00", "#CC79A7", "#999999")
RMSE_FLOOR = 1e-7  # zero errors are drawn here on the log axis
AXIS_WORDS = {
    "frame_ms": "frame time (ms, median over repeats)",
    "build_ms": "build time (ms, median over repeats)",
    "render_ms": "render time (ms, median over repeats)",
    "rmse": "RMSE against the float64 reference",
    "max_abs": "largest error against the float64 reference",
    "psnr": "PSNR against the reference (dB)",
    "frac_off": "fraction of pixels off by more than 1/255",
}


def _mode_style(builder: str, colour) -> dict:
    """Scatter style of a 'builder/mode' series: the builder's colour, filled for range (or no mode), hollow for
    vote, half-transparent with an edge for paper, so the modes of one builder stay apart."""
    mode = builder.split("/")[1] if "/" in builder else "range"
    if mode == "vote":
        return {"facecolors": "none", "edgecolors": colour, "linewidths": 1.0}
    if mode == "paper":
        return {"color": colour, "alpha": 0.3, "edgecolors": colour, "linewidths": 1.0}
    return {"color": colour, "alpha": 0.8, "linewidths": 0}


def plot_runtime_vs_error(rows, path, x: str = "frame_ms", y: str = "rmse", title: str | None = None) -> Path:
    """Draws one panel per (dataset, camera): ``y`` (log) against ``x`` (log), colour by builder,
    marker by early-termination threshold, the Pareto front as a black staircase with each of its
    points labelled by step and brick size; writes ``path`` (PNG, SVG or PDF by suffix)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from harness.report.figures import readable_log_axis

    rows = list(rows)
    if not rows:
        raise ValueError("no rows to plot")
    groups = {}
    for r in rows:
        groups.setdefault((r["dataset"], r.get("camera", "")), []).append(r)
    builders = sorted({r["builder"] for r in rows}, key=lambda b: (b != "naive", b))
    families = sorted({b.split("/")[0] for b in builders}, key=lambda f: (f != "naive", f))
    family_colour = {f: OKABE_ITO[i % len(OKABE_ITO)] for i, f in enumerate(families)}
    colours = {b: family_colour[b.split("/")[0]] for b in builders}  # one colour per builder, modes by fill
    erts = sorted({r.get("ert") for r in rows}, key=lambda e: (e is not None, -(e or 0)))
    others = iter(OTHER_MARKERS * (1 + len(erts) // len(OTHER_MARKERS)))
    markers = {e: ERT_MARKERS[e] if e in ERT_MARKERS else next(others) for e in erts}
    n = len(groups)
    cols = min(n, 2)
    fig, axes = plt.subplots(
        (n + cols - 1) // cols,
        cols,
        figsize=(6.4 * cols, 4.8 * ((n + cols - 1) // cols)),
        squeeze=False,
        layout="constrained",
    )
    for ax, ((dataset, camera), members) in zip(axes.ravel(), sorted(groups.items())):
        for b in builders:
            for ert, marker in markers.items():
                pts = [r for r in members if r["builder"] == b and r.get("ert") == ert]
                if pts:
                    ax.scatter(
                        [max(r[x], 1e-6) for r in pts],
                        [max(r[y], RMSE_FLOOR) for r in pts],
                        s=16,
                        marker=marker,
                        label=f"{b}, ert {ert if ert is not None else 'off'}",
                        **_mode_style(b, colours[b]),
                    )
        front = sorted((r for r in members if r.get("pareto")), key=lambda r: r[x])
        if front:
            fx = [max(r[x], 1e-6) for r in front]
            fy = [max(r[y], RMSE_FLOOR) for r in front]
            ax.step(fx, fy, where="post", color="black", linewidth=1.0, label="Pareto front")
            ax.scatter(fx, fy, s=28, facecolors="none", edgecolors="black", linewidths=0.8)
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
    handles, labels = axes.ravel()[0].get_legend_handles_labels()
    ncol = min(4, len(labels))
    fig.set_figheight(fig.get_figheight() + 0.16 * ((len(labels) + ncol - 1) // ncol))
    fig.legend(handles, labels, loc="outside lower center", ncol=ncol, fontsize=7, frameon=False)
    fig.suptitle(title or "Run time against error (labels on the front: step, brick size)", fontsize=11)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path
