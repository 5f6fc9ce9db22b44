"""Transfer-function presets per dataset: "sparse" (the benchmarked scene), "dense" (no brick
empty: the paper's worst case) and "narrow" (a thin iso-like shell, for stress tests).

A preset is an RGBA table (N, 4) float32 in [0, 1], alpha being opacity per unit voxel
step, over a value domain (lo, hi): entry j sits at value lo + j * (hi - lo) / (N - 1),
values between entries interpolate linearly and values outside are clamped. Tables for
uint8 volumes have 256 entries over (0, 255), one per value. The n-body float32 volume
holds linear density (mean 1), so its tables sample the same log-density curves as the
uint8 ones over (0, 1000) with 4096 entries.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

PRESET_NAMES = ("sparse", "dense", "narrow")
DATASET_NAMES = ("nbody", "aneurism")

# Thresholds in uint8 value units (the n-body uint8 value is 255 * (log10(density) + 1) / 4).
NBODY_SPARSE_THRESHOLD = 120.0
NBODY_NARROW_BAND = (150.0, 153.0)
ANEURISM_SPARSE_THRESHOLD = 90.0
ANEURISM_NARROW_BAND = (120.0, 123.0)
DENSE_FLOOR_ALPHA = 0.004
NBODY_FLOAT_DOMAIN = (0.0, 1000.0)
NBODY_FLOAT_ENTRIES = 4096


@dataclass(frozen=True)
class TransferFunctionPreset:
    """An RGBA lookup table (N, 4) float32 over a value domain (lo, hi), with a name."""

    table: np.ndarray
    domain: tuple[float, float]
    name: str

    def entry_values(self) -> np.ndarray:
        """The value at which each table entry sits."""
        lo, hi = self.domain
        return lo + np.arange(self.table.shape[0]) * (hi - lo) / (self.table.shape[0] - 1)


def _colour_ramp(t: np.ndarray, stops: list[tuple[float, tuple[float, float, float]]]) -> np.ndarray:
    """Piecewise-linear RGB colours (len(t), 3) at positions t in [0, 1] through (position, rgb) stops."""
    positions = np.array([p for p, _ in stops])
    colours = np.array([c for _, c in stops])
    return np.stack([np.interp(t, positions, colours[:, c]) for c in range(3)], axis=1)


NBODY_COLOURS = [
    (0.0, (0.05, 0.02, 0.25)),
    (0.35, (0.55, 0.1, 0.55)),
    (0.6, (0.95, 0.45, 0.15)),
    (0.85, (1.0, 0.85, 0.4)),
    (1.0, (1.0, 1.0, 0.95)),
]
ANEURISM_COLOURS = [
    (0.0, (0.35, 0.05, 0.05)),
    (0.4, (0.8, 0.15, 0.1)),
    (0.75, (0.95, 0.7, 0.55)),
    (1.0, (1.0, 1.0, 1.0)),
]


def _rgba_over_values(
    values: np.ndarray, preset_name: str, threshold: float, band: tuple[float, float], colours, peak_alpha: float
) -> np.ndarray:
    """RGBA rows for uint8-scale values (may be non-integer; -inf allowed) under one preset."""
    v = np.clip(values, 0.0, 255.0)
    rgba = np.zeros((len(values), 4))
    rgba[:, :3] = _colour_ramp(v / 255.0, colours)
    if preset_name == "narrow":
        rgba[:, 3] = np.where((values >= band[0]) & (values <= band[1]), peak_alpha, 0.0)
        return rgba
    ramp = np.clip((v - threshold) / (255.0 - threshold), 0.0, 1.0)
    alpha = np.where(values >= threshold, 0.02 + (peak_alpha - 0.02) * ramp**1.5, 0.0)
    if preset_name == "dense":
        alpha = np.maximum(alpha, DENSE_FLOOR_ALPHA)
    rgba[:, 3] = alpha
    return rgba


def _nbody_value_of_density(density: np.ndarray) -> np.ndarray:
    """The uint8-scale value (unclamped, -inf for zero) of a linear n-body density."""
    with np.errstate(divide="ignore"):
        return 255.0 * (np.log10(density) + 1.0) / 4.0


def get(dataset_name: str, preset_name: str, dtype: str = "uint8") -> TransferFunctionPreset:
    """The named preset ("sparse" | "dense" | "narrow") for a dataset ("nbody" | "aneurism") and volume dtype."""
    if dataset_name not in DATASET_NAMES:
        raise ValueError(f"no presets for dataset {dataset_name!r}; known: {DATASET_NAMES}")
    if preset_name not in PRESET_NAMES:
        raise ValueError(f"unknown preset {preset_name!r}; known: {PRESET_NAMES}")
    dtype = np.dtype(dtype).name
    if dtype not in ("uint8", "float32"):
        raise ValueError(f"presets exist for uint8 and float32 volumes, not {dtype!r}")
    if dataset_name == "nbody":
        threshold, band, colours, peak = NBODY_SPARSE_THRESHOLD, NBODY_NARROW_BAND, NBODY_COLOURS, 0.35
    else:
        threshold, band, colours, peak = ANEURISM_SPARSE_THRESHOLD, ANEURISM_NARROW_BAND, ANEURISM_COLOURS, 0.6
    if dataset_name == "nbody" and dtype == "float32":
        domain = NBODY_FLOAT_DOMAIN
        densities = np.linspace(domain[0], domain[1], NBODY_FLOAT_ENTRIES)
        values = _nbody_value_of_density(densities)
    else:
        domain = (0.0, 255.0)
        values = np.arange(256, dtype=np.float64)
    table = _rgba_over_values(values, preset_name, threshold, band, colours, peak).astype(np.float32)
    return TransferFunctionPreset(table, domain, f"{dataset_name}-{preset_name}")
