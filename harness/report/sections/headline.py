"""Headline: per volume, which accelerated structure wins the frame and by how much (or that naive marching is
fastest), where our default render stands against an external reference renderer, the machine's noise, and
the image-equality line."""

from __future__ import annotations

import inspect
import json

import pandas as pd

import engine
from harness.report import stats as report_stats
from harness.report.document import Paragraph, Section
from harness.report.external_reference import PSNR_VS_NAIVE, is_accelerated, is_external
from harness.report.formatting import builder_mode, fmt, times_versus
from harness.report.sections.registry import ReportContext, section
from harness.report.summaries import point_classified, primary_scenes
from harness.run.results_store import STATUS_UNAVAILABLE

_SHAPE_DEFAULTS = inspect.signature(engine.build_lbvh).parameters
DEFAULT_SHAPE = engine.shape_name(
    _SHAPE_DEFAULTS["leaves"].default, _SHAPE_DEFAULTS["width"].default, _SHAPE_DEFAULTS["min_fill"].default
)  # the tree shape build_lbvh builds unless told otherwise


def headline_winners(scenes: pd.DataFrame) -> list[dict]:
    """Per volume and backend (sparse preset, primary setting): the accelerated builder/mode with the lowest frame
    time among those whose images equal naive marching (paper mode is not exact and cannot win), its frame ms,
    naive's and the runner-up's frame ms, whether the runner-up is within the spread (the two error bars overlap),
    and whether naive marching is faster than every accelerated frame."""
    if scenes.empty:
        return []
    view = point_classified(primary_scenes(scenes))
    view = view[view["tf"] == "sparse"]
    out = []
    for (dataset, size, dims, backend), sub in view.groupby(["dataset", "size", "dims", "backend"], sort=True):
        naive = sub[sub["builder_name"] == "naive"]
        exact = sub["repeats_equal"] == sub["repeats_measured"]
        accel = sub[is_accelerated(sub) & sub["frame_ms"].notna() & (sub["mode"] != "paper") & exact]
        accel = accel.sort_values("frame_ms", kind="stable")
        if accel.empty:
            continue
        best = accel.iloc[0]
        half = lambda r: (r.get("frame_ms_iqr") or 0.0) / 2  # noqa: E731
        naive_ms = float(naive["frame_ms"].iloc[0]) if len(naive) else None
        row = {
            "dataset": dataset,
            "size": size,
            "dims": dims,
            "backend": backend,
            "winner": builder_mode(best),
            "frame_ms": float(best["frame_ms"]),
            "naive_ms": naive_ms,
            "naive_fastest": naive_ms is not None and naive_ms < float(best["frame_ms"]),
            "runner_up": None,
            "runner_up_ms": None,
            "tie": False,
        }
        if len(accel) > 1:
            second = accel.iloc[1]
            row.update(
                runner_up=builder_mode(second),
                runner_up_ms=float(second["frame_ms"]),
                tie=bool(best["frame_ms"] + half(best) >= second["frame_ms"] - half(second)),
            )
        out.append(row)
    return sorted(out, key=lambda r: (r["dataset"], float(r["size"]), r["backend"]))


def winner_sentence(w: dict) -> str:
    """The headline sentence of one volume: the fastest accelerated frame, or that naive marching is fastest."""
    volume = f"{w['dataset']} {w['dims']} ({w['backend']})"
    if w["naive_fastest"]:
        return (
            f"{volume}: naive marching is fastest at {fmt(w['naive_ms'])} ms per frame; the best accelerated "
            f"frame, {w['winner']} at {fmt(w['frame_ms'])} ms, is {times_versus(w['frame_ms'], w['naive_ms'])} "
            "naive (here the structure costs more than it saves)."
        )
    versus = [
        f"{times_versus(w['frame_ms'], w['naive_ms'])} naive ({fmt(w['naive_ms'])} ms)"
        if w["naive_ms"]
        else "naive not measured"
    ]
    if w["runner_up"]:
        margin = w["runner_up_ms"] / w["frame_ms"]
        versus.append(
            f"{fmt(margin)}x ahead of the runner-up {w['runner_up']} ({fmt(w['runner_up_ms'])} ms"
            + (", within the spread: a tie)" if w["tie"] else ")")
        )
    return f"{volume}: {w['winner']} wins the frame at {fmt(w['frame_ms'])} ms, " + " and ".join(versus) + "."


def default_render_rows(scenes: pd.DataFrame) -> pd.DataFrame:
    """Scenes of our default render: the LBVH in range mode with build_lbvh's default tree shape."""
    shape = scenes["tree_shape"] if "tree_shape" in scenes else pd.Series("", index=scenes.index)
    return scenes[(scenes["builder_name"] == "lbvh") & (scenes["mode"] == "range") & (shape == DEFAULT_SHAPE)]


def unavailable_sentences(latest: pd.DataFrame) -> list[str]:
    """Per builder with configurations not available on the machine (an optional external reference that is not
    installed there): how many, and why (the Run section lists them)."""
    if latest.empty or "status" not in latest:
        return []
    gone = latest[latest["status"] == STATUS_UNAVAILABLE].drop_duplicates("config_key")
    out = []
    for builder, rows in gone.groupby("builder", sort=True):
        reasons = "; ".join(sorted(set(rows["error"].dropna().astype(str))))
        out.append(
            f"{builder}: not available on this machine ({len(rows)} configurations, not measured and not counted "
            f"as failed): {reasons}."
        )
    return out


def external_sentences(scenes: pd.DataFrame) -> list[str]:
    """Per external-reference scene: its render time against our default render and naive marching of the same
    volume and preset, and its image's PSNR against naive."""
    view = point_classified(primary_scenes(scenes)) if not scenes.empty else scenes
    if view.empty or not is_external(view).any():
        return []
    keys = ["dataset", "size", "backend", "tf"]
    ours = {tuple(r[k] for k in keys): r for _, r in default_render_rows(view).iterrows()}
    naive = {tuple(r[k] for k in keys): r for _, r in view[view["builder_name"] == "naive"].iterrows()}
    out = []
    for _, ext in view[is_external(view)].sort_values(keys).iterrows():
        key = tuple(ext[k] for k in keys)
        head = f"{ext['dataset']} {ext['dims']} {ext['tf']}: the external reference {ext['builder']} renders in "
        head += f"{fmt(ext['render_ms'])} ms (PSNR {fmt(ext.get(PSNR_VS_NAIVE))} dB against our naive image; not ours)"
        parts = []
        if key in ours:
            o = ours[key]
            parts.append(
                f"our default render ({builder_mode(o)}, {DEFAULT_SHAPE} tree) takes {fmt(o['render_ms'])} ms, "
                f"{times_versus(o['render_ms'], ext['render_ms'])} it"
            )
        else:
            parts.append(f"our default render (lbvh/range, {DEFAULT_SHAPE} tree) is not in this run")
        if key in naive:
            n = naive[key]
            parts.append(
                f"naive marching {fmt(n['render_ms'])} ms, {times_versus(n['render_ms'], ext['render_ms'])} it"
            )
        out.append(head + "; " + "; ".join(parts) + ".")
    return out


def noise_sentence(configs: pd.DataFrame, target_spread: float | None) -> str | None:
    """'This machine was noisy: ...' with the numbers, or None when most configurations met the spread rule and
    none had bimodal repeats."""
    if configs.empty:
        return None
    c = report_stats.noise_counts(configs)
    if c["met_spread"] * 2 >= c["configs"] and not c["bimodal"]:
        return None
    rule = f"IQR under {100 * target_spread:g} % of the median" if target_spread else "the spread rule"
    text = (
        f"This machine was noisy: {c['met_spread']} of {c['configs']} configurations reached {rule}; "
        f"{c['capped']} stopped on the time cap or the repeat limit instead"
    )
    if c["bimodal"]:
        text += (
            f", and {c['bimodal']} had bimodal repeats (slowest over fastest repeat above "
            f"{report_stats.BIMODAL_FACTOR:g}x, up to {fmt(c['worst_max_over_min'])}x)"
        )
    return (
        text + ". Medians are still comparable within this run (repeats are interleaved), but small differences "
        "are noise: see the error bars, the flags under each table and Timing statistics."
    )


def target_spread(rows: pd.DataFrame) -> float | None:
    """The spread rule of the run's timing policy (the first one stored), None when not recorded."""
    if "timing_policy" not in rows:
        return None
    policies = rows["timing_policy"].dropna().astype(str)
    return float(json.loads(policies.iloc[0])["target_spread"]) if len(policies) else None


def equality_line(configs: pd.DataFrame) -> str:
    """One sentence: how many range/vote images (configuration x view) equal naive bit for bit, and how many
    paper-mode configurations differ and by how many pixels at most. External references are not counted."""
    accel = configs[is_accelerated(configs)] if not configs.empty else configs
    if accel.empty:
        return "No accelerated images in these results."
    equal = accel["repeats_equal"] == accel["repeats_measured"]
    exact = accel["mode"].isin(["range", "vote"])
    n_exact, n_exact_equal = int(exact.sum()), int((exact & equal).sum())
    builders = sorted(set(accel.loc[exact, "builder"]))
    if n_exact and n_exact_equal == n_exact:
        text = (
            f"All {n_exact} range/vote configurations (every view) of {', '.join(builders)} give images "
            "bit-identical to naive marching"
        )
    elif n_exact:
        text = (
            f"{n_exact - n_exact_equal} of {n_exact} range/vote configurations DIFFER from naive marching "
            "(they must not: see Image equality)"
        )
    else:
        text = "No range/vote configurations in these results"
    paper = accel[accel["mode"] == "paper"]
    if len(paper):
        differ = paper[paper["repeats_equal"] < paper["repeats_measured"]]
        if len(differ):
            text += (
                f"; {len(differ)} of {len(paper)} paper-mode configurations differ "
                f"({fmt(differ['differing_pixels'].max())} px at most, max abs "
                f"{fmt(differ['max_abs_diff'].max())})"
            )
        else:
            text += f"; all {len(paper)} paper-mode configurations are bit-identical too"
    return text + "."


@section("Headline", "headline")
def headline_section(sec: Section, ctx: ReportContext) -> None:
    """Per dataset: who wins the frame and by how much against naive and the runner-up (or that naive is fastest);
    external references against our default render; the machine's noise; then the equality line."""
    winners = headline_winners(ctx.scenes)
    if not winners:
        sec.add(Paragraph("No accelerated configuration under the sparse preset: no frame to win.", note=True))
    for w in winners:
        sec.add(Paragraph(winner_sentence(w)))
    for sentence in external_sentences(ctx.scenes):
        sec.add(Paragraph(sentence))
    for sentence in unavailable_sentences(ctx.latest):
        sec.add(Paragraph(sentence, note=True))
    sec.add(Paragraph(equality_line(ctx.configs)))
    noise = noise_sentence(ctx.configs, target_spread(ctx.rows))
    if noise:
        sec.add(Paragraph(noise, note=True))
    sec.add(
        Paragraph(
            "Frame = build + render, sparse preset, each volume's main sampling setting, mean over views "
            "(Table 1 and the builder comparison have the details; Timing statistics the spread)."
        )
    )
