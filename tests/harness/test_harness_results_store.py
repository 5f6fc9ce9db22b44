"""Results store (Parquet parts, compaction, skip keys, latest rows)."""

from __future__ import annotations

import pandas as pd
import pytest

from harness.run.results_store import ResultsStore, latest_rows, read_results
from tests.helpers.rows import store_row as row


def test_append_read_compact_and_runs_append(tmp_path):
    store = ResultsStore(tmp_path / "r")
    assert not store.exists() and store.read().empty
    store.append([row("a", "r1", 0, 1.0), row("a", "r1", 1, 1.1)])
    store.append([row("b", "r1", 0, 2.0)])
    assert len(store.part_paths()) == 2 and len(store.read()) == 3
    store.compact()
    assert store.part_paths() == [] and store.results_path.is_file()
    store.append([row("a", "r2", 0, 5.0, at="2026-01-02T00:00:00")])
    frame = read_results(tmp_path / "r")
    assert len(frame) == 4 and set(frame["run_id"]) == {"r1", "r2"}
    assert len(read_results(store.results_path)) == 3  # a single file reads alone
    with pytest.raises(FileNotFoundError):
        read_results(tmp_path / "missing")


def test_measured_keys_need_same_commit_machine_and_success(tmp_path):
    store = ResultsStore(tmp_path)
    store.append(
        [
            row("a", "r1", 0, 1.0),
            row("b", "r1", 0, 1.0, commit="c0"),
            row("c", "r1", 0, 1.0, machine="m2"),
            row("d", "r1", 0, float("nan"), status="error"),
        ]
    )
    assert store.measured_keys("c1", "m1") == {"a"}


def test_latest_rows_keep_only_the_last_run_of_each_configuration():
    frame = pd.DataFrame(
        [
            row("a", "r1", 0, 1.0),
            row("a", "r1", 1, 1.0),
            row("a", "r2", 0, 3.0, at="2026-02-01"),
            row("b", "r1", 0, 7.0),
        ]
    )
    latest = latest_rows(frame)
    assert sorted(zip(latest["config_key"], latest["run_id"])) == [("a", "r2"), ("b", "r1")]
