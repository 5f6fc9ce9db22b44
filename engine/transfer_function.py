"""Transfer functions: an RGBA table over a value domain, with the same lookup the engine uses."""
from __future__ import annotations

import numpy as np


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
        lo, hi = (float(v) for v in domain)
        if not (np.isfinite(lo) and np.isfinite(hi)) or not lo < hi:
            raise ValueError(f"transfer-function domain must be finite with lo < hi, got {domain!r}")
        self.table = np.ascontiguousarray(table, dtype=np.float32)
        self.table.setflags(write=False)
        self.domain = (lo, hi)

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

    def nonzero_alpha_range(self) -> tuple[float, float] | None:
        """Smallest and largest table value whose alpha is non-zero (None if all zero)."""
        idx = np.nonzero(self.table[:, 3] > 0)[0]
        if idx.size == 0:
            return None
        lo, hi = self.domain
        step = (hi - lo) / (self.size - 1)
        return lo + idx[0] * step, lo + idx[-1] * step

    def __repr__(self) -> str:
        return f"TransferFunction(n={self.size}, domain={self.domain})"
