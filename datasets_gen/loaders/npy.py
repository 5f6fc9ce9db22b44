"""NumPy .npy volumes: a 3-D array (nz, ny, nx), x fastest; spacing and origin from an optional `<file>.json`
sidecar with fields spacing and origin (as for raw files), defaulting to 1 and 0."""

from __future__ import annotations

import json
import os
import tokenize
from pathlib import Path

import numpy as np

from datasets_gen.loaders.convert import to_engine_dtype
from datasets_gen.loaders.errors import VolumeFileError
from datasets_gen.loaders.sidecar import check_geometry, dims3, loader_errors, regular_file, vector3, volume_bytes
from datasets_gen.volume import VolumeData


def read_header(f) -> tuple[tuple[int, ...], bool, np.dtype]:
    """(shape, fortran order, dtype) of the .npy file open at its start in `f`; ValueError for
    anything unreadable (numpy's header parser can also raise SyntaxError, TypeError, EOFError and
    tokenize.TokenError on corrupt headers; they are all turned into ValueError here)."""
    try:
        version = np.lib.format.read_magic(f)
        if version == (1, 0):
            return np.lib.format.read_array_header_1_0(f)
        if version == (2, 0):
            return np.lib.format.read_array_header_2_0(f)
    except (ValueError, EOFError, SyntaxError, TypeError, tokenize.TokenError) as err:
        raise ValueError(str(err)) from None
    raise ValueError(f"unsupported .npy format version {version}")


def _check_header(path: Path) -> None:
    """Reads the .npy header and checks shape, dtype and file size before anything is allocated."""
    with open(path, "rb") as f:
        try:
            header = read_header(f)
        except (ValueError, OSError) as err:
            raise VolumeFileError(path, f"not a readable .npy file ({err})") from None
        shape, fortran, dtype = header
        offset = f.tell()
    if dtype.hasobject or dtype.names is not None:
        raise VolumeFileError(path, f"no scalar array: unsupported dtype {dtype}")
    if not (len(shape) == 3 or (len(shape) == 4 and shape[-1] == 1)):
        raise VolumeFileError(path, f"no scalar 3-D array: shape is {tuple(shape)}, need (nz, ny, nx)")
    if any(n <= 0 for n in shape):
        raise VolumeFileError(path, f"shape {tuple(shape)} has an empty axis")
    expected = offset + volume_bytes(path, shape, dtype.itemsize)
    actual = path.stat().st_size
    if actual != expected:
        raise VolumeFileError(
            path,
            f"{'truncated' if actual < expected else 'size mismatch'}: header shape "
            f"{tuple(shape)} {dtype} needs {expected} bytes, file holds {actual}",
        )


@loader_errors
def read_npy(path: str | os.PathLike, mmap: bool = False) -> VolumeData:
    """Load a .npy volume (mmap: memory-map it read-only when its dtype needs no conversion)."""
    path = regular_file(path)
    _check_header(path)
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
        if "dims" in fields and list(dims3(fields["dims"], side)) != [array.shape[2], array.shape[1], array.shape[0]]:
            raise VolumeFileError(
                side, f"sidecar dims {fields['dims']} do not match the array (nx, ny, nz) = {array.shape[::-1]}"
            )
        spacing = vector3(fields.get("spacing", spacing), side, "spacing", positive=True)
        origin = vector3(fields.get("origin", origin), side, "origin")
        name = str(fields.get("name", name))
    spacing, origin = check_geometry(side, spacing, origin)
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
    sidecar.write_text(
        json.dumps(
            {"dims": [nx, ny, nz], "spacing": list(volume.spacing), "origin": list(volume.origin), "name": volume.name},
            indent=2,
        )
    )
    return sidecar
