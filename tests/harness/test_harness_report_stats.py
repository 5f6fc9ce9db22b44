"""Report statistics: error bars include the spread between views; median, IQR, min and repeats per scene;
configurations stopped on a cap and bimodal repeats are flagged (synthetic rows, fixed values)."""

from __future__ import annotations

import pandas as pd
import pytest

from harness.report.document import Paragraph, Table, to_markdown
from harness.report.sections.headline import equality_line, headline_winners
from harness.report.stats import bimodal_timings, flags, max_over_min
from harness.report.summaries import config_summary, scene_summary
from harness.report.writer import build_document
from tests.helpers.rows import config, frame, rows_of


def _scenes(rows):
    configs = config_summary(rows)
    return configs, scene_summary(configs, rows[rows["status"] == "ok"])


def test_error_bar_includes_the_spread_between_views():
    """Three views with steady repeats but medians 176, 476 and 343 ms: the pooled IQR is large, not ~0."""
    views = [
        rows_of(config(rotation=(0, r, 0)), [m, m * 1.001, m * 0.999]) for r, m in ((0, 176), (30, 476), (60, 343))
    ]
    configs, scenes = _scenes(frame(*views))
    (scene,) = scenes.itertuples()
    assert configs["frame_ms_iqr"].max() < 1.0  # within one view the repeats agree
    assert scene.frame_ms == pytest.approx((176 + 476 + 343) / 3, rel=1e-3)  # mean of the view medians
    assert scene.frame_ms_iqr > 100  # all nine repeats pooled: the views' spread is in the error bar
    assert scene.frame_ms_min == pytest.approx(176 * 0.999)
    assert scene.frame_ms_n == 9 and scene.views == 3
    assert (scene.frame_ms_view_lo, scene.frame_ms_view_hi) == (pytest.approx(176), pytest.approx(476))


def test_capped_views_and_bimodal_repeats_are_flagged():
    stalled = rows_of(
        config(rotation=(0, 0, 0)),
        [1.0, 1.0, 1.0],
        stop_reason="time_cap",
        phase_sort_ms=[0.2, 0.21, 9.0],
        phase_split_ms=[0.01, 0.01, 0.001],
    )
    fine = rows_of(
        config(rotation=(0, 30, 0)), [1.0, 1.0, 1.0], phase_sort_ms=[0.2, 0.2, 0.21], phase_split_ms=[0.01, 0.01, 0.01]
    )
    configs, scenes = _scenes(frame(stalled, fine))
    by_rotation = configs.set_index("rot_y")["bimodal"]
    assert by_rotation[0.0] == "sort 45x" and by_rotation[30.0] == ""  # split's microseconds are not judged
    (scene,) = scenes.to_dict("records")
    assert scene["capped_views"] == 1
    assert flags(scene) == "cap 1/2; bimodal: sort 45x"


def test_max_over_min_ignores_skipped_phases_and_microsecond_noise():
    assert max_over_min(pd.Series([0.0, 2.0, 4.0])) == pytest.approx(2.0)  # a 0 ms (skipped) repeat is left out
    assert max_over_min(pd.Series([0.006, 0.05])) != max_over_min(pd.Series([0.006, 0.05]))  # nan: all < 0.1 ms
    assert bimodal_timings(pd.DataFrame({"frame_ms": [1.0, 6.0]}), ["frame_ms"]) == "frame_ms 6x"
    assert bimodal_timings(pd.DataFrame({"frame_ms": [1.0, 4.0]}), ["frame_ms"]) == ""


def test_timing_section_lists_median_iqr_min_repeats_and_the_bimodal_configuration(tmp_path):
    stalled = rows_of(config(builder="lbvh", rotation=(0, 0, 0)), [1.0, 1.2, 8.0], stop_reason="max_repeats")
    naive = rows_of(config(builder="naive", mode=None), [2.0, 2.0, 2.0])
    doc, _ = build_document(frame(stalled, naive), tmp_path)
    timing = next(s for s in doc.sections if s.anchor == "timing")
    tables = [b for b in timing.blocks if isinstance(b, Table)]
    per_scene, bimodal = tables
    notes = [b.text for b in timing.blocks if isinstance(b, Paragraph) and b.text.startswith("Flags: ")]
    assert per_scene.columns[9:14] == [
        "repeats",
        "frame ms (mean of view medians)",
        "IQR (all repeats)",
        "min",
        "view medians",
    ]
    lbvh = next(r for r in per_scene.rows if r[4] == "lbvh")
    assert (
        lbvh[9:13] == ["3", "1.20", "3.50", "1"]
        and lbvh[-1] == "[1]"
        and notes == ["Flags: [1] cap 1/1; bimodal: build_ms 8x, frame_ms 8x, render_ms 8x."]
    )
    assert [r[4] for r in bimodal.rows] == ["lbvh"]
    assert "bimodal" in to_markdown(doc)


def test_headline_names_the_winner_its_margins_and_the_equality_line(tmp_path):
    naive = rows_of(config("naive", None), [30.0, 30.0, 30.0])
    lbvh = rows_of(config("lbvh", "range"), [10.0, 10.0, 10.0])
    embree = rows_of(config("embree", "range"), [12.5, 12.5, 12.5])
    paper = rows_of(
        config("lbvh", "paper"),
        [9.0, 9.0, 9.0],
        image_equal=[False] * 3,
        differing_pixels=[3, 4, 4],
        max_abs_diff=[0.01, 0.02, 0.02],
    )
    rows = frame(naive, lbvh, embree, paper)
    configs, scenes = _scenes(rows)
    (w,) = headline_winners(scenes)
    assert (w["winner"], w["frame_ms"], w["naive_ms"]) == ("lbvh/range", 10.0, 30.0)
    # paper mode is faster here but not exact: it can neither win nor be the runner-up
    assert (w["runner_up"], w["runner_up_ms"], w["tie"]) == ("embree/range", 12.5, False)
    assert equality_line(configs) == (
        "All 2 range/vote configurations (every view) of embree, lbvh give images "
        "bit-identical to naive marching; 1 of 1 paper-mode configurations differ "
        "(4 px at most, max abs 0.0200)."
    )
    doc, _ = build_document(rows, tmp_path)
    assert doc.sections[0].anchor == "headline"
    text = to_markdown(doc)
    assert (
        "nbody 64x64x64 (cpu): lbvh/range wins the frame at 10 ms, 3x faster than naive (30 ms) and 1.25x ahead "
        "of the runner-up embree/range (12.5 ms)." in text
    )
