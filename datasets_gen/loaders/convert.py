"""The dtype rule that turns any loaded scalar array into one the engine accepts (uint8, uint16, float32).

Rule (recorded in VolumeData.meta["conversion"] whenever it changes anything):
- uint8, uint16, float32: kept as they are.
- bool: uint8 (0 / 1).
- int8: uint8 if all values are >= 0; otherwise uint8 with offset = min (stored = value - min).
- other integers (int16, int32, int64, uint32, uint64): uint16 if all values lie in
  [0, 65535]; else uint16 with offset = min if max - min <= 65535 (stored = value - min,
  meta["value_offset"] = min so that value = stored + offset); else float32 (exact up to
  |value| = 2^24, rounded beyond, meta notes the precision loss).
- float16, float64: float32; a finite float64 value beyond the float32 range is an error
  (it would become inf). NaN and Inf are passed through: rejecting or replacing them is
  the engine's job.
- anything else (complex, object, strings): an error.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from datasets_gen.loaders.errors import VolumeFileError


def to_engine_dtype(array: np.ndarray, source: str) -> tuple[np.ndarray, dict[str, Any]]:
    """Apply the conversion rule; return a C-contiguous array and the conversion record ({} if unchanged)."""
    dtype = array.dtype
    if not dtype.isnative:
        array = array.astype(dtype.newbyteorder("="))
        dtype = array.dtype
    if dtype in (np.uint8, np.uint16, np.float32):
        return np.ascontiguousarray(array), {}
    if dtype == np.bool_:
        return np.ascontiguousarray(array, dtype=np.uint8), {"from": "bool", "to": "uint8"}
    if dtype.kind in "iu":
        return _convert_integers(array, source)
    if dtype.kind == "f":
        if array.size and dtype.itemsize > 4:
            finite = array[np.isfinite(array)]
            limit = np.finfo(np.float32).max
            if finite.size and (finite.max() > limit or finite.min() < -limit):
                raise VolumeFileError(source, f"{dtype} values exceed the float32 range (max |value| {limit:.3e})")
        return np.ascontiguousarray(array, dtype=np.float32), {"from": dtype.name, "to": "float32"}
    raise VolumeFileError(source, f"unsupported voxel dtype {dtype} (need an integer or floating-point scalar)")


def _convert_integers(array: np.ndarray, source: str) -> tuple[np.ndarray, dict[str, Any]]:
    """Integer arrays other than uint8/uint16: to uint8/uint16 (with an offset when needed) or float32."""
    target = np.uint8 if array.dtype.itemsize == 1 else np.uint16
    limit = int(np.iinfo(target).max)
    lo = int(array.min()) if array.size else 0
    hi = int(array.max()) if array.size else 0
    record: dict[str, Any] = {"from": array.dtype.name}
    if lo >= 0 and hi <= limit:
        record["to"] = np.dtype(target).name
        return np.ascontiguousarray(array, dtype=target), record
    if hi - lo <= limit:
        record.update({"to": np.dtype(target).name, "value_offset": lo})
        shifted = (array.astype(np.int64) - lo).astype(target)
        return np.ascontiguousarray(shifted), record
    record["to"] = "float32"
    if max(abs(lo), abs(hi)) > 2**24:
        record["precision_loss"] = "integers beyond 2^24 are rounded to the nearest float32"
    return np.ascontiguousarray(array, dtype=np.float32), record
