"""Results-store crash safety (issue 16, class 4): compaction killed at each step never duplicates
or loses a row, a flipped bit is caught by the checksum, a corrupt file names itself and the
good files stay readable."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from harness.run.results_store import CorruptResultsError, ResultsStore, read_results
from tests.helpers.rows import store_row as row
from tests.helpers import REPO_ROOT as ROOT


def filled_store(path: Path, parts: int = 3, per_part: int = 4) -> ResultsStore:
    store = ResultsStore(path)
    for p in range(parts):
        store.append([row(f"k{p}-{i}", "r1", i, 1.0 + p + i / 7) for i in range(per_part)])
    return store


# The compaction is killed (os._exit, no cleanup) at the n-th call of os.replace or Path.unlink.
CRASH = """
import os, sys, pathlib
from harness.run.results_store import ResultsStore
target, when = sys.argv[1], int(sys.argv[2])
calls = {"n": 0}
def crash_after(original):
    def wrapped(*args, **kwargs):
        result = original(*args, **kwargs)
        calls["n"] += 1
        if calls["n"] == when:
            os._exit(17)
        return result
    return wrapped
if target == "replace":
    os.replace = crash_after(os.replace)
else:
    pathlib.Path.unlink = crash_after(pathlib.Path.unlink)
ResultsStore(sys.argv[3]).compact()
"""


@pytest.mark.parametrize("target, when", [("replace", 1), ("unlink", 1), ("unlink", 2)])
def test_compaction_killed_midway_keeps_every_row_once(tmp_path, target, when):
    store = filled_store(tmp_path / "s")
    before = store.read().sort_values("row_id").reset_index(drop=True)
    assert len(before) == 12
    out = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(CRASH), target, str(when), str(store.directory)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 17, out.stderr
    after = store.read().sort_values("row_id").reset_index(drop=True)
    pd.testing.assert_frame_equal(after, before)
    store.compact()
    store.compact()  # idempotent
    assert store.part_paths() == []
    pd.testing.assert_frame_equal(store.read().sort_values("row_id").reset_index(drop=True), before)
    store.append([row("new", "r2", 0, 9.0)])
    store.compact()
    assert len(store.read()) == 13


def test_bit_flips_never_change_rows_silently(tmp_path):
    store = filled_store(tmp_path / "s")
    store.compact()
    clean = store.results_path.read_bytes()
    expect = store.read()
    rng = np.random.default_rng(16)
    caught = 0
    for _ in range(200):
        data = bytearray(clean)
        pos = int(rng.integers(len(data)))
        data[pos] ^= 1 << int(rng.integers(8))
        store.results_path.write_bytes(bytes(data))
        try:
            got = store.read()
        except CorruptResultsError as err:
            assert str(store.results_path) in str(err)
            caught += 1
            continue
        pd.testing.assert_frame_equal(got, expect)
    assert caught > 0


def test_corrupt_part_names_itself_and_good_parts_stay_readable(tmp_path):
    store = filled_store(tmp_path / "s")
    bad = store.part_paths()[1]
    bad.write_bytes(b"PAR1 this is not parquet")
    with pytest.raises(CorruptResultsError, match=bad.name):
        store.read()
    with pytest.raises(CorruptResultsError):
        store.compact()  # never folds or deletes around a corrupt part
    assert bad.exists() and len(store.part_paths()) == 3
    good = store.read(skip_corrupt=True)
    assert len(good) == 8 and [e.path for e in store.skipped] == [bad]


def test_foreign_parquet_is_refused(tmp_path):
    store = ResultsStore(tmp_path / "s")
    store.parts_dir.mkdir(parents=True)
    pd.DataFrame({"x": [1, 2]}).to_parquet(store.parts_dir / "part-foreign.parquet")
    with pytest.raises(CorruptResultsError, match="not a bvhbench results file"):
        store.read()
    with pytest.raises(CorruptResultsError, match="foreign"):
        read_results(store.parts_dir / "part-foreign.parquet")


def test_report_cli_on_a_corrupt_store_is_one_line_and_exit_2(tmp_path):
    store = filled_store(tmp_path / "s")
    store.compact()
    store.results_path.write_bytes(b"garbage")
    out = subprocess.run(
        [sys.executable, "-m", "harness.cli", "report", str(store.directory)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 2, out.stderr
    assert "Traceback" not in out.stderr and str(store.results_path) in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1


def test_run_cli_on_a_corrupt_store_is_one_line_and_exit_2(tmp_path):
    store = filled_store(tmp_path / "s")
    bad = store.part_paths()[0]
    bad.write_bytes(b"PAR1 damaged")
    suite = tmp_path / "s.toml"
    suite.write_text('name = "s"\n[axes]\ndataset = ["aneurism"]\nsize = [16]\nbuilder = ["naive"]\n')
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "harness.cli",
            "run",
            "--suite",
            str(suite),
            "--out",
            str(store.directory),
            "--no-progress",
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 2, out.stderr
    assert "Traceback" not in out.stderr and str(bad) in out.stderr
    assert bad.exists() and len(store.part_paths()) == 3  # nothing was folded or deleted
