"""The in-memory volume record that every generator and loader returns."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

SUPPORTED_DTYPES = (np.dtype(np.uint8), np.dtype(np.uint16), np.dtype(np.float32))


def check_request(name: str, size, dtype, out, min_size: int, dtypes: tuple[str, ...]) -> tuple[int, str]:
    """A generator's validated (size, dtype name): size at least `min_size`, dtype one of `dtypes`,
    and `out`, when given, a C-contiguous (size, size, size) array of that dtype (ValueError naming
    generator `name` otherwise)."""
    size = int(size)
    if size < min_size:
        raise ValueError(f"{name} size must be at least {min_size}, got {size}")
    dtype = np.dtype(dtype).name
    if dtype not in dtypes:
        raise ValueError(f"{name} dtype must be one of {dtypes}, got {dtype!r}")
    if out is not None and (out.shape != (size,) * 3 or out.dtype != np.dtype(dtype) or not out.flags.c_contiguous):
        raise ValueError(f"out must be a C-contiguous {(size,) * 3} {dtype} array, got {out.shape} {out.dtype}")
    return size, dtype


@dataclass
class VolumeData:
    """A scalar volume: C-contiguous array (nz, ny, nx), x fastest, with world-space placement.

    spacing is (sx, sy, sz) and origin is (ox, oy, oz), axis order x, y, z. The origin is
    the world position of the volume box's minimum corner (the outer corner of voxel
    (0, 0, 0), whose centre is at origin + spacing / 2), matching the engine's voxel space
    where voxel (i, j, k) has its centre at (i + 0.5, j + 0.5, k + 0.5).
    """

    array: np.ndarray
    spacing: tuple[float, float, float] = (1.0, 1.0, 1.0)
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
    name: str = ""
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.spacing = tuple(float(s) for s in self.spacing)
        self.origin = tuple(float(o) for o in self.origin)
        if len(self.spacing) != 3 or len(self.origin) != 3:
            raise ValueError("spacing and origin need three components (x, y, z)")
        if self.array.ndim != 3:
            raise ValueError(f"volume array must be 3-D (nz, ny, nx), got shape {self.array.shape}")
        if self.array.dtype not in SUPPORTED_DTYPES:
            raise ValueError(f"volume dtype must be uint8, uint16 or float32, got {self.array.dtype}")
        if not self.array.flags.c_contiguous:
            raise ValueError("volume array must be C-contiguous")
        if any(not np.isfinite(s) or s <= 0 for s in self.spacing):
            raise ValueError(f"spacing must be positive and finite, got {self.spacing}")

    @property
    def dims(self) -> tuple[int, int, int]:
        """Voxel counts (nx, ny, nz)."""
        nz, ny, nx = self.array.shape
        return (nx, ny, nz)

    @property
    def nbytes(self) -> int:
        """Size of the voxel array in bytes."""
        return int(self.array.nbytes)
