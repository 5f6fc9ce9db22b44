"""`bvhbench compare A B`: labels each configuration measured in both result sets SAME, FASTER or SLOWER.

For every configuration (same key: dataset, size, transfer function, builder, backend, mode,
view, ...) each side's latest run gives the repeats of the chosen metric (frame ms by
default). B is FASTER or SLOWER than A only when both hold:

- the ratio of medians B/A passes the factor (`factor`, default 1.10, as `asv continuous -f`):
  at most 1/factor for FASTER, at least factor for SLOWER;
- a two-sided Mann-Whitney U test on the two sets of repeats is significant (p < `alpha`,
  default 0.01, as Google Benchmark's compare.py).

Otherwise the configuration is SAME. Identical code on the same machine then reads SAME even
where noise moves a median by several per cent. With few repeats no p can be under alpha (three
against three repeats give p >= 0.1): such rows are SAME and counted in the summary as
undecidable. Machines and commits need not match; the output says which they are.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

from harness.run.results_store import STATUS_OK, latest_rows, read_results

SAME, FASTER, SLOWER = "SAME", "FASTER", "SLOWER"
METRICS = ("frame_ms", "build_ms", "render_ms")
DEFAULT_FACTOR = 1.10
DEFAULT_ALPHA = 0.01


@dataclass(frozen=True)
class Verdict:
    """A configuration's label, the ratio of medians B/A and the Mann-Whitney U p-value."""

    label: str
    ratio: float
    p_value: float


def _repeats(rows: pd.DataFrame, metric: str) -> dict:
    """{config_key: array of the metric over the configuration's successful repeats (latest run)}."""
    ok = latest_rows(rows)
    ok = ok[ok["status"] == STATUS_OK]
    out = {}
    for key, sub in ok.groupby("config_key"):
        values = pd.to_numeric(sub[metric], errors="coerce").dropna().to_numpy(dtype=np.float64)
        if values.size:
            out[key] = values
    return out


def mann_whitney_p(a, b) -> float:
    """Two-sided Mann-Whitney U p-value of two samples (1.0 when either has a single value or all are equal)."""
    from scipy.stats import mannwhitneyu

    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if a.size < 2 or b.size < 2 or np.ptp(np.concatenate([a, b])) == 0:
        return 1.0
    return float(mannwhitneyu(a, b, alternative="two-sided").pvalue)


def smallest_p(n_a: int, n_b: int) -> float:
    """The smallest two-sided Mann-Whitney p-value n_a against n_b distinct repeats can reach (complete
    separation): 2 / C(n_a + n_b, n_a)."""
    if n_a < 1 or n_b < 1:
        return 1.0
    return min(1.0, 2.0 / math.comb(n_a + n_b, n_a))


def verdict(a, b, factor: float = DEFAULT_FACTOR, alpha: float = DEFAULT_ALPHA) -> Verdict:
    """FASTER / SLOWER when the ratio of medians passes the factor and the U test is significant, else SAME."""
    if not factor > 1.0:
        raise ValueError(f"factor must exceed 1, got {factor}")
    if not 0.0 < alpha < 1.0:
        raise ValueError(f"alpha must be in (0, 1), got {alpha}")
    median_a, median_b = float(np.median(a)), float(np.median(b))
    ratio = median_b / median_a if median_a > 0 else float("nan")
    p = mann_whitney_p(a, b)
    label = SAME
    if p < alpha and ratio == ratio:
        if ratio >= factor:
            label = SLOWER
        elif ratio <= 1.0 / factor:
            label = FASTER
    return Verdict(label, ratio, p)


def compare_results(
    a_rows: pd.DataFrame,
    b_rows: pd.DataFrame,
    metric: str = "frame_ms",
    factor: float = DEFAULT_FACTOR,
    alpha: float = DEFAULT_ALPHA,
) -> pd.DataFrame:
    """One row per configuration in both sets: its description, both medians and IQRs, repeats, the ratio B/A,
    the U test's p, the smallest p its repeat counts allow, and the label; sorted by ratio, largest first."""
    if metric not in METRICS:
        raise ValueError(f"metric must be one of {METRICS}, got {metric!r}")
    ra, rb = _repeats(a_rows, metric), _repeats(b_rows, metric)
    describe = latest_rows(b_rows).drop_duplicates("config_key").set_index("config_key")
    out = []
    for key in sorted(set(ra) & set(rb)):
        a, b = ra[key], rb[key]
        v = verdict(a, b, factor, alpha)
        d = describe.loc[key]
        qa, qb = np.percentile(a, [25, 75]), np.percentile(b, [25, 75])
        out.append(
            {
                "config_key": key,
                "dataset": d["dataset"],
                "size": d["size"],
                "tf": d["tf"],
                "builder": d["builder"],
                "mode": d["mode"],
                "backend": d["backend"],
                "image": f"{int(d['image_w'])}x{int(d['image_h'])}",
                "step": f"{float(d['step']):g}",
                "ert": f"{float(d['ert']):g}" if d["ert"] else "off",
                "rotation": f"({d['rot_x']:g},{d['rot_y']:g},{d['rot_z']:g})",
                "a_median": float(np.median(a)),
                "a_iqr": float(qa[1] - qa[0]),
                "a_repeats": int(a.size),
                "b_median": float(np.median(b)),
                "b_iqr": float(qb[1] - qb[0]),
                "b_repeats": int(b.size),
                "ratio": v.ratio,
                "change": v.ratio - 1.0,
                "p_value": v.p_value,
                "smallest_p": smallest_p(int(a.size), int(b.size)),
                "label": v.label,
            }
        )
    table = pd.DataFrame(out)
    if not table.empty:
        table = table.sort_values(["ratio", "config_key"], ascending=[False, True], kind="stable").reset_index(
            drop=True
        )
    return table


def summary_line(table: pd.DataFrame, factor: float = DEFAULT_FACTOR, alpha: float = DEFAULT_ALPHA) -> str:
    """'SLOWER: 1, FASTER: 0, SAME: 31 of 32 configurations ...' with the rule, the geometric-mean ratio and how
    many rows passed the factor without significance or could not reach alpha at all."""
    if table.empty:
        return "no configuration was measured in both A and B"
    counts = table["label"].value_counts()
    ratios = table["ratio"].to_numpy(dtype=np.float64)
    ratios = ratios[np.isfinite(ratios) & (ratios > 0)]
    geo = float(np.exp(np.mean(np.log(ratios)))) if ratios.size else float("nan")
    outside = (table["ratio"] >= factor) | (table["ratio"] <= 1.0 / factor)
    unsure = int((outside & (table["label"] == SAME)).sum())
    undecidable = int((table["smallest_p"] >= alpha).sum())
    line = (
        f"SLOWER: {counts.get(SLOWER, 0)}, FASTER: {counts.get(FASTER, 0)}, SAME: {counts.get(SAME, 0)} "
        f"of {len(table)} configurations in both (B/A ratio of medians past {factor:g}x and Mann-Whitney U "
        f"p < {alpha:g}); geometric-mean ratio {geo:.3f}"
    )
    if unsure:
        line += f"; {unsure} past the factor but not significant"
    if undecidable:
        line += (
            f"; {undecidable} with too few repeats to ever reach p < {alpha:g} (measure more repeats, "
            "e.g. a suite with a higher min_repeats)"
        )
    return line


def _origin(rows: pd.DataFrame) -> str:
    """'commit (dirty) on host' of a result set."""
    latest = latest_rows(rows)
    commits = sorted({f"{c[:10]}{' (dirty)' if d else ''}" for c, d in zip(latest["commit"], latest["dirty"])})
    hosts = sorted(set(latest["hostname"].astype(str)))
    gpus = sorted(set(latest["gpu"].astype(str)))
    return f"commit {', '.join(commits)} on {', '.join(hosts)} (GPU: {', '.join(gpus)})"


def format_comparison(
    table: pd.DataFrame,
    metric: str,
    a_name: str,
    b_name: str,
    a_origin: str = "",
    b_origin: str = "",
    factor: float = DEFAULT_FACTOR,
    alpha: float = DEFAULT_ALPHA,
) -> str:
    """Plain-text comparison: the summary line first, then the table sorted by ratio (largest first)."""
    lines = [
        summary_line(table, factor, alpha),
        f"A: {a_name} {a_origin}".rstrip(),
        f"B: {b_name} {b_origin}".rstrip(),
        f"metric: {metric}",
        "",
    ]
    if table.empty:
        return "\n".join(lines[:-1])
    header = (
        f"{'label':<7} {'dataset':<9} {'size':>5} {'tf':<7} {'builder':<16} {'mode':<6} {'backend':<7} "
        f"{'image':<10} {'step':>5} {'ert':>5} {'rotation':<14} {'A median':>10} {'A IQR':>8} {'nA':>3} "
        f"{'B median':>10} {'B IQR':>8} {'nB':>3} {'B/A':>7} {'p':>8}"
    )
    lines += [header, "-" * len(header)]
    for r in table.itertuples():
        lines.append(
            f"{r.label:<7} {r.dataset:<9} {r.size:>5} {r.tf:<7} {r.builder:<16} {r.mode:<6} {r.backend:<7} "
            f"{r.image:<10} {r.step:>5} {r.ert:>5} {r.rotation:<14} {r.a_median:>10.3f} {r.a_iqr:>8.3f} "
            f"{r.a_repeats:>3} {r.b_median:>10.3f} {r.b_iqr:>8.3f} {r.b_repeats:>3} {r.ratio:>7.3f} "
            f"{r.p_value:>8.2g}"
        )
    return "\n".join(lines)


def compare_paths(
    a: str, b: str, metric: str = "frame_ms", factor: float = DEFAULT_FACTOR, alpha: float = DEFAULT_ALPHA
) -> tuple[pd.DataFrame, str]:
    """Reads two result sets (files or directories), compares them; returns (table, text)."""
    a_rows, b_rows = read_results(a), read_results(b)
    for name, rows in (("A", a_rows), ("B", b_rows)):
        if rows.empty:
            raise ValueError(f"{name} ({a if name == 'A' else b}) holds no result rows")
    table = compare_results(a_rows, b_rows, metric, factor, alpha)
    return table, format_comparison(table, metric, str(a), str(b), _origin(a_rows), _origin(b_rows), factor, alpha)
