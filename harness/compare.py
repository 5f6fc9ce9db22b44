"""`bvhbench compare A B`: labels each configuration measured in both result sets SAME, FASTER or SLOWER.

For every configuration (same key: dataset, size, transfer function, builder, backend, mode,
view, ...) each side's latest run gives the repeats of the chosen metric (frame ms by
default). The measured noise is the threshold: B is FASTER when its upper quartile is below
A's lower quartile, SLOWER when its lower quartile is above A's upper quartile, and SAME when
the two interquartile ranges overlap. Machines and commits need not match; the output says
which they are.
"""
from __future__ import annotations

from dataclasses import dataclass

import pandas as pd

from harness.results_store import STATUS_OK, latest_rows, read_results

SAME, FASTER, SLOWER = "SAME", "FASTER", "SLOWER"
METRICS = ("frame_ms", "build_ms", "render_ms")


@dataclass(frozen=True)
class Quartiles:
    """Repeats, lower quartile, median and upper quartile of one configuration's metric."""

    count: int
    q1: float
    median: float
    q3: float


def _quartiles(rows: pd.DataFrame, metric: str) -> dict:
    """{config_key: Quartiles} over each configuration's successful repeats (latest run)."""
    ok = latest_rows(rows)
    ok = ok[ok["status"] == STATUS_OK]
    out = {}
    for key, sub in ok.groupby("config_key"):
        values = pd.to_numeric(sub[metric], errors="coerce").dropna()
        if len(values):
            out[key] = Quartiles(len(values), float(values.quantile(0.25)), float(values.median()),
                                 float(values.quantile(0.75)))
    return out


def label(a: Quartiles, b: Quartiles) -> str:
    """SAME when the interquartile ranges overlap, else FASTER or SLOWER (B relative to A)."""
    if b.q3 < a.q1:
        return FASTER
    if b.q1 > a.q3:
        return SLOWER
    return SAME


def compare_results(a_rows: pd.DataFrame, b_rows: pd.DataFrame, metric: str = "frame_ms") -> pd.DataFrame:
    """One row per configuration in both sets: its description, both medians and IQRs, the change and the label."""
    if metric not in METRICS:
        raise ValueError(f"metric must be one of {METRICS}, got {metric!r}")
    qa, qb = _quartiles(a_rows, metric), _quartiles(b_rows, metric)
    describe = latest_rows(b_rows).drop_duplicates("config_key").set_index("config_key")
    out = []
    for key in sorted(set(qa) & set(qb)):
        a, b = qa[key], qb[key]
        d = describe.loc[key]
        out.append({
            "config_key": key, "dataset": d["dataset"], "size": d["size"], "tf": d["tf"], "builder": d["builder"],
            "mode": d["mode"], "backend": d["backend"], "image": f"{int(d['image_w'])}x{int(d['image_h'])}", "step": f"{float(d['step']):g}",
            "ert": f"{float(d['ert']):g}" if d["ert"] else "off",
            "rotation": f"({d['rot_x']:g},{d['rot_y']:g},{d['rot_z']:g})",
            "a_median": a.median, "a_iqr": a.q3 - a.q1, "a_repeats": a.count,
            "b_median": b.median, "b_iqr": b.q3 - b.q1, "b_repeats": b.count,
            "change": (b.median - a.median) / a.median if a.median else float("nan"), "label": label(a, b),
        })
    return pd.DataFrame(out)


def _origin(rows: pd.DataFrame) -> str:
    """'commit (dirty) on host' of a result set."""
    latest = latest_rows(rows)
    commits = sorted({f"{c[:10]}{' (dirty)' if d else ''}" for c, d in zip(latest["commit"], latest["dirty"])})
    hosts = sorted(set(latest["hostname"].astype(str)))
    gpus = sorted(set(latest["gpu"].astype(str)))
    return f"commit {', '.join(commits)} on {', '.join(hosts)} (GPU: {', '.join(gpus)})"


def format_comparison(table: pd.DataFrame, metric: str, a_name: str, b_name: str, a_origin: str = "",
                      b_origin: str = "") -> str:
    """Plain-text table of a comparison with a one-line summary."""
    lines = [f"A: {a_name} {a_origin}".rstrip(), f"B: {b_name} {b_origin}".rstrip(),
             f"metric: {metric}; SAME when the interquartile ranges of A and B overlap", ""]
    if table.empty:
        return "\n".join(lines + ["no configuration was measured in both A and B"])
    header = (f"{'label':<7} {'dataset':<9} {'size':>5} {'tf':<7} {'builder':<16} {'mode':<6} {'backend':<7} "
              f"{'image':<10} {'step':>5} {'ert':>5} {'rotation':<14} {'A median':>10} {'A IQR':>8} {'B median':>10} {'B IQR':>8} "
              f"{'change':>8}")
    lines += [header, "-" * len(header)]
    for r in table.itertuples():
        lines.append(f"{r.label:<7} {r.dataset:<9} {r.size:>5} {r.tf:<7} {r.builder:<16} {r.mode:<6} {r.backend:<7} "
                     f"{r.image:<10} {r.step:>5} {r.ert:>5} {r.rotation:<14} {r.a_median:>10.3f} {r.a_iqr:>8.3f} {r.b_median:>10.3f} "
                     f"{r.b_iqr:>8.3f} {100 * r.change:>+7.1f}%")
    counts = table["label"].value_counts()
    lines += ["", ", ".join(f"{k}: {counts.get(k, 0)}" for k in (SAME, FASTER, SLOWER))
              + f" (of {len(table)} configurations in both)"]
    return "\n".join(lines)


def compare_paths(a: str, b: str, metric: str = "frame_ms") -> tuple[pd.DataFrame, str]:
    """Reads two result sets (files or directories), compares them; returns (table, text)."""
    a_rows, b_rows = read_results(a), read_results(b)
    for name, rows in (("A", a_rows), ("B", b_rows)):
        if rows.empty:
            raise ValueError(f"{name} ({a if name == 'A' else b}) holds no result rows")
    table = compare_results(a_rows, b_rows, metric)
    return table, format_comparison(table, metric, str(a), str(b), _origin(a_rows), _origin(b_rows))
