"""Raw voxel files with a JSON sidecar.

The sidecar sits next to the data as `<file>.json` (e.g. `head.raw.json`) or, failing
that, `<file without extension>.json` (e.g. `head.json`). Fields:
- dims: [nx, ny, nz], required, positive integers (x varies fastest in the file);
- dtype: required, one of uint8, int8, uint16, int16, uint32, int32, uint64, int64,
  float32, float64 (wider types are converted by loaders.convert's rule);
- spacing: [sx, sy, sz], required, positive world units per voxel;
- origin: [ox, oy, oz], required, world position of the volume box's minimum corner
  (the outer corner of voxel 0, not its centre);
- byte_order: "little" (default) or "big";
- header_bytes: bytes to skip at the start of the file (default 0);
- name: optional dataset name.
The file must hold exactly header_bytes + nx*ny*nz*itemsize bytes.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from datasets_gen.loaders.convert import to_engine_dtype
from datasets_gen.loaders.errors import VolumeFileError
from datasets_gen.loaders.sidecar import dims3, loader_errors, raw_dtype, regular_file, vector3, volume_bytes
from datasets_gen.volume import VolumeData

REQUIRED_FIELDS = ("dims", "dtype", "spacing", "origin")


def sidecar_path(path: str | os.PathLike) -> Path:
    """The sidecar of a raw file: `<file>.json` if it exists, else `<stem>.json`."""
    path = Path(path)
    first = path.with_name(path.name + ".json")
    if first.exists():
        return first
    second = path.with_suffix(".json")
    return second if second.exists() else first


def read_sidecar(path: str | os.PathLike) -> dict:
    """Parse and validate the sidecar of a raw file; return its fields with defaults filled in."""
    side = sidecar_path(path)
    if not side.exists():
        raise VolumeFileError(path, f"raw file has no JSON sidecar (looked for {side.name})")
    if not side.is_file():
        raise VolumeFileError(side, "sidecar is not a regular file")
    try:
        fields = json.loads(side.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as err:
        raise VolumeFileError(side, f"sidecar is not valid JSON: {err}") from None
    if not isinstance(fields, dict):
        raise VolumeFileError(side, "sidecar must be a JSON object")
    missing = [f for f in REQUIRED_FIELDS if f not in fields]
    if missing:
        raise VolumeFileError(side, f"sidecar is missing required field(s): {', '.join(missing)}")
    header = fields.get("header_bytes", 0)
    if not isinstance(header, int) or isinstance(header, bool) or header < 0:
        raise VolumeFileError(side, f"field 'header_bytes' must be a non-negative integer, got {header!r}")
    return {
        "dims": dims3(fields["dims"], side),
        "dtype": raw_dtype(fields["dtype"], fields.get("byte_order", "little"), side),
        "spacing": vector3(fields["spacing"], side, "spacing", positive=True),
        "origin": vector3(fields["origin"], side, "origin"),
        "header_bytes": header,
        "name": str(fields.get("name", Path(path).stem)),
    }


@loader_errors
def read_raw(path: str | os.PathLike, mmap: bool = False) -> VolumeData:
    """Load a raw volume described by its JSON sidecar (mmap: map native uint8/uint16/float32 data read-only)."""
    path = regular_file(path)
    fields = read_sidecar(path)
    nx, ny, nz = fields["dims"]
    dtype = fields["dtype"]
    expected = volume_bytes(path, (nx, ny, nz), dtype.itemsize)
    try:
        actual = path.stat().st_size - fields["header_bytes"]
    except OSError as err:
        raise VolumeFileError(path, f"cannot read raw file: {err.strerror}") from None
    if actual < expected:
        raise VolumeFileError(
            path,
            f"truncated: dims {nx}x{ny}x{nz} {dtype.name} need {expected} bytes, "
            f"file holds {max(actual, 0)} after the header",
        )
    if actual > expected:
        raise VolumeFileError(
            path,
            f"size mismatch: dims {nx}x{ny}x{nz} {dtype.name} need {expected} bytes, "
            f"file holds {actual} (wrong dims or dtype?)",
        )
    if mmap and dtype.isnative and dtype in (np.uint8, np.uint16, np.float32):
        array = np.memmap(path, dtype=dtype, mode="r", offset=fields["header_bytes"], shape=(nz, ny, nx))
        array, conversion = np.asarray(array), {}
    else:
        with open(path, "rb") as f:
            f.seek(fields["header_bytes"])
            array = np.fromfile(f, dtype=dtype, count=nx * ny * nz).reshape(nz, ny, nx)
        array, conversion = to_engine_dtype(array, path)
    meta = {"source": str(path), "format": "raw"}
    if conversion:
        meta["conversion"] = conversion
    return VolumeData(array, fields["spacing"], fields["origin"], fields["name"], meta)


def write_raw(path: str | os.PathLike, volume: VolumeData, byte_order: str = "little") -> Path:
    """Write volume as raw bytes plus its `<file>.json` sidecar; return the sidecar path."""
    path = Path(path)
    dtype = volume.array.dtype.newbyteorder("<" if byte_order == "little" else ">")
    volume.array.astype(dtype, copy=False).tofile(path)
    nx, ny, nz = volume.dims
    sidecar = path.with_name(path.name + ".json")
    sidecar.write_text(
        json.dumps(
            {
                "dims": [nx, ny, nz],
                "dtype": volume.array.dtype.name,
                "spacing": list(volume.spacing),
                "origin": list(volume.origin),
                "byte_order": byte_order,
                "name": volume.name,
            },
            indent=2,
        )
    )
    return sidecar
