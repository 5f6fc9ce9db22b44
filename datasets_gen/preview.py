"""Preview images: a maximum-intensity projection of a volume written as a PNG."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from PIL import Image


def maximum_intensity_projection(array: np.ndarray, axis: str = "z", slab: int = 64) -> np.ndarray:
    """Maximum over one axis ("x", "y" or "z") of an (nz, ny, nx) array, read in z-slabs (memory-mapped friendly)."""
    if axis not in ("x", "y", "z"):
        raise ValueError(f"axis must be 'x', 'y' or 'z', got {axis!r}")
    result = None
    for z0 in range(0, array.shape[0], slab):
        part = np.asarray(array[z0 : z0 + slab])
        if axis == "z":
            reduced = part.max(axis=0)
            result = reduced if result is None else np.maximum(result, reduced)
        else:
            reduced = part.max(axis=2 if axis == "x" else 1)
            result = reduced if result is None else np.concatenate([result, reduced])
    return result


def to_display(image: np.ndarray) -> np.ndarray:
    """uint8 display values: uint8 as is, others scaled to [0, 255] (log-scaled when positive and wide-ranging)."""
    if image.dtype == np.uint8:
        return image
    values = image.astype(np.float64)
    finite = values[np.isfinite(values)]
    if finite.size == 0:
        return np.zeros(image.shape, dtype=np.uint8)
    lo, hi = float(finite.min()), float(finite.max())
    if lo >= 0 and hi > 100 * max(lo, 1e-12):
        values = np.log10(np.maximum(values, hi * 1e-4))
        lo, hi = np.log10(hi * 1e-4), np.log10(hi)
    scaled = (values - lo) / ((hi - lo) or 1.0)
    return (np.clip(np.nan_to_num(scaled), 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)


def write_mip_png(array: np.ndarray, path: str | os.PathLike, axis: str = "z") -> Path:
    """Write the maximum-intensity projection along axis as a grey-scale PNG (image rows flipped so +y is up)."""
    path = Path(path)
    image = to_display(maximum_intensity_projection(array, axis))[::-1]
    Image.fromarray(np.ascontiguousarray(image)).save(path)
    return path
