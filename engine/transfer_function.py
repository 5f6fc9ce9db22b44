"""Transfer functions: an RGBA table over a value domain, with the same lookup the engine uses."""

from __future__ import annotations

import math

import numpy as np

from . import _backend


def check_domain(domain, entries: int) -> tuple[float, float]:
    """(lo, hi) as floats if the domain survives float32 as the engine uses it, else a ValueError.

    The engine maps a value v to table position (v - lo) * scale with float32 lo and
    scale = (N - 1) / (hi - lo) rounded to float32: lo and hi must be finite in float32,
    distinct after rounding (lo32 < hi32), and the scale finite and normal.
    """
    try:
        lo, hi = (float(v) for v in domain)
    except (TypeError, ValueError):
        raise ValueError(f"transfer-function domain must be two numbers (lo, hi), got {domain!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi)) or not lo < hi:
        raise ValueError(f"transfer-function domain must be finite with lo < hi, got {domain!r}")
    with np.errstate(over="ignore"):
        lo32, hi32 = np.float32(lo), np.float32(hi)
        scale = np.float32((entries - 1) / (float(hi32) - float(lo32))) if hi32 > lo32 else np.float32(np.inf)
    if not (np.isfinite(lo32) and np.isfinite(hi32)):
        raise ValueError(f"transfer-function domain {domain!r} lies beyond the float32 range")
    if not lo32 < hi32:
        raise ValueError(
            f"transfer-function domain {domain!r} collapses to one value in float32 ({float(lo32)!r}); widen it"
        )
    if not (np.isfinite(scale) and scale >= np.finfo(np.float32).tiny):
        raise ValueError(
            f"transfer-function domain {domain!r} is too narrow or too wide for float32 "
            f"({entries} entries give scale {float(scale)!r})"
        )
    return lo, hi


class TransferFunction:
    """RGBA table (N >= 2 entries, values in [0, 1]) spread evenly over `domain`.

    Entry j sits at value lo + j*(hi-lo)/(N-1); values are clamped to the domain and
    interpolated linearly. Alpha is the opacity of one voxel of distance; renders correct it
    for their step once on the host (`opacity_corrected`).
    """

    def __init__(self, rgba_table, domain):
        table = np.asarray(rgba_table, dtype=np.float64)
        if table.ndim != 2 or table.shape[1] != 4:
            raise ValueError(f"transfer-function table must have shape (N, 4), got {table.shape}")
        if table.shape[0] < 2:
            raise ValueError("transfer-function table needs at least 2 entries")
        if not np.all(np.isfinite(table)):
            raise ValueError("transfer-function table has NaN or Inf entries")
        if table.min() < 0.0 or table.max() > 1.0:
            raise ValueError("transfer-function table entries must lie in [0, 1]")
        self._domain = check_domain(domain, table.shape[0])
        self._table = np.array(table, dtype=np.float32, order="C")
        self._table.setflags(write=False)

    @property
    def table(self) -> np.ndarray:
        """The (N, 4) float32 RGBA table (read-only)."""
        return self._table

    @property
    def domain(self) -> tuple[float, float]:
        """The value domain (lo, hi) the table spans."""
        return self._domain

    @classmethod
    def from_points(cls, points, domain, n: int = 256):
        """Piecewise-linear table from control points [(value, r, g, b, a), ...]."""
        pts = np.asarray(sorted(points), dtype=np.float64)
        values = np.linspace(domain[0], domain[1], n)
        table = np.stack([np.interp(values, pts[:, 0], pts[:, c]) for c in range(1, 5)], axis=1)
        return cls(table, domain)

    @property
    def size(self) -> int:
        """Number of table entries."""
        return self.table.shape[0]

    def opacity_corrected(self, step: float) -> np.ndarray:
        """Table with alpha' = 1 - (1 - alpha)^step (step in voxels), as the engine computes it."""
        out = self.table.copy()
        a = self.table[:, 3].astype(np.float64)
        out[:, 3] = np.where(a >= 1.0, 1.0, 1.0 - np.power(1.0 - a, float(step))).astype(np.float32)
        return out

    def preintegrated(self, step: float) -> tuple[np.ndarray, float, float]:
        """The engine's pre-integrated table for `step` (engine/include/bvh/render/preintegration.h):
        (N, N, 4) float32 premultiplied RGBA of the segment from entry i (row) to entry j, and the
        clear bounds (clear_through, clear_from): segments whose both table positions are at most
        clear_through, or both at least clear_from, have opacity 0."""
        lo, hi = self.domain
        records, through, after = _backend.core("cpu").segment_table(self.table, lo, hi, float(step))
        return np.array(records), float(through), float(after)

    def __repr__(self) -> str:
        return f"TransferFunction(n={self.size}, domain={self.domain})"
