"""The results store: one row per (configuration, repeat) in Parquet, appended run after run.

Layout under a store directory: ``results.parquet`` (the compacted rows) and
``results.parts/part-*.parquet`` (rows appended since the last compaction, each part written to a
temporary name and renamed into place, so an interrupted run keeps every part it finished).
Reading concatenates both. ``compact()`` folds the parts into ``results.parquet``. A lock file
serialises writers.
"""
from __future__ import annotations

import fcntl
import os
import time
import uuid
from contextlib import contextmanager
from pathlib import Path

import pandas as pd

RESULTS_FILE = "results.parquet"
PARTS_DIR = "results.parts"
LOCK_FILE = ".results.lock"
STATUS_OK = "ok"
STATUS_ERROR = "error"


def read_results(path: str | os.PathLike) -> pd.DataFrame:
    """Rows of a store directory, of a report directory holding one, or of a single .parquet file."""
    path = Path(path)
    if path.is_file():
        return pd.read_parquet(path)
    if path.is_dir():
        return ResultsStore(path).read()
    raise FileNotFoundError(f"no results at {path} (expected a .parquet file or a directory with {RESULTS_FILE})")


class ResultsStore:
    """Append-only Parquet rows in a directory (see the module docstring for the layout)."""

    def __init__(self, directory: str | os.PathLike):
        self.directory = Path(directory)

    @property
    def results_path(self) -> Path:
        """The compacted results file."""
        return self.directory / RESULTS_FILE

    @property
    def parts_dir(self) -> Path:
        """Where appended parts wait for compaction."""
        return self.directory / PARTS_DIR

    def part_paths(self) -> list[Path]:
        """Appended part files, oldest first."""
        if not self.parts_dir.is_dir():
            return []
        return sorted(self.parts_dir.glob("part-*.parquet"))

    def exists(self) -> bool:
        """Whether the store holds any rows file."""
        return self.results_path.is_file() or bool(self.part_paths())

    @contextmanager
    def _locked(self):
        """Exclusive lock on the store for the duration of a write."""
        self.directory.mkdir(parents=True, exist_ok=True)
        with open(self.directory / LOCK_FILE, "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            try:
                yield
            finally:
                fcntl.flock(lock, fcntl.LOCK_UN)

    def read(self) -> pd.DataFrame:
        """Every stored row (empty frame if none)."""
        frames = []
        if self.results_path.is_file():
            frames.append(pd.read_parquet(self.results_path))
        frames.extend(pd.read_parquet(p) for p in self.part_paths())
        frames = [f for f in frames if len(f)]
        if not frames:
            return pd.DataFrame()
        return pd.concat(frames, ignore_index=True, sort=False) if len(frames) > 1 else frames[0]

    def append(self, rows: list[dict]) -> Path | None:
        """Writes rows as a new part (atomically); returns its path (None for no rows)."""
        if not rows:
            return None
        frame = pd.DataFrame(rows)
        with self._locked():
            self.parts_dir.mkdir(parents=True, exist_ok=True)
            name = f"part-{time.strftime('%Y%m%dT%H%M%S')}-{uuid.uuid4().hex[:8]}.parquet"
            final = self.parts_dir / name
            temp = self.parts_dir / f".{name}.tmp"
            frame.to_parquet(temp, index=False)
            os.replace(temp, final)
        return final

    def compact(self) -> Path | None:
        """Folds the parts into results.parquet (atomically) and removes them; returns the file."""
        if not self.part_paths():
            return self.results_path if self.results_path.is_file() else None
        with self._locked():
            parts = self.part_paths()
            if not parts:
                return self.results_path if self.results_path.is_file() else None
            frame = self.read()
            temp = self.directory / f".{RESULTS_FILE}.tmp"
            frame.to_parquet(temp, index=False)
            os.replace(temp, self.results_path)
            for part in parts:
                part.unlink()
            if not any(self.parts_dir.iterdir()):
                self.parts_dir.rmdir()
        return self.results_path

    def measured_keys(self, commit: str, machine_id: str) -> set[str]:
        """Configuration keys with successful rows from this commit on this machine."""
        frame = self.read()
        if frame.empty or "config_key" not in frame:
            return set()
        done = frame[(frame["status"] == STATUS_OK) & (frame["commit"] == commit) & (frame["machine_id"] == machine_id)]
        return set(done["config_key"])


def latest_rows(frame: pd.DataFrame) -> pd.DataFrame:
    """For each configuration, only the rows of the latest run that measured it (errors included)."""
    if frame.empty:
        return frame
    last = frame.groupby("config_key")["measured_at"].transform("max")
    run_of_last = frame.loc[frame["measured_at"] == last, ["config_key", "run_id"]].drop_duplicates("config_key")
    merged = frame.merge(run_of_last, on=["config_key", "run_id"], how="inner")
    return merged.reset_index(drop=True)
