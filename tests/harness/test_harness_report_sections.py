"""Report sections on synthetic rows (fixed values): the headline when naive is fastest, external reference rows
shown apart, the noise summary, the traversed tree's statistics, flags as footnotes, one style per builder, log
whiskers clipped, section registration and the accuracy study's provenance."""

from __future__ import annotations

import dataclasses
import json
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from harness.report.accuracy_figures import series_label
from harness.report.builder_style import BUILDER_STYLES, builder_style
from harness.report.counters import tree_quality
from harness.report.document import Paragraph, Section, Table, to_markdown
from harness.report.external_reference import PSNR_VS_NAIVE, VTK_FIXED_POINT
from harness.report.figures import clipped_whiskers
from harness.report.footnotes import Footnotes
from harness.report.formatting import builder_mode
from harness.report.provenance import age_against_run
from harness.report.sections import SECTIONS, section
from harness.report.sections.registry import needing
from harness.report.sections.headline import DEFAULT_SHAPE, equality_line, headline_winners, winner_sentence
from harness.report.sections.phases import phase_cell
from harness.report.sections.table1 import frame_vs_fastest
from harness.report.summaries import config_summary, scene_summary
from harness.report.writer import build_document
from tests.helpers.rows import config, frame, rows_of


def _scenes(rows):
    configs = config_summary(rows)
    return configs, scene_summary(configs, rows)


def _section(doc, anchor):
    return next(s for s in doc.sections if s.anchor == anchor)


def test_headline_says_when_naive_marching_is_fastest():
    rows = frame(rows_of(config("naive", None), [1.5] * 3), rows_of(config("lbvh", "range"), [1.8] * 3))
    _, scenes = _scenes(rows)
    (w,) = headline_winners(scenes)
    assert w["naive_fastest"]
    text = winner_sentence(w)
    assert text.startswith("nbody 64x64x64 (cpu): naive marching is fastest at 1.50 ms per frame")
    assert "wins" not in text and "lbvh/range at 1.80 ms, is 1.20x slower than naive" in text


def test_an_external_reference_is_neither_an_accelerator_nor_unequal(tmp_path):
    naive = rows_of(config("naive", None), [30.0] * 3)
    ours = rows_of(config("lbvh", "range"), [10.0] * 3, tree_shape=[DEFAULT_SHAPE] * 3)
    vtk = rows_of(config(VTK_FIXED_POINT, None), [20.0] * 3, image_equal=[False] * 3, **{PSNR_VS_NAIVE: [41.5] * 3})
    rows = frame(naive, ours, vtk)
    configs, scenes = _scenes(rows)
    assert equality_line(configs).startswith("All 1 range/vote configurations (every view) of lbvh give images")
    assert [w["winner"] for w in headline_winners(scenes)] == ["lbvh/range"]
    doc, _ = build_document(rows, tmp_path)
    headline = [b.text for b in _section(doc, "headline").blocks if isinstance(b, Paragraph)]
    (line,) = [t for t in headline if VTK_FIXED_POINT in t]
    assert "PSNR 41.5 dB against our naive image" in line and "our default render (lbvh/range" in line
    assert "9 ms, 2x faster than it" in line  # render = 0.9 x frame in the synthetic rows
    equality = [b for b in _section(doc, "equality").blocks if isinstance(b, Table)]
    assert [r[4] for r in equality[0].rows] == ["lbvh"]
    assert equality[1].rows[0][4] == VTK_FIXED_POINT and equality[1].rows[0][7] == "41.5"


def test_the_noise_summary_counts_capped_and_bimodal_configurations(tmp_path):
    quiet = frame(rows_of(config("naive", None), [2.0] * 3), rows_of(config("lbvh", "range"), [1.0] * 3))
    doc, _ = build_document(quiet, tmp_path / "quiet")
    assert "This machine was noisy" not in to_markdown(doc)
    noisy = frame(
        rows_of(config("naive", None), [2.0, 2.0, 2.1], stop_reason="time_cap"),
        rows_of(config("lbvh", "range"), [1.0, 1.2, 8.0], stop_reason="max_repeats"),
    )
    doc, _ = build_document(noisy, tmp_path / "noisy")
    (note,) = [b.text for b in _section(doc, "headline").blocks if "noisy" in getattr(b, "text", "")]
    assert note.startswith("This machine was noisy: 0 of 2 configurations reached the spread rule; 2 stopped")
    assert "1 had bimodal repeats" in note and "up to 8x" in note


def test_tree_statistics_are_those_of_the_traversed_tree():
    binary = {"width": 2, "nodes": 2461, "leaves": 1231, "max_depth": 15, "sah_cost": 13.9}
    wide = {**binary, "width": 8, "wide_nodes": 36, "wide_leaves": 133, "wide_max_depth": 3, "wide_sah_cost": 7.5}
    assert tree_quality(binary) == {"nodes": 2461, "leaves": 1231, "max_depth": 15, "sah_cost": 13.9}
    assert tree_quality(wide) == {"nodes": 36, "leaves": 133, "max_depth": 3, "sah_cost": 7.5}
    older = {k: v for k, v in wide.items() if k not in ("wide_max_depth", "wide_sah_cost")}
    assert np.isnan(tree_quality(older)["sah_cost"]) and tree_quality(older)["nodes"] == 36


def test_flags_are_numbered_footnotes():
    notes = Footnotes()
    assert [notes.mark(t) for t in ("cap 3/3", "", "bimodal: sort 31x", "cap 3/3")] == ["[1]", "", "[2]", "[1]"]
    assert notes.paragraph().text == "Flags: [1] cap 3/3; [2] bimodal: sort 31x."
    assert Footnotes().paragraph() is None


def test_paper_mode_is_not_ranked_against_the_fastest_exact_frame():
    rows = frame(
        rows_of(config("lbvh", "range"), [10.0] * 3),
        rows_of(config("lbvh", "vote"), [12.0] * 3),
        rows_of(config("lbvh", "paper"), [9.0] * 3, image_equal=[False] * 3),
    )
    _, scenes = _scenes(rows)
    versus = frame_vs_fastest(scenes)
    assert sorted(versus.values()) == ["fastest", "inexact, x0.900", "x1.20"]


def test_a_cpu_phase_fused_into_another_says_so():
    row = {"backend": "cpu", "build_ms": 1.0, "phase_refit_ms": 3e-5, "phase_sort_ms": 0.4}
    assert phase_cell(row, "refit") == "in split" and phase_cell(row, "sort") == "0.400"
    assert phase_cell({**row, "backend": "cuda"}, "refit") == "0.0000300"


def test_every_builder_has_its_own_colour_and_marker():
    assert len(set(BUILDER_STYLES.values())) == len(BUILDER_STYLES) - 1  # embree is embree-recast's registry name
    assert builder_style("lbvh/vote") == builder_style("lbvh")
    assert builder_style("some-new-builder") == builder_style("some-new-builder/range")


def test_log_whiskers_stop_at_the_axis_floor():
    lower, upper = clipped_whiskers(np.array([0.517, 4.0, np.nan]), np.array([1.0, 1.0, 1.0]), floor=0.25)
    assert lower[0] == pytest.approx(0.267) and lower[1] == 1.0 and lower[2] == 0.0
    assert list(upper[:2]) == [1.0, 1.0]


def test_sections_are_registered_once_in_report_order():
    anchors = [s.anchor for s in SECTIONS]
    assert anchors[0] == "headline" and anchors[-1] == "machine" and len(set(anchors)) == len(anchors)
    with pytest.raises(ValueError, match="registered twice"):
        section("Headline again", "headline")(lambda sec, ctx: None)


def test_a_section_needing_a_stored_column_notes_its_absence():
    calls = []
    write = needing(lambda sec, ctx: calls.append(sec), "render_png", "No renders stored.")
    empty = Section("Gallery", "gallery")
    write(empty, SimpleNamespace(configs=pd.DataFrame({"size": [16]})))
    assert calls == [] and empty.blocks == [Paragraph("No renders stored.", note=True)]
    write(Section("Gallery", "gallery"), SimpleNamespace(configs=pd.DataFrame({"render_png": ["a.png"]})))
    assert len(calls) == 1
    with pytest.raises(ValueError, match="says nothing"):
        section("Leaves again", "leaves-again", needs="tree_npz")


def test_a_study_file_says_whether_it_is_from_the_run(tmp_path):
    study = tmp_path / "stability.json"
    (tmp_path / "meta.json").write_text(json.dumps({"commit": "abc123", "dirty": False}))
    assert age_against_run(study, "abc123", "regen") == "From this run's commit abc123."
    older = age_against_run(study, "def456", "regen")
    assert older.startswith("Not from this run: measured at commit abc123") and older.endswith("`regen`.")
    (tmp_path / "meta.json").unlink()
    assert age_against_run(study, "def456", "regen").startswith("Not from this run: its commit is not recorded")


def test_a_sweep_row_with_a_mode_field_is_drawn_as_builder_and_mode():
    assert series_label({"builder": "lbvh", "mode": "vote"}) == "lbvh/vote"
    assert series_label({"builder": "lbvh/range", "mode": "range"}) == "lbvh/range"
    assert series_label({"builder": "naive", "mode": None}) == "naive"


def test_the_headline_compares_point_classified_rows_and_labels_the_others():
    pre = dict(classification="preintegrated")
    rows = frame(
        rows_of(config("naive", None), [30.0] * 3),
        rows_of(config("lbvh", "range"), [10.0] * 3),
        rows_of(dataclasses.replace(config("naive", None), **pre), [40.0] * 3),
        rows_of(dataclasses.replace(config("lbvh", "range"), **pre), [5.0] * 3),
    )
    _, scenes = _scenes(rows)
    (w,) = headline_winners(scenes)
    assert (w["winner"], w["frame_ms"], w["naive_ms"]) == ("lbvh/range", 10.0, 30.0)
    labels = sorted(builder_mode(r) for _, r in scenes.iterrows())
    assert labels == ["lbvh/range", "lbvh/range, pre-integrated", "naive", "naive, pre-integrated"]
