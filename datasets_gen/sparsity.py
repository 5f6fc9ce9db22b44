"""Fraction of non-empty bricks under a transfer function, by the engine's conservative `range` rule.

Bricks of brick_size^3 voxels tile the volume from voxel 0 (partial bricks at the far
faces). A brick's value range is the min/max over its voxels plus a one-voxel apron on
every side (clamped to the volume). With x = (v - lo) / (hi - lo) * (N - 1), the brick is
non-empty iff some table entry with alpha > 0 lies among indices
floor(xmin) - 1 .. floor(xmax) + 2, clamped to [0, N - 1]. The volume is processed in
z-slabs of bricks, so memory stays at a few slabs even for 1024^3 and larger volumes.

The engine's `range` classification is the rule; this streamed form exists because
datasets_gen sits below the engine and because a 2048^3 volume's statistics must not need
a second copy of it. tests/datasets/test_datasets_presets.py checks it against the engine,
brick for brick, on every preset.
"""

from __future__ import annotations

import numpy as np


def _block_reduce_with_apron(values: np.ndarray, axis: int, brick_size: int, reduce: np.ufunc) -> np.ndarray:
    """Reduce `values` along `axis` over each brick's planes plus the plane either side of it."""
    n = values.shape[axis]
    starts = np.arange(0, n, brick_size)
    blocks = reduce.reduceat(values, starts, axis=axis)
    if len(starts) > 1:
        before = np.take(values, starts[1:] - 1, axis=axis)
        after = np.take(values, starts[1:], axis=axis)
        head = [slice(None)] * values.ndim
        tail = [slice(None)] * values.ndim
        head[axis] = slice(1, None)
        tail[axis] = slice(None, -1)
        blocks[tuple(head)] = reduce(blocks[tuple(head)], before)
        blocks[tuple(tail)] = reduce(blocks[tuple(tail)], after)
    return blocks


def brick_value_ranges(array: np.ndarray, brick_size: int = 8, slab_bricks: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """Per-brick (min, max) over each brick plus its one-voxel apron: two arrays (nbz, nby, nbx)."""
    if array.ndim != 3:
        raise ValueError(f"volume must be 3-D, got shape {array.shape}")
    nz = array.shape[0]
    mins = []
    maxs = []
    slab_planes = brick_size * slab_bricks
    for z0 in range(0, nz, slab_planes):
        z1 = min(nz, z0 + slab_planes)
        lo = max(0, z0 - 1)
        hi = min(nz, z1 + 1)
        slab = np.asarray(array[lo:hi])
        for reduce, out in ((np.minimum, mins), (np.maximum, maxs)):
            planes = []
            for bz in range(z0, z1, brick_size):
                p0 = max(0, bz - 1) - lo
                p1 = min(nz, bz + brick_size + 1) - lo
                planes.append(reduce.reduce(slab[p0:p1], axis=0))
            stacked = np.stack(planes)
            stacked = _block_reduce_with_apron(stacked, 1, brick_size, reduce)
            out.append(_block_reduce_with_apron(stacked, 2, brick_size, reduce))
    return np.concatenate(mins), np.concatenate(maxs)


def nonempty_bricks(brick_min: np.ndarray, brick_max: np.ndarray, preset) -> np.ndarray:
    """Boolean mask of non-empty bricks from per-brick value ranges and a preset (table, domain)."""
    table = np.asarray(preset.table)
    lo, hi = (float(v) for v in preset.domain)
    entries = table.shape[0]
    visible = np.concatenate(([0], np.cumsum(table[:, 3] > 0)))

    def index(values: np.ndarray) -> np.ndarray:
        x = (values.astype(np.float64) - lo) / (hi - lo) * (entries - 1)
        return np.floor(np.clip(x, -4.0, entries + 4.0)).astype(np.int64)

    first = np.clip(index(brick_min) - 1, 0, entries - 1)
    last = np.clip(index(brick_max) + 2, 0, entries - 1)
    return visible[last + 1] - visible[first] > 0


def nonempty_brick_fraction(array: np.ndarray, preset, brick_size: int = 8) -> float:
    """Fraction of brick_size^3 bricks that the preset leaves non-empty (engine `range` rule)."""
    brick_min, brick_max = brick_value_ranges(array, brick_size)
    return float(nonempty_bricks(brick_min, brick_max, preset).mean())
