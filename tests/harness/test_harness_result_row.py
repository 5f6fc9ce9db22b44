"""The result row's schema: the runner writes the identity axes and machine fields it names, the counters come
out of a render under their row names, and a store written under an old counter name reads under the new one."""

from __future__ import annotations

import pandas as pd

import engine
from baselines import registry
from baselines.render_build import render_build
from engine.scenes import blobs, threshold_tf
from harness.run.machine_info import machine_info
from harness.run.result_row import (
    IDENTITY_AXES,
    MACHINE_FIELDS,
    MACHINE_ID,
    RENAMED_COLUMNS,
    RENDER_COUNTERS,
    SCENE_AXES,
    render_counters,
    upgrade_rows,
)
from harness.run.results_store import ResultsStore, read_results
from tests.helpers.rows import config, rows_of


def test_configuration_fields_are_the_identity_axes():
    assert tuple(config().fields()) == IDENTITY_AXES
    assert set(SCENE_AXES) < set(IDENTITY_AXES) and "builder" not in SCENE_AXES and "rot_x" in SCENE_AXES


def test_machine_info_writes_the_machine_fields():
    assert set(machine_info()) == set(MACHINE_FIELDS) | {MACHINE_ID}


def test_a_render_gives_every_counter_under_its_row_name(backend):
    volume = engine.Volume(blobs(), backend=backend)
    tf = threshold_tf()
    camera = engine.OrthoCamera.fit(volume, 16, 16)
    # PLOC renders by the ordered traversal, always (an LBVH's automatic path may take naive marching,
    # which tests no box)
    _, info = render_build(registry.build("ploc-r8", volume, tf), volume, tf, camera)
    row = render_counters(info)
    assert tuple(row) == RENDER_COUNTERS and row["box_tests"] > 0 and row["leaves_visited"] > 0
    assert row["rays"] == 16 * 16


def test_old_counter_names_read_under_the_new_ones(tmp_path):
    rows = pd.DataFrame(rows_of(config(), [1.0, 1.1], box_tests=[7, 7]))
    old = rows.rename(columns={"box_tests": "nodes_visited"})
    ResultsStore(tmp_path / "old").append(old.to_dict("records"))
    read = read_results(tmp_path / "old")
    assert "nodes_visited" not in read and list(read["box_tests"]) == [7, 7]
    both = rows.assign(nodes_visited=[7, 7])  # stores of the time wrote both names
    assert list(upgrade_rows(both).columns) == list(rows.columns)
    assert all(new not in RENAMED_COLUMNS for new in RENAMED_COLUMNS.values())


def test_stores_from_before_the_classification_axis_read_as_point_samples(tmp_path):
    rows = pd.DataFrame(rows_of(config(), [1.0, 1.1]))
    assert "classification" in rows
    old = rows.drop(columns=["classification"])
    ResultsStore(tmp_path / "old").append(old.to_dict("records"))
    read = read_results(tmp_path / "old")
    assert list(read["classification"]) == [engine.DEFAULT_CLASSIFICATION] * 2
    gaps = rows.assign(classification=[None, "preintegrated"])
    assert list(upgrade_rows(gaps)["classification"]) == [engine.DEFAULT_CLASSIFICATION, "preintegrated"]
