"""NumPy .npy volumes: a 3-D array (nz, ny, nx), x fastest; spacing and origin from an optional `<file>.json`
sidecar with fields spacing and origin (as for raw files), defaulting to 1 and 0."""
from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from datasets_gen.loaders.convert import to_engine_dtype
from datasets_gen.loaders.errors import VolumeFileError
from datasets_gen.loaders.sidecar import vector3
from datasets_gen.volume import VolumeData


def read_npy(path: str | os.PathLike, mmap: bool = False) -> VolumeData:
    """Load a .npy volume (mmap: memory-map it read-only when its dtype needs no conversion)."""
    path = Path(path)
    try:
        array = np.load(path, mmap_mode="r" if mmap else None, allow_pickle=False)
    except (OSError, ValueError, EOFError) as err:
        raise VolumeFileError(path, f"not a readable .npy file ({err})") from None
    if not isinstance(array, np.ndarray) or array.dtype.names is not None:
        raise VolumeFileError(path, "no scalar array: .npy holds a structured or non-array value")
    if array.ndim == 4 and array.shape[-1] == 1:
        array = array[..., 0]
    if array.ndim != 3:
        raise VolumeFileError(path, f"no scalar 3-D array: shape is {array.shape}, need (nz, ny, nx)")
    if array.dtype.kind not in "biuf":
        raise VolumeFileError(path, f"no scalar array: unsupported dtype {array.dtype}")
    if not array.flags.c_contiguous:
        array = np.ascontiguousarray(array)
    if isinstance(array, np.memmap) and array.dtype in (np.uint8, np.uint16, np.float32) and array.dtype.isnative:
        conversion = {}
    else:
        array, conversion = to_engine_dtype(np.asarray(array), path)
    spacing, origin, name = (1.0, 1.0, 1.0), (0.0, 0.0, 0.0), path.stem
    side = path.with_name(path.name + ".json")
    if side.exists():
        try:
            fields = json.loads(side.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
            raise VolumeFileError(side, f"sidecar is not valid JSON: {err}") from None
        if not isinstance(fields, dict):
            raise VolumeFileError(side, "sidecar must be a JSON object")
        if "dims" in fields and list(fields["dims"]) != [array.shape[2], array.shape[1], array.shape[0]]:
            raise VolumeFileError(side, f"sidecar dims {fields['dims']} do not match the array "
                                        f"(nx, ny, nz) = {array.shape[::-1]}")
        spacing = vector3(fields.get("spacing", spacing), side, "spacing", positive=True)
        origin = vector3(fields.get("origin", origin), side, "origin")
        name = str(fields.get("name", name))
    meta = {"source": str(path), "format": "npy"}
    if conversion:
        meta["conversion"] = conversion
    return VolumeData(array, spacing, origin, name, meta)


def write_npy(path: str | os.PathLike, volume: VolumeData) -> Path:
    """Write volume as .npy plus a `<file>.json` sidecar (dims, spacing, origin, name); return the sidecar path."""
    path = Path(path)
    np.save(path, volume.array, allow_pickle=False)
    nx, ny, nz = volume.dims
    sidecar = path.with_name(path.name + ".json")
    sidecar.write_text(json.dumps({"dims": [nx, ny, nz], "spacing": list(volume.spacing),
                                   "origin": list(volume.origin), "name": volume.name}, indent=2))
    return sidecar
