"""Deposit of a simulated particle lattice onto a fine output grid, in z-slabs, with bounded memory.

Method: Lagrangian refinement of the particle distribution followed by cloud-in-cell
assignment. Each cell of the simulation's particle lattice (a cube of 8 neighbouring
particles in Lagrangian space) is filled with refine^3 tracer particles whose
displacements are trilinearly interpolated from its 8 corners, as in the Lagrangian
phase-space sheet density estimators of Abel, Hahn & Kaehler (2012) and Hahn & Angulo
(2016); the tracers are then assigned to the grid with the cloud-in-cell kernel (Hockney &
Eastwood 1988). Each cell's refinement follows its own stretched size, so tracers sit
about one voxel apart everywhere: the deposit stays smooth in voids and filaments while
halos stay sharp.

The grid is produced in slabs of z-planes: a slab only visits the lattice cells whose
corners' z-extent (plus the CIC footprint) reaches it, accumulates into a float32 slab
buffer of its own, maps it to the output dtype and writes it into the output array (a
memory-mapped file for large volumes). Slabs run in parallel, handed out one at a time to
whichever thread is free; every slab is summed by one thread in a fixed cell order, so the
result does not depend on the number of threads.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numba
import numpy as np

TRACER_SPACING = 1.0
MAX_REFINE_FACTOR = 2


@numba.njit(parallel=True, cache=True)
def cell_plane_ranges(
    displacement: np.ndarray, scale: float, max_refine: int, lo: np.ndarray, hi: np.ndarray, refine: np.ndarray
) -> None:
    """Per lattice cell: first and last output z-plane its tracers' CIC weights can touch (unwrapped), and its refinement.

    A cell gets ceil(scale) tracers per axis, raised to ceil(scale * cbrt(expansion)) (at
    most max_refine) where the cell has expanded (a void: the Jacobian determinant of its
    mean edge vectors exceeds scale^3), so tracers stay about one voxel apart there too.
    """
    nq = displacement.shape[1]
    base_refine = max(1, math.ceil(scale - 1e-9))
    for k in numba.prange(nq):
        for j in range(nq):
            for i in range(nq):
                zmin = 1e300
                zmax = -1e300
                edges = np.zeros((3, 3))
                for dk in range(2):
                    kk = (k + dk) % nq
                    for dj in range(2):
                        jj = (j + dj) % nq
                        for di in range(2):
                            ii = (i + di) % nq
                            z = (k + dk) * scale + displacement[2, kk, jj, ii]
                            zmin = min(zmin, z)
                            zmax = max(zmax, z)
                            for c in range(3):
                                d = displacement[c, kk, jj, ii]
                                edges[0, c] += d if di else -d
                                edges[1, c] += d if dj else -d
                                edges[2, c] += d if dk else -d
                lo[k, j, i] = math.floor(zmin - 0.5)
                hi[k, j, i] = math.floor(zmax - 0.5) + 1
                for e in range(3):
                    for c in range(3):
                        edges[e, c] = 0.25 * edges[e, c] + (scale if e == c else 0.0)
                volume = (
                    edges[0, 0] * (edges[1, 1] * edges[2, 2] - edges[1, 2] * edges[2, 1])
                    - edges[0, 1] * (edges[1, 0] * edges[2, 2] - edges[1, 2] * edges[2, 0])
                    + edges[0, 2] * (edges[1, 0] * edges[2, 1] - edges[1, 1] * edges[2, 0])
                )
                expansion = volume / (scale * scale * scale)
                r = base_refine
                if expansion > 1.0:
                    r = max(r, math.ceil(scale * expansion ** (1.0 / 3.0) / TRACER_SPACING - 1e-9))
                refine[k, j, i] = min(max_refine, r)


@numba.njit(cache=True, inline="always")
def _wrap_index(shifted: float, size: int) -> tuple[int, int, float]:
    """Periodic CIC indices (lower, upper) and upper weight of a coordinate shifted by +size (so it is positive)."""
    cell = int(shifted)
    frac = shifted - cell
    cell -= size
    if cell >= size:
        cell -= size
    elif cell < 0:
        cell += size
    upper = cell + 1
    if upper == size:
        upper = 0
    return cell, upper, frac


@numba.njit(cache=True, inline="always")
def _cell_corners(displacement, axis, k, j, i, k1, j1, i1, shift):
    """Displacement component `axis` at lattice cell (k, j, i)'s 8 corners plus `shift`, corner (dk, dj, di) at 4dk+2dj+di."""
    return (
        displacement[axis, k, j, i] + shift,
        displacement[axis, k, j, i1] + shift,
        displacement[axis, k, j1, i] + shift,
        displacement[axis, k, j1, i1] + shift,
        displacement[axis, k1, j, i] + shift,
        displacement[axis, k1, j, i1] + shift,
        displacement[axis, k1, j1, i] + shift,
        displacement[axis, k1, j1, i1] + shift,
    )


@numba.njit(cache=True, inline="always")
def _lerp_halves4(corners, v, w):
    """One trilinear step along the slowest axis: v * first half + w * second half of 8 corners (v = 1 - w)."""
    return (
        v * corners[0] + w * corners[4],
        v * corners[1] + w * corners[5],
        v * corners[2] + w * corners[6],
        v * corners[3] + w * corners[7],
    )


@numba.njit(cache=True, inline="always")
def _lerp_halves2(edges, v, w):
    """The next step along the middle axis: v * first half + w * second half of 4 edge values."""
    return v * edges[0] + w * edges[2], v * edges[1] + w * edges[3]


@numba.njit(cache=True)
def _deposit_slab(displacement, scale, cell_refine, size, z0, thickness, plane_lo, plane_hi, cell_mass, slab):
    """Accumulate the CIC weights of every tracer landing in planes [z0, z0 + thickness) into slab (thickness, size, size)."""
    nq = displacement.shape[1]
    z_last = z0 + thickness - 1
    for k in range(nq):
        for j in range(nq):
            for i in range(nq):
                lo = plane_lo[k, j, i]
                hi = plane_hi[k, j, i]
                if hi - lo + 1 < size:
                    lo_wrapped = lo % size
                    hi_wrapped = lo_wrapped + (hi - lo)
                    if not ((lo_wrapped <= z_last and hi_wrapped >= z0) or (hi_wrapped - size >= z0)):
                        continue
                refine = cell_refine[k, j, i]
                inv_refine = 1.0 / refine
                weight = cell_mass * inv_refine * inv_refine * inv_refine
                k1 = (k + 1) % nq
                j1 = (j + 1) % nq
                i1 = (i + 1) % nq
                # Corner displacements, shifted by whole box lengths so that the cell's first
                # corner lies in [0, size) and then by +size - 0.5 (positive, CIC-centred).
                shift_x = size - 0.5 - math.floor((i * scale + displacement[0, k, j, i]) / size) * size
                shift_y = size - 0.5 - math.floor((j * scale + displacement[1, k, j, i]) / size) * size
                shift_z = size - 0.5 - math.floor((k * scale + displacement[2, k, j, i]) / size) * size
                cx = _cell_corners(displacement, 0, k, j, i, k1, j1, i1, shift_x)
                cy = _cell_corners(displacement, 1, k, j, i, k1, j1, i1, shift_y)
                cz = _cell_corners(displacement, 2, k, j, i, k1, j1, i1, shift_z)
                for c in range(refine):
                    wz = (c + 0.5) * inv_refine
                    vz = 1.0 - wz
                    ex = _lerp_halves4(cx, vz, wz)
                    ey = _lerp_halves4(cy, vz, wz)
                    ez = _lerp_halves4(cz, vz, wz)
                    qz = (k + wz) * scale
                    for b in range(refine):
                        wy = (b + 0.5) * inv_refine
                        vy = 1.0 - wy
                        f0x, f1x = _lerp_halves2(ex, vy, wy)
                        f0y, f1y = _lerp_halves2(ey, vy, wy)
                        f0z, f1z = _lerp_halves2(ez, vy, wy)
                        qy = (j + wy) * scale
                        for a in range(refine):
                            wx = (a + 0.5) * inv_refine
                            vx = 1.0 - wx
                            kz0, kz1, fz = _wrap_index(qz + vx * f0z + wx * f1z, size)
                            l0 = kz0 - z0
                            l1 = kz1 - z0
                            in0 = 0 <= l0 < thickness
                            in1 = 0 <= l1 < thickness
                            if not (in0 or in1):
                                continue
                            ix0, ix1, fx = _wrap_index((i + wx) * scale + vx * f0x + wx * f1x, size)
                            iy0, iy1, fy = _wrap_index(qy + vx * f0y + wx * f1y, size)
                            gx = 1.0 - fx
                            gy = 1.0 - fy
                            if in0:
                                wgt = (1.0 - fz) * weight
                                slab[l0, iy0, ix0] += wgt * gy * gx
                                slab[l0, iy0, ix1] += wgt * gy * fx
                                slab[l0, iy1, ix0] += wgt * fy * gx
                                slab[l0, iy1, ix1] += wgt * fy * fx
                            if in1:
                                wgt = fz * weight
                                slab[l1, iy0, ix0] += wgt * gy * gx
                                slab[l1, iy0, ix1] += wgt * gy * fx
                                slab[l1, iy1, ix0] += wgt * fy * gx
                                slab[l1, iy1, ix1] += wgt * fy * fx


@numba.njit(parallel=True, cache=True)
def _deposit_slabs(
    displacement,
    scale,
    cell_refine,
    size,
    slab_starts,
    thickness,
    plane_lo,
    plane_hi,
    cell_mass,
    log_lo,
    log_hi,
    to_uint8,
    out,
):
    """Deposit and write the output planes of every slab in slab_starts (one slab per parallel iteration)."""
    for s in numba.prange(slab_starts.shape[0]):
        z0 = slab_starts[s]
        t = min(thickness, size - z0)
        slab = np.zeros((t, size, size), dtype=np.float32)
        _deposit_slab(displacement, scale, cell_refine, size, z0, t, plane_lo, plane_hi, cell_mass, slab)
        if to_uint8:
            gain = 255.0 / (log_hi - log_lo)
            for l in range(t):
                for y in range(size):
                    for x in range(size):
                        rho = slab[l, y, x]
                        value = 0.0
                        if rho > 0.0:
                            value = (math.log10(rho) - log_lo) * gain + 0.5
                            value = min(max(value, 0.0), 255.0)
                        out[z0 + l, y, x] = int(value)
        else:
            for l in range(t):
                for y in range(size):
                    for x in range(size):
                        out[z0 + l, y, x] = slab[l, y, x]


# Slabs per thread over the whole volume: 4 per batch of deposit_lattice, so that there are at
# least PROGRESS_STEPS batches and the progress bar advances in steps of a quarter or less.
PROGRESS_STEPS = 4


def slab_thickness(size: int, itemsize: int, threads: int) -> int:
    """Planes per slab: enough slabs to balance the threads and to report progress in
    PROGRESS_STEPS batches or more, buffers together within the output's own size."""
    budget = max(size**3 * itemsize, 256 * 2**20)
    by_memory = budget // (4 * size * size * max(threads, 1))
    by_balance = -(-size // (4 * PROGRESS_STEPS * max(threads, 1)))
    return int(max(1, min(64, by_memory, by_balance)))


def deposit_lattice(
    displacement: np.ndarray,
    out: np.ndarray,
    log_range: tuple[float, float] = (-1.0, 3.0),
    progress: Callable[[int], None] | None = None,
) -> None:
    """Fill out (size^3, uint8 or float32) with the mean-1 density of the displaced particle lattice.

    displacement: (3, nq, nq, nq) float64, components (x, y, z), in output voxel units, for
    the lattice particle whose Lagrangian position is (i, j, k) * size / nq. float32 output
    holds the density in units of the mean; uint8 output holds
    round(255 * (log10(density) - lo) / (hi - lo)) clamped to [0, 255], with 0 for empty voxels.
    `progress(planes)` is called as z-planes are completed.
    """
    size = out.shape[0]
    if out.shape != (size, size, size):
        raise ValueError(f"output must be a cube, got {out.shape}")
    if out.dtype not in (np.uint8, np.float32):
        raise ValueError(f"output dtype must be uint8 or float32, got {out.dtype}")
    nq = displacement.shape[1]
    scale = size / nq
    cell_mass = size**3 / float(nq) ** 3
    plane_lo = np.empty((nq, nq, nq), dtype=np.int64)
    plane_hi = np.empty((nq, nq, nq), dtype=np.int64)
    cell_refine = np.empty((nq, nq, nq), dtype=np.int64)
    displacement = np.ascontiguousarray(displacement, dtype=np.float64)
    cell_plane_ranges(
        displacement, scale, max(1, MAX_REFINE_FACTOR * math.ceil(scale)), plane_lo, plane_hi, cell_refine
    )
    threads = numba.get_num_threads()
    thickness = slab_thickness(size, out.dtype.itemsize, threads)
    starts = np.arange(0, size, thickness, dtype=np.int64)
    target = np.asarray(out)
    to_uint8 = out.dtype == np.uint8
    batch = 4 * max(1, threads)
    previous_chunksize = numba.get_parallel_chunksize()
    numba.set_parallel_chunksize(1)
    try:
        for first in range(0, len(starts), batch):
            batch_starts = starts[first : first + batch]
            _deposit_slabs(
                displacement,
                scale,
                cell_refine,
                size,
                batch_starts,
                thickness,
                plane_lo,
                plane_hi,
                cell_mass,
                float(log_range[0]),
                float(log_range[1]),
                to_uint8,
                target,
            )
            if progress is not None:
                progress(int(min(size, batch_starts[-1] + thickness) - batch_starts[0]))
    finally:
        numba.set_parallel_chunksize(previous_chunksize)
