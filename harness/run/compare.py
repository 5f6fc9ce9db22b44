"""`bvhbench compare A B`: judges each configuration measured in both result sets on its time against its
scene's naive control measured in the same run, and compares the work it did exactly.

A shared machine drifts: on 2026-12-19, two quick-suite runs of commit 0042aaf on the project's
2-core CPU machine, minutes apart while other work ran there, saw naive marching move by x1.04 in
one scene and x6.21 in another. Comparing raw times labelled 142 of their 187 configurations SLOWER;
this comparison labels none, and says "can't tell" for the 126 whose control stopped at three
repeats. With the quick suite's min_repeats raised to 5 (commit 789dc2f, the same day), raw times
labelled 86 FASTER/SLOWER, this comparison 1. Every scene (one view of one volume, transfer
function, backend, brick size, step, early termination, image and camera: SCENE_AXES of
harness.run.result_row) has a naive row measured in the same run, interleaved with its builders
(harness.run.timing.measure_interleaved), so the machine's drift falls on the control and its
builders alike. For every configuration:

- **Time.** Each repeat is divided by the time of its scene's control in the same round of the
  interleaved measurement (frame ms; for naive that is its render): the inverse of the speed-up
  over naive, the paper's metric, with whatever slowed the machine during that round on both
  sides of the ratio. Rounds the control did not reach (it stopped repeating earlier) are left
  out. B is FASTER or SLOWER than A only when both hold for these ratios: the ratio of their
  medians B/A passes `factor` (default 1.10, as `asv continuous -f`) and a two-sided
  Mann-Whitney U test on them is significant (p < `alpha`, default 0.01, as Google Benchmark's
  compare.py). Otherwise SAME, or CANT_TELL ("can't tell (n=3)") where the number of ratios
  cannot reach p < alpha at all (three against three give p >= 0.1). A scene without a control
  on either side is judged on raw times (basis "raw").
- **Work.** The deterministic counters (WORK_COUNTERS: render path, samples, jumps over empty
  bricks, node fetches, box tests, leaves entered, rays, node, leaf and brick counts) are compared
  exactly: "same work" where every counter recorded on both sides is identical, so any change of
  time is the machine's or the code's speed on the same work; "work changed" with the counters
  that moved otherwise, whatever the time says.
- **Drift.** The control itself is labelled CONTROL; its raw move B/A, summarised over scenes,
  is the machine's drift between the runs, reported on a line of its own. Raw medians, IQRs and
  their ratio stay in the table.

A change that slows naive marching and every builder alike shows as drift, not as SLOWER; the
control's work counters and the raw ratios are there to tell. Machines and commits need not
match; the output says which they are.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.stats import mannwhitneyu

from harness.run.result_row import CONTROL_BUILDER, SCENE_AXES, WORK_COUNTERS, upgrade_rows
from harness.run.results_store import STATUS_OK, latest_rows, read_results

SAME, FASTER, SLOWER, CANT_TELL, CONTROL = "SAME", "FASTER", "SLOWER", "can't tell", "CONTROL"
SAME_WORK, WORK_CHANGED, WORK_UNKNOWN = "same work", "work changed", "not recorded"
VS_CONTROL, RAW = "vs naive", "raw"
METRICS = ("frame_ms", "build_ms", "render_ms")
CONTROL_METRIC = "frame_ms"  # what a control's repeats are timed by (naive builds nothing: its frame is its render)
DEFAULT_FACTOR = 1.10
DEFAULT_ALPHA = 0.01


@dataclass(frozen=True)
class Verdict:
    """A configuration's time label, the ratio of medians B/A and the Mann-Whitney U p-value."""

    label: str
    ratio: float
    p_value: float


@dataclass(frozen=True)
class Measured:
    """One configuration of one result set: its repeats of the metric and of the control metric, each a
    Series indexed by the repeat's round, its work counters (counter: sorted distinct values over the
    repeats), its scene, whether it is the control, and the run that measured it."""

    times: pd.Series
    control_times: pd.Series
    work: dict
    scene: tuple
    is_control: bool
    run_id: str


def _values(sub: pd.DataFrame, column: str) -> pd.Series:
    """A column's finite values over a configuration's repeats, as float64, indexed by the repeat's round
    (empty when absent). Repeat i of every configuration of one view ran in round i of the interleaved
    measurement (harness.run.timing.measure_interleaved)."""
    if column not in sub.columns:
        return pd.Series(dtype=np.float64)
    values = pd.to_numeric(sub[column], errors="coerce").astype(np.float64)
    values.index = pd.to_numeric(sub["repeat"], errors="coerce") if "repeat" in sub.columns else range(len(sub))
    return values.dropna()


def _work(sub: pd.DataFrame) -> dict:
    """{counter: tuple of its distinct values over the repeats} for each WORK_COUNTER the rows record."""
    out = {}
    for name in WORK_COUNTERS:
        if name in sub.columns:
            values = sub[name].dropna()
            if len(values):
                out[name] = tuple(sorted(set(values.tolist()), key=str))
    return out


def measured_configurations(rows: pd.DataFrame, metric: str) -> dict:
    """{config_key: Measured} over the successful repeats of each configuration's latest run."""
    rows = upgrade_rows(rows)
    ok = latest_rows(rows)
    ok = ok[ok["status"] == STATUS_OK]
    scene_axes = [axis for axis in SCENE_AXES if axis in ok.columns]
    builder_column = "builder_name" if "builder_name" in ok.columns else "builder"
    out = {}
    for key, sub in ok.groupby("config_key"):
        times = _values(sub, metric)
        if not times.size:
            continue
        first = sub.iloc[0]
        out[key] = Measured(
            times,
            _values(sub, CONTROL_METRIC),
            _work(sub),
            tuple(str(first[axis]) for axis in scene_axes),
            str(first[builder_column]) == CONTROL_BUILDER,
            str(first["run_id"]),
        )
    return out


def controls_by_scene(configurations: dict) -> dict:
    """{(scene, run id): control repeats (CONTROL_METRIC, by round)} of the controls among measured
    configurations; a configuration has a control only where the same run measured one in its scene (a
    resumed run may have measured a builder apart from its scene's control)."""
    return {
        (m.scene, m.run_id): m.control_times for m in configurations.values() if m.is_control and m.control_times.size
    }


def against_control(times: pd.Series, control: pd.Series) -> np.ndarray:
    """Each repeat over the control's repeat of the same round, for the rounds both measured."""
    rounds = times.index.intersection(control.index)
    return (times.loc[rounds] / control.loc[rounds]).to_numpy(dtype=np.float64)


def mann_whitney_p(a, b) -> float:
    """Two-sided Mann-Whitney U p-value of two samples (1.0 when either has a single value or all are equal)."""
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


def check_thresholds(factor: float, alpha: float) -> None:
    """Raises ValueError unless factor > 1 and 0 < alpha < 1."""
    if not factor > 1.0:
        raise ValueError(f"factor must exceed 1, got {factor}")
    if not 0.0 < alpha < 1.0:
        raise ValueError(f"alpha must be in (0, 1), got {alpha}")


def verdict(a, b, factor: float = DEFAULT_FACTOR, alpha: float = DEFAULT_ALPHA) -> Verdict:
    """FASTER / SLOWER when the ratio of medians B/A passes the factor and the U test is significant;
    CANT_TELL when the repeat counts cannot reach p < alpha at all; else SAME."""
    check_thresholds(factor, alpha)
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    median_a, median_b = float(np.median(a)), float(np.median(b))
    ratio = median_b / median_a if median_a > 0 else float("nan")
    p = mann_whitney_p(a, b)
    if smallest_p(a.size, b.size) >= alpha:
        return Verdict(CANT_TELL, ratio, p)
    label = SAME
    if p < alpha and ratio == ratio:
        if ratio >= factor:
            label = SLOWER
        elif ratio <= 1.0 / factor:
            label = FASTER
    return Verdict(label, ratio, p)


def _counter_text(name: str, a: tuple, b: tuple) -> str:
    """'samples x1.05' for a numeric counter that moved (medians of its distinct values), else 'name a -> b'."""
    numeric = all(isinstance(v, (int, float, np.integer, np.floating)) for v in a + b)
    if numeric:
        median_a, median_b = float(np.median(a)), float(np.median(b))
        if median_a != 0:
            return f"{name} x{median_b / median_a:.4g}"
        return f"{name} {median_a:g} -> {median_b:g}"
    return f"{name} {'/'.join(map(str, a))} -> {'/'.join(map(str, b))}"


def work_change(a: dict, b: dict) -> tuple[str, str]:
    """(SAME_WORK | WORK_CHANGED | WORK_UNKNOWN, the counters that moved) of two configurations' counters,
    compared exactly over the counters both record."""
    common = [name for name in WORK_COUNTERS if name in a and name in b]
    if not common:
        return WORK_UNKNOWN, ""
    moved = [name for name in common if a[name] != b[name]]
    if not moved:
        return SAME_WORK, ""
    return WORK_CHANGED, "; ".join(_counter_text(name, a[name], b[name]) for name in moved)


def label_text(label: str, n_a: int, n_b: int) -> str:
    """The label as printed: CANT_TELL carries the repeat counts, "can't tell (n=3)" or "(n=3/4)"."""
    if label != CANT_TELL:
        return label
    return f"{CANT_TELL} (n={n_a})" if n_a == n_b else f"{CANT_TELL} (n={n_a}/{n_b})"


def _quartile_range(values: np.ndarray) -> float:
    """q3 - q1 of repeats."""
    q1, q3 = np.percentile(values, [25, 75])
    return float(q3 - q1)


def _judge(a: Measured, b: Measured, control_a, control_b, factor: float, alpha: float) -> dict:
    """The time columns of one configuration: basis, medians against the control, ratio, p, label, how many
    values each side's verdict rests on, and the control's raw move in its scene."""
    nan = float("nan")
    if a.is_control:
        median_a = float(np.median(a.times))
        move = float(np.median(b.times)) / median_a if median_a > 0 else nan
        return {
            "basis": VS_CONTROL,
            "a_vs_control": 1.0,
            "b_vs_control": 1.0,
            "ratio": nan,
            "p_value": nan,
            "label": CONTROL,
            "a_judged": int(a.times.size),
            "b_judged": int(b.times.size),
            "control_ratio": move,
        }
    if control_a is None or control_b is None:
        values_a, values_b = a.times.to_numpy(np.float64), b.times.to_numpy(np.float64)
        basis, move = RAW, nan
    else:
        values_a, values_b = against_control(a.times, control_a), against_control(b.times, control_b)
        basis, move = VS_CONTROL, float(np.median(control_b) / np.median(control_a))
    v = verdict(values_a, values_b, factor, alpha) if values_a.size and values_b.size else Verdict(CANT_TELL, nan, nan)
    against = basis == VS_CONTROL
    return {
        "basis": basis,
        "a_vs_control": float(np.median(values_a)) if against and values_a.size else nan,
        "b_vs_control": float(np.median(values_b)) if against and values_b.size else nan,
        "ratio": v.ratio,
        "p_value": v.p_value,
        "label": v.label,
        "a_judged": int(values_a.size),
        "b_judged": int(values_b.size),
        "control_ratio": move,
    }


def _describe(key: str, d: pd.Series) -> dict:
    """The printed identity of a configuration from one of its rows."""
    return {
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
    }


def compare_results(
    a_rows: pd.DataFrame,
    b_rows: pd.DataFrame,
    metric: str = "frame_ms",
    factor: float = DEFAULT_FACTOR,
    alpha: float = DEFAULT_ALPHA,
) -> pd.DataFrame:
    """One row per configuration in both sets: its description, raw medians, IQRs and repeats of both, the raw
    ratio B/A, both medians against the scene's control, the ratio B/A of those, the U test's p, the repeats
    each side's verdict rests on (a_judged, b_judged) and the smallest p they allow, the label, the work
    verdict with the counters that moved, and the control's raw move in its scene; sorted by the ratio
    against the control, largest first (controls last)."""
    if metric not in METRICS:
        raise ValueError(f"metric must be one of {METRICS}, got {metric!r}")
    check_thresholds(factor, alpha)
    ma, mb = measured_configurations(a_rows, metric), measured_configurations(b_rows, metric)
    controls_a, controls_b = controls_by_scene(ma), controls_by_scene(mb)
    describe = upgrade_rows(latest_rows(b_rows)).drop_duplicates("config_key").set_index("config_key")
    out = []
    for key in sorted(set(ma) & set(mb)):
        a, b = ma[key], mb[key]
        judged = _judge(a, b, controls_a.get((a.scene, a.run_id)), controls_b.get((b.scene, b.run_id)), factor, alpha)
        work, moved = work_change(a.work, b.work)
        median_a, median_b = float(np.median(a.times)), float(np.median(b.times))
        out.append(
            {
                **_describe(key, describe.loc[key]),
                "a_median": median_a,
                "a_iqr": _quartile_range(a.times),
                "a_repeats": int(a.times.size),
                "b_median": median_b,
                "b_iqr": _quartile_range(b.times),
                "b_repeats": int(b.times.size),
                "raw_ratio": median_b / median_a if median_a > 0 else float("nan"),
                **judged,
                "change": judged["ratio"] - 1.0,
                "smallest_p": smallest_p(judged["a_judged"], judged["b_judged"]),
                "work": work,
                "moved": moved,
            }
        )
    table = pd.DataFrame(out)
    if not table.empty:
        table = table.sort_values(
            ["ratio", "config_key"], ascending=[False, True], kind="stable", na_position="last"
        ).reset_index(drop=True)
    return table


def _geometric_mean(values) -> float:
    """Geometric mean of the finite positive values (nan if none)."""
    values = np.asarray(values, dtype=np.float64)
    values = values[np.isfinite(values) & (values > 0)]
    return float(np.exp(np.mean(np.log(values)))) if values.size else float("nan")


def summary_line(table: pd.DataFrame, factor: float = DEFAULT_FACTOR, alpha: float = DEFAULT_ALPHA) -> str:
    """'SLOWER: 1, FASTER: 0, SAME: 31, can't tell: 0, CONTROL: 4 of 36 configurations ...' with the rule, the
    work counts, the geometric-mean ratio, and how many rows passed the factor without significance."""
    if table.empty:
        return "no configuration was measured in both A and B"
    counts = table["label"].value_counts()
    work = table["work"].value_counts()
    judged = table[table["label"] != CONTROL]
    outside = (judged["ratio"] >= factor) | (judged["ratio"] <= 1.0 / factor)
    unsure = int((outside & (judged["label"] == SAME)).sum())
    raw = int((judged["basis"] == RAW).sum())
    line = (
        f"SLOWER: {counts.get(SLOWER, 0)}, FASTER: {counts.get(FASTER, 0)}, SAME: {counts.get(SAME, 0)}, "
        f"{CANT_TELL}: {counts.get(CANT_TELL, 0)}, {CONTROL}: {counts.get(CONTROL, 0)} of {len(table)} "
        f"configurations in both (time over the scene's naive control in the same round; B/A past {factor:g}x "
        f"and Mann-Whitney U p < {alpha:g}); work: {work.get(SAME_WORK, 0)} same, {work.get(WORK_CHANGED, 0)} "
        f"changed, {work.get(WORK_UNKNOWN, 0)} not recorded; geometric-mean ratio {_geometric_mean(judged['ratio']):.3f}"
    )
    if raw:
        line += f"; {raw} judged on raw times (no control in their scene)"
    if unsure:
        line += f"; {unsure} past the factor but not significant"
    if counts.get(CANT_TELL, 0):
        line += (
            f"; {counts[CANT_TELL]} with too few repeats to ever reach p < {alpha:g} (measure more repeats, "
            "e.g. a suite with min_repeats of 5 or more)"
        )
    return line


def drift_line(table: pd.DataFrame) -> str:
    """The machine's drift between the runs: the controls' raw move B/A over scenes (geometric mean, range),
    and whether the controls did the same work."""
    controls = table[table["label"] == CONTROL] if not table.empty else table
    if controls.empty:
        return "drift: no scene has a naive control in both A and B; times are judged raw"
    ratios = controls["control_ratio"].to_numpy(dtype=np.float64)
    changed = int((controls["work"] == WORK_CHANGED).sum())
    line = (
        f"drift: the control moved x{_geometric_mean(ratios):.2f} (naive B/A, geometric mean over "
        f"{len(controls)} scenes, x{np.nanmin(ratios):.2f} to x{np.nanmax(ratios):.2f})"
    )
    if changed:
        return line + f"; {changed} of {len(controls)} controls did different work: part of that move is the code"
    return line + ": the machine, not the code (every control did the same work)"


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
    """Plain-text comparison: the summary and drift lines first, then the table sorted by the ratio against
    the control (largest first, controls last)."""
    lines = [
        summary_line(table, factor, alpha),
        drift_line(table),
        f"A: {a_name} {a_origin}".rstrip(),
        f"B: {b_name} {b_origin}".rstrip(),
        f"metric: {metric}; 'A/naive', 'B/naive': median of each repeat over the scene's control in the same "
        "round; B/A: the ratio of those ('raw B/A' of the raw medians)",
        "",
    ]
    if table.empty:
        return "\n".join(lines[:-1])
    header = (
        f"{'label':<18} {'work':<12} {'dataset':<9} {'size':>5} {'tf':<7} {'builder':<20} {'mode':<6} "
        f"{'backend':<7} {'image':<10} {'step':>5} {'ert':>5} {'rotation':<14} {'A median':>10} {'A IQR':>8} "
        f"{'nA':>3} {'B median':>10} {'B IQR':>8} {'nB':>3} {'raw B/A':>7} {'A/naive':>8} {'B/naive':>8} "
        f"{'B/A':>7} {'p':>8}  moved"
    )
    lines += [header, "-" * len(header)]
    for r in table.itertuples():
        lines.append(
            f"{label_text(r.label, r.a_judged, r.b_judged):<18} {r.work:<12} {r.dataset:<9} {r.size:>5} "
            f"{r.tf:<7} {r.builder:<20} {r.mode:<6} {r.backend:<7} {r.image:<10} {r.step:>5} {r.ert:>5} "
            f"{r.rotation:<14} {r.a_median:>10.3f} {r.a_iqr:>8.3f} {r.a_repeats:>3} {r.b_median:>10.3f} "
            f"{r.b_iqr:>8.3f} {r.b_repeats:>3} {r.raw_ratio:>7.3f} {r.a_vs_control:>8.3f} {r.b_vs_control:>8.3f} "
            f"{r.ratio:>7.3f} {r.p_value:>8.2g}  {r.moved}".rstrip()
        )
    return "\n".join(lines)


def compare_paths(
    a: str, b: str, metric: str = "frame_ms", factor: float = DEFAULT_FACTOR, alpha: float = DEFAULT_ALPHA
) -> tuple[pd.DataFrame, str]:
    """Reads two result sets (files or directories), compares them; returns (table, text)."""
    a_rows, b_rows = read_results(a), read_results(b)
    for name, path, rows in (("A", a, a_rows), ("B", b, b_rows)):
        if rows.empty:
            raise ValueError(f"{name} ({path}) holds no result rows")
    table = compare_results(a_rows, b_rows, metric, factor, alpha)
    return table, format_comparison(table, metric, str(a), str(b), _origin(a_rows), _origin(b_rows), factor, alpha)
