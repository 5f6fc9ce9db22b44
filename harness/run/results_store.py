"""The results store: one row per (configuration, repeat) in Parquet, appended run after run.

Layout under a store directory: ``results.parquet`` (the compacted rows) and
``results.parts/part-*.parquet`` (rows appended since the last compaction, each part written to a
temporary name and renamed into place, so an interrupted run keeps every part it finished).
Reading concatenates both. ``compact()`` folds the parts into ``results.parquet``. A lock file
serialises writers.

Crash safety: every row gets a unique ``row_id`` when appended, and every file carries in its
Parquet metadata a SHA-256 digest of its rows (``bvhbench.digest``); reading recomputes it, so
a flipped bit that Parquet decodes into other values is caught (CorruptResultsError, naming the
file). ``results.parquet`` also records the part names it folded in (``bvhbench.folded``), and
compaction commits with a single ``os.replace``: a crash after it leaves parts that reading
skips (they are named as folded) and the next compaction deletes. Reading also drops repeated
``row_id``s, so no sequence of crashes duplicates a row. Compaction never folds or deletes a
corrupt file; ``read(skip_corrupt=True)`` returns the rows of the good files.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
import time
import uuid
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from harness.run.result_row import upgrade_rows

RESULTS_FILE = "results.parquet"
PARTS_DIR = "results.parts"
LOCK_FILE = ".results.lock"
STATUS_OK = "ok"
STATUS_ERROR = "error"
# A configuration of an optional external reference whose software is not installed on the machine (VTK): recorded
# with the reason, shown as not available, never counted as a failure; like an error row it is measured again on the
# next run (measured_keys holds only ok rows).
STATUS_UNAVAILABLE = "unavailable"
ROW_ID = "row_id"
DIGEST_KEY = b"bvhbench.digest"
FOLDED_KEY = b"bvhbench.folded"


class CorruptResultsError(ValueError):
    """A results file that cannot be read, is not a results file, or fails its checksum."""

    def __init__(self, path: Path, problem: str):
        self.path = Path(path)
        super().__init__(f"{path}: {problem}")


def table_digest(table: pa.Table) -> str:
    """SHA-256 of an Arrow table's metadata (but the digest), column names, types, null masks and exact
    values (float bits included).

    Computed on the Arrow table, which Parquet round-trips exactly (pandas would turn a missing
    value into NaN on one side and None on the other).
    """
    digest = hashlib.sha256()
    meta = {k: v for k, v in (table.schema.metadata or {}).items() if k != DIGEST_KEY}
    for key in sorted(meta):  # the pandas column record and the folded-parts list
        digest.update(key + b"\0" + meta[key] + b"\0")
    for name, column in zip(table.column_names, table.columns):
        array = column.combine_chunks() if column.num_chunks != 1 else column.chunk(0)
        digest.update(f"{name}\0{array.type}\0{len(array)}\0".encode())
        digest.update(np.asarray(array.is_null()).tobytes())
        kind = array.type
        if pa.types.is_integer(kind) or pa.types.is_floating(kind) or pa.types.is_boolean(kind):
            filled = array.fill_null(False if pa.types.is_boolean(kind) else 0)
            digest.update(filled.to_numpy(zero_copy_only=False).tobytes())
        else:
            digest.update(repr(array.to_pylist()).encode())
    return digest.hexdigest()


def write_frame(frame: pd.DataFrame, path: Path, folded: list[str] | None = None) -> None:
    """Writes frame to path with its digest (and the folded part names) in the Parquet metadata, fsync'ed."""
    table = pa.Table.from_pandas(frame, preserve_index=False)
    meta = dict(table.schema.metadata or {})
    if folded is not None:
        meta[FOLDED_KEY] = json.dumps(folded).encode()
    table = table.replace_schema_metadata(meta)
    meta[DIGEST_KEY] = table_digest(table).encode()
    pq.write_table(table.replace_schema_metadata(meta), path)
    with open(path, "rb+") as f:
        os.fsync(f.fileno())


def read_frame(path: Path) -> tuple[pd.DataFrame, list[str]]:
    """(rows, folded part names) of one results file; CorruptResultsError if unreadable or its digest fails.

    A file without a digest (written before checksums existed) is read unverified.
    """
    try:
        table = pq.read_table(path)
        meta = table.schema.metadata or {}
        intact = DIGEST_KEY not in meta or table_digest(table) == meta[DIGEST_KEY].decode()
        frame = table.to_pandas()
    except Exception as err:  # noqa: BLE001 - damaged files surface through many pyarrow/pandas exception types
        raise CorruptResultsError(path, f"not a readable Parquet results file ({type(err).__name__}: {err})") from None
    if not intact:
        raise CorruptResultsError(path, "checksum mismatch: the file was changed or damaged after it was written")
    if len(frame) and "config_key" not in frame.columns:
        raise CorruptResultsError(path, "not a bvhbench results file (no config_key column)")
    try:
        folded = json.loads(meta.get(FOLDED_KEY, b"[]"))
    except ValueError:
        raise CorruptResultsError(path, "malformed folded-parts record") from None
    return frame, list(folded)


def _dedupe(frame: pd.DataFrame) -> pd.DataFrame:
    """Rows with a repeated row_id dropped (the first kept)."""
    if ROW_ID not in frame.columns:
        return frame
    ids = frame[ROW_ID]
    keep = ids.isna() | ~ids.duplicated(keep="first")
    return frame[keep].reset_index(drop=True) if not keep.all() else frame


def read_results(path: str | os.PathLike) -> pd.DataFrame:
    """Rows of a store directory, of a report directory holding one, or of a single .parquet file, under
    today's column names (harness.run.result_row.upgrade_rows)."""
    path = Path(path)
    if path.is_file():
        return upgrade_rows(_dedupe(read_frame(path)[0]))
    if path.is_dir():
        return ResultsStore(path).read()
    raise FileNotFoundError(f"no results at {path} (expected a .parquet file or a directory with {RESULTS_FILE})")


class ResultsStore:
    """Append-only Parquet rows in a directory (see the module docstring for the layout)."""

    def __init__(self, directory: str | os.PathLike):
        self.directory = Path(directory)
        self.skipped: list[CorruptResultsError] = []  # corrupt files passed over by the last read(skip_corrupt=True)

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

    def _load(self, skip_corrupt: bool) -> tuple[list[pd.DataFrame], list[Path], list[Path]]:
        """(frames, live part paths read, part paths already folded into results.parquet)."""
        self.skipped = []
        frames, folded = [], set()

        def attempt(path):
            try:
                return read_frame(path)
            except CorruptResultsError as err:
                if not skip_corrupt:
                    raise
                self.skipped.append(err)
                return None

        if self.results_path.is_file():
            got = attempt(self.results_path)
            if got is not None:
                frames.append(got[0])
                folded = set(got[1])
        live, stale = [], []
        for part in self.part_paths():
            if part.name in folded:
                stale.append(part)
                continue
            got = attempt(part)
            if got is not None:
                frames.append(got[0])
                live.append(part)
        return frames, live, stale

    def read(self, skip_corrupt: bool = False) -> pd.DataFrame:
        """Every stored row, each once (empty frame if none), under today's column names.

        A corrupt file raises CorruptResultsError naming it; with skip_corrupt its rows are left
        out and the error is kept in `self.skipped`.
        """
        frames = [f for f in self._load(skip_corrupt)[0] if len(f)]
        if not frames:
            return pd.DataFrame()
        frame = pd.concat(frames, ignore_index=True, sort=False) if len(frames) > 1 else frames[0]
        return upgrade_rows(_dedupe(frame))

    def append(self, rows: list[dict]) -> Path | None:
        """Writes rows as a new part (atomically); returns its path (None for no rows)."""
        if not rows:
            return None
        frame = pd.DataFrame(rows)
        if ROW_ID not in frame.columns:
            frame[ROW_ID] = [uuid.uuid4().hex for _ in range(len(frame))]
        with self._locked():
            self.parts_dir.mkdir(parents=True, exist_ok=True)
            name = f"part-{time.strftime('%Y%m%dT%H%M%S')}-{uuid.uuid4().hex[:8]}.parquet"
            final = self.parts_dir / name
            temp = self.parts_dir / f".{name}.tmp"
            try:
                write_frame(frame, temp)
                os.replace(temp, final)
            finally:
                temp.unlink(missing_ok=True)
        return final

    def remove_temporaries(self) -> list[Path]:
        """Deletes the temporary files of writes that never finished (a process killed before its rename:
        `.part-*.parquet.tmp`, `.results.parquet.tmp`); under the store's lock no live writer holds one.
        Returns the paths removed."""
        if not self.directory.is_dir():
            return []
        with self._locked():
            temps = [*self.parts_dir.glob(".part-*.parquet.tmp")] if self.parts_dir.is_dir() else []
            temps += [p for p in [self.directory / f".{RESULTS_FILE}.tmp"] if p.exists()]
            for temp in temps:
                temp.unlink(missing_ok=True)
        return temps

    def compact(self) -> Path | None:
        """Folds the parts into results.parquet (atomically) and removes them; returns the file."""
        if not self.part_paths():
            return self.results_path if self.results_path.is_file() else None
        with self._locked():
            frames, live, stale = self._load(skip_corrupt=False)
            if live:
                frames = [f for f in frames if len(f)]
                frame = _dedupe(pd.concat(frames, ignore_index=True, sort=False)) if frames else pd.DataFrame()
                temp = self.directory / f".{RESULTS_FILE}.tmp"
                try:
                    write_frame(frame, temp, folded=[p.name for p in live + stale])
                    os.replace(temp, self.results_path)  # the commit point: parts named inside are folded
                finally:
                    temp.unlink(missing_ok=True)
                _fsync_dir(self.directory)
            for part in live + stale:
                part.unlink(missing_ok=True)
            if self.parts_dir.is_dir() and not any(self.parts_dir.iterdir()):
                self.parts_dir.rmdir()
        return self.results_path

    def measured_keys(self, commit: str, machine_id: str) -> set[str]:
        """Configuration keys with successful rows from this commit on this machine."""
        frame = self.read()
        if frame.empty or "config_key" not in frame:
            return set()
        done = frame[(frame["status"] == STATUS_OK) & (frame["commit"] == commit) & (frame["machine_id"] == machine_id)]
        return set(done["config_key"])


def _fsync_dir(directory: Path) -> None:
    """fsync a directory so that a rename in it is durable."""
    fd = os.open(directory, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def latest_rows(frame: pd.DataFrame) -> pd.DataFrame:
    """For each configuration, only the rows of the latest run that measured it (errors included)."""
    if frame.empty:
        return frame
    last = frame.groupby("config_key")["measured_at"].transform("max")
    run_of_last = frame.loc[frame["measured_at"] == last, ["config_key", "run_id"]].drop_duplicates("config_key")
    merged = frame.merge(run_of_last, on=["config_key", "run_id"], how="inner")
    return merged.reset_index(drop=True)
