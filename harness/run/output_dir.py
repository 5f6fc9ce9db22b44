"""The output folder of `bvhbench run` and `bvhbench report`, checked before any measuring starts, and the one
line that a write failure mid-run (a full disk, a file system gone read-only) becomes."""

from __future__ import annotations

import errno
import os
import shutil
import tempfile
from pathlib import Path

# Free space the output folder must have before a run starts: a part, a few images and the report.
MIN_FREE_BYTES = 64 << 20
# What a run that stopped on a write error tells the user: the store keeps every finished part.
RESUME_HINT = "rows so far are kept; free space and run again to resume"


class OutputDirError(ValueError):
    """An output folder that cannot be used; the message is one line naming the folder and the reason."""


def check_output_dir(path: Path, min_free: int = MIN_FREE_BYTES) -> Path:
    """Checks that `path` is a writable directory with at least `min_free` bytes free, or that it can be
    created (its nearest existing ancestor is such a directory); creates nothing. Returns it, or raises
    OutputDirError."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise OutputDirError(f"--out {path}: is not a directory")
    existing = next(p for p in (path, *path.parents) if p.exists() or p == Path(p.anchor or "."))
    if not existing.is_dir():
        raise OutputDirError(f"--out {path}: {existing} is not a directory")
    try:
        with tempfile.NamedTemporaryFile(dir=existing, prefix=".write-check-"):
            pass
    except OSError as err:
        raise OutputDirError(f"--out {path}: cannot write in {existing} ({err.strerror or err})") from None
    free = shutil.disk_usage(existing).free
    if free < min_free:
        raise OutputDirError(
            f"--out {path}: only {free / 2**20:.1f} MiB free, at least {min_free / 2**20:.0f} MiB needed"
        )
    return path


def write_failure(err: OSError, out: Path) -> str:
    """One line for an OSError raised while a run wrote under `out`."""
    where = err.filename or out
    if err.errno == errno.ENOSPC:
        return f"no space left on the device of {where}: {RESUME_HINT}"
    reason = err.strerror or os.strerror(err.errno or 0)
    return f"cannot write {where} ({reason}): rows so far are kept; make it writable and run again to resume"
