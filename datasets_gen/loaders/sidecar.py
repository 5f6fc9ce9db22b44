"""Validation helpers shared by the loaders: three-component vectors, dims, dtype names, size limits,
geometry, regular files, and the guard that turns any stray exception into a VolumeFileError."""

from __future__ import annotations

import functools
import math
from pathlib import Path
from typing import Any

import numpy as np

from datasets_gen.loaders.errors import VolumeFileError

# Largest voxel array a loader allocates (bytes): 16 GiB, beyond any volume the engine takes.
MAX_VOLUME_BYTES = 2**34
RAW_DTYPES = ("uint8", "int8", "uint16", "int16", "uint32", "int32", "uint64", "int64", "float32", "float64")


def vector3(value: Any, path, field: str, positive: bool = False) -> tuple[float, float, float]:
    """A finite (x, y, z) triple from a JSON-like value, or a VolumeFileError naming the field."""
    if not isinstance(value, (list, tuple)) or len(value) != 3:
        raise VolumeFileError(path, f"field {field!r} must be a list of 3 numbers, got {value!r}")
    try:
        out = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        raise VolumeFileError(path, f"field {field!r} must be a list of 3 numbers, got {value!r}") from None
    if not all(math.isfinite(v) for v in out):
        raise VolumeFileError(path, f"field {field!r} must be finite, got {value!r}")
    if positive and not all(v > 0 for v in out):
        raise VolumeFileError(path, f"field {field!r} must be positive, got {value!r}")
    return out


def dims3(value: Any, path, field: str = "dims") -> tuple[int, int, int]:
    """Positive integer (nx, ny, nz) from a JSON-like value, or a VolumeFileError naming the field."""
    if (
        not isinstance(value, (list, tuple))
        or len(value) != 3
        or not all(isinstance(v, int) and not isinstance(v, bool) for v in value)
    ):
        raise VolumeFileError(path, f"field {field!r} must be 3 integers [nx, ny, nz], got {value!r}")
    if not all(v > 0 for v in value):
        raise VolumeFileError(path, f"field {field!r} must be positive, got {value!r}")
    return tuple(value)


def raw_dtype(value: Any, byte_order: str, path) -> np.dtype:
    """The numpy dtype for a sidecar dtype name and byte order ("little" | "big")."""
    if value not in RAW_DTYPES:
        raise VolumeFileError(path, f"field 'dtype' must be one of {', '.join(RAW_DTYPES)}, got {value!r}")
    if byte_order not in ("little", "big"):
        raise VolumeFileError(path, f"field 'byte_order' must be 'little' or 'big', got {byte_order!r}")
    return np.dtype(value).newbyteorder("<" if byte_order == "little" else ">")


def volume_bytes(path, shape, itemsize: int) -> int:
    """Bytes of a declared array (Python integers), or a VolumeFileError above MAX_VOLUME_BYTES."""
    total = itemsize
    for n in shape:
        total *= int(n)
    if total > MAX_VOLUME_BYTES:
        dims = "x".join(str(int(n)) for n in shape)
        raise VolumeFileError(
            path, f"declared size {dims} ({total} bytes) exceeds the loader limit of {MAX_VOLUME_BYTES} bytes"
        )
    return total


def check_geometry(path, spacing, origin) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """(spacing, origin) if spacing is positive and finite and origin finite, else a VolumeFileError."""
    spacing = tuple(float(v) for v in spacing)
    origin = tuple(float(v) for v in origin)
    if len(spacing) != 3 or not all(math.isfinite(v) and v > 0 for v in spacing):
        raise VolumeFileError(path, f"spacing must be 3 positive finite numbers, got {spacing}")
    if len(origin) != 3 or not all(math.isfinite(v) for v in origin):
        raise VolumeFileError(path, f"origin must be 3 finite numbers, got {origin}")
    return spacing, origin


def regular_file(path, what: str = "file") -> Path:
    """path if it names a regular file (not a directory, device or FIFO), else a VolumeFileError."""
    path = Path(path)
    if not path.exists():
        raise VolumeFileError(path, f"no such {what}")
    if not path.is_file():
        raise VolumeFileError(path, f"{what} is not a regular file")
    return path


def loader_errors(reader):
    """Decorator: any non-VolumeFileError failure while reading becomes a VolumeFileError naming the file."""

    @functools.wraps(reader)
    def guarded(path, *args, **kwargs):
        try:
            return reader(path, *args, **kwargs)
        except VolumeFileError:
            raise
        except MemoryError:
            raise VolumeFileError(path, "not enough memory for the declared size") from None
        except (
            ValueError,
            TypeError,
            OverflowError,
            KeyError,
            IndexError,
            EOFError,
            OSError,
            UnicodeError,
            RecursionError,
        ) as err:
            raise VolumeFileError(path, f"malformed file ({type(err).__name__}: {err})") from None

    return guarded
