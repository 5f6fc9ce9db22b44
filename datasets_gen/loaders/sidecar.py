"""Validation helpers shared by the loaders: three-component vectors, dims, dtype names."""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from datasets_gen.loaders.errors import VolumeFileError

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
    if (not isinstance(value, (list, tuple)) or len(value) != 3
            or not all(isinstance(v, int) and not isinstance(v, bool) for v in value)):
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
