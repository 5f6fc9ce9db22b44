"""Volume loaders and writers: raw + JSON sidecar, .npy, .nrrd/.nhdr, .vti (pyvista).

`load(path)` picks the reader from the extension and returns a VolumeData whose array is
uint8, uint16 or float32 (other dtypes are converted by the rule in loaders.convert).
Malformed input raises VolumeFileError, a ValueError naming the file and the problem.
"""

from __future__ import annotations

import os
from pathlib import Path

from datasets_gen.loaders.errors import VolumeFileError
from datasets_gen.loaders.npy import read_npy, write_npy
from datasets_gen.loaders.nrrd import read_nrrd, write_nrrd
from datasets_gen.loaders.raw import read_raw, write_raw
from datasets_gen.loaders.vti import read_vti, write_vti
from datasets_gen.volume import VolumeData

__all__ = [
    "VolumeFileError",
    "load",
    "save",
    "read_raw",
    "write_raw",
    "read_npy",
    "write_npy",
    "read_nrrd",
    "write_nrrd",
    "read_vti",
    "write_vti",
]


def load(path: str | os.PathLike, *, mmap: bool = False, array_name: str | None = None) -> VolumeData:
    """Load a volume file by extension (.raw/.bin/.dat with sidecar, .npy, .nrrd/.nhdr, .vti)."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix in (".nrrd", ".nhdr"):
        return read_nrrd(path)
    if suffix == ".vti":
        return read_vti(path, array_name=array_name)
    if not path.exists():
        raise VolumeFileError(path, "no such file")
    if not path.is_file():
        raise VolumeFileError(path, "not a regular file")
    if suffix == ".npy":
        return read_npy(path, mmap=mmap)
    if suffix in (".raw", ".bin", ".dat", ".vol", ""):
        return read_raw(path, mmap=mmap)
    raise VolumeFileError(
        path,
        f"unknown volume file extension {suffix!r} (expected .raw with a .json sidecar, .npy, .nrrd, .nhdr or .vti)",
    )


def save(path: str | os.PathLike, volume: VolumeData, **options) -> Path:
    """Write a volume in the format its extension names (.raw, .npy, .nrrd, .vti); options go to the writer."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".nrrd":
        return write_nrrd(path, volume, **options)
    if suffix == ".vti":
        return write_vti(path, volume, **options)
    if suffix == ".npy":
        write_npy(path, volume, **options)
        return path
    if suffix in (".raw", ".bin", ".dat", ".vol"):
        write_raw(path, volume, **options)
        return path
    raise ValueError(f"{path}: unknown volume file extension {suffix!r}")
