"""GPU (CuPy) deposit of the simulated particle lattice: deposit.py's algorithm, deterministic run to run.

Method: the same Lagrangian refinement and cloud-in-cell assignment as deposit.py. Each
lattice cell is filled with refine^3 tracers trilinearly interpolated from its 8 corner
particles (the Lagrangian phase-space sheet of Abel, Hahn & Kaehler 2012), and each tracer
is assigned to the grid with the cloud-in-cell kernel (Hockney & Eastwood 1988). The
per-cell refinement and z-plane ranges come from deposit.cell_plane_ranges (numba, on the
CPU) and are uploaded; the CUDA kernel in kernels/deposit_tracers.cu (one thread per lattice
cell and tracer z-layer) computes the same tracer positions in the same double arithmetic
(compiled with --fmad=false) and scatters their CIC weights.

Determinism: every CIC contribution, in units of the mean density, is rounded to the
nearest multiple of a fixed-point unit 2^-e and added with an integer atomicAdd (64-bit
words and e = 32 by default; 32-bit words with e = 18 on request). Integer addition is
associative and commutative, so each voxel's sum, and so the output, is the same bit for
bit whatever order the GPU runs the threads in. Overflow is detected exactly: addends are
non-negative, so a voxel's partial sums only grow and the one addition that takes its true
total past the word's maximum sees old + add > max in any order. The kernel then sets a flag
and the whole deposit is redone with the next, coarser unit, so the unit used (and the
result) depends only on the data, not on the slab split or the thread order.

Agreement with deposit.py: the CPU sums float32 in a fixed order, the GPU sums exact
integers, so the two differ by the CPU's float32 rounding (about 1e-5 relative) plus at most
half a unit per contribution (2^-33 of the mean density with the default 64-bit words);
uint8 values differ by 1 where a density sits on a bin edge (a few voxels in a million).

Memory: the accumulation grid (8 or 4 bytes a voxel) and the output are processed in
z-slabs of equal thickness sized to the free GPU memory (all planes in one slab when they
fit); tracers whose CIC planes fall outside a slab are skipped, as in deposit.py.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from datasets_gen.deposit import MAX_REFINE_FACTOR, cell_plane_ranges

KERNEL_SOURCE = Path(__file__).resolve().parent / "kernels" / "deposit_tracers.cu"
KERNEL_OPTIONS = ("--fmad=false",)
UNIT_EXPONENTS = {64: (32, 24, 16), 32: (18, 12, 6)}
DEVICES = ("cpu", "gpu", "auto")
GPU_AUTO_MIN_SIZE = 512
BLOCK_THREADS = 256
MAX_GRID_BLOCKS = 2**31 - 1
MEMORY_RESERVE_BYTES = 2**30
MEMORY_RESERVE_FRACTION = 0.05
OUTPUT_DTYPES = ("uint8", "float32")
_KERNEL_NAMES = (
    "deposit_tracers_u64",
    "deposit_tracers_u32",
    "counts_u64_to_float32",
    "counts_u32_to_float32",
    "counts_u64_to_uint8",
    "counts_u32_to_uint8",
)


def gpu_available() -> bool:
    """Whether CuPy imports and sees at least one CUDA device."""
    try:
        # CuPy is optional (a CUDA GPU only): imported on first use, so the CPU deposit runs without it
        import cupy
    except Exception:
        return False
    try:
        return cupy.cuda.runtime.getDeviceCount() > 0
    except Exception:
        return False


def require_gpu() -> None:
    """Raise RuntimeError, saying what is missing, unless CuPy and a CUDA device are here."""
    try:
        # CuPy is optional (a CUDA GPU only): imported on first use, so the CPU deposit runs without it
        import cupy  # noqa: F401
    except Exception as err:
        raise RuntimeError(
            f"device='gpu' needs CuPy and a CUDA GPU, but CuPy does not import ({err}); use device='cpu' (or 'auto')"
        ) from None
    if not gpu_available():
        raise RuntimeError("device='gpu' needs a CUDA GPU, but CuPy sees none; use device='cpu' (or 'auto')")


def resolve_device(device: str, size: int) -> str:
    """'cpu' or 'gpu' for a requested device; 'auto' takes the GPU if one is usable and size >= GPU_AUTO_MIN_SIZE."""
    if device not in DEVICES:
        raise ValueError(f"device must be one of {DEVICES}, got {device!r}")
    if device == "auto":
        return "gpu" if int(size) >= GPU_AUTO_MIN_SIZE and gpu_available() else "cpu"
    return device


@functools.cache
def _kernels() -> dict[str, Any]:
    """The CuPy RawKernels of kernels/deposit_tracers.cu, by name (compiled by NVRTC on first launch, disk-cached)."""
    # CuPy is optional (a CUDA GPU only): imported on first use, so the CPU deposit runs without it
    import cupy

    source = KERNEL_SOURCE.read_text()
    return {name: cupy.RawKernel(source, name, options=KERNEL_OPTIONS) for name in _KERNEL_NAMES}


def _check_inputs(displacement: np.ndarray, size: int, dtype: str) -> str:
    """Validate the deposit's inputs; return the normalised output dtype name."""
    if displacement.ndim != 4 or displacement.shape[0] != 3 or len(set(displacement.shape[1:])) != 1:
        raise ValueError(f"displacement must have shape (3, nq, nq, nq), got {displacement.shape}")
    if size < 1:
        raise ValueError(f"size must be positive, got {size}")
    try:
        name = np.dtype(dtype).name
    except TypeError:
        name = str(dtype)
    if name not in OUTPUT_DTYPES:
        raise ValueError(f"output dtype must be uint8 or float32, got {dtype!r}")
    return name


def _unit_exponents(accumulator_bits: int, unit_exponents: tuple[int, ...] | None) -> tuple[int, ...]:
    """The fixed-point unit exponents to try in order (finest first) for this word size."""
    if accumulator_bits not in UNIT_EXPONENTS:
        raise ValueError(f"accumulator_bits must be 64 or 32, got {accumulator_bits}")
    exponents = UNIT_EXPONENTS[accumulator_bits] if unit_exponents is None else tuple(int(e) for e in unit_exponents)
    if not exponents:
        raise ValueError("unit_exponents must not be empty")
    return exponents


def _slab_planes(size: int, bytes_per_plane: int, max_slab_planes: int | None) -> int:
    """Planes per slab: equal slabs, as few as fit in free GPU memory less a reserve (and at most max_slab_planes)."""
    # CuPy is optional (a CUDA GPU only): imported on first use, so the CPU deposit runs without it
    import cupy

    free, total = cupy.cuda.runtime.memGetInfo()
    free += cupy.get_default_memory_pool().free_bytes()
    budget = free - max(MEMORY_RESERVE_BYTES, int(MEMORY_RESERVE_FRACTION * total))
    planes = min(size, budget // bytes_per_plane)
    if max_slab_planes is not None:
        planes = min(planes, int(max_slab_planes))
    if planes < 1:
        raise MemoryError(
            f"GPU deposit: {free / 2**30:.1f} GiB free, a {size}^2 plane needs {bytes_per_plane / 2**30:.2f} GiB"
        )
    slabs = -(-size // planes)
    return -(-size // slabs)


def _launch_blocks(threads: int) -> int:
    """Blocks of BLOCK_THREADS for a grid-stride kernel over this many threads."""
    return int(max(1, min(-(-threads // BLOCK_THREADS), MAX_GRID_BLOCKS)))


class _Options(NamedTuple):
    """The keyword options of a GPU deposit (deposit_lattice_gpu), the unit exponents resolved."""

    accumulator_bits: int
    unit_exponents: tuple[int, ...]
    max_slab_planes: int | None
    info: dict[str, Any] | None


def _options(
    accumulator_bits: int,
    unit_exponents: tuple[int, ...] | None,
    max_slab_planes: int | None,
    info: dict[str, Any] | None,
) -> _Options:
    """The options of one deposit; unit_exponents None: those of UNIT_EXPONENTS for the word."""
    return _Options(accumulator_bits, _unit_exponents(accumulator_bits, unit_exponents), max_slab_planes, info)


def _deposit(
    displacement: np.ndarray,
    size: int,
    dtype: str,
    log_range: tuple[float, float],
    progress: Callable[[float], None] | None,
    options: _Options,
    out_device: Any,
    out_host: np.ndarray | None,
) -> None:
    """Fill out_device (cupy) or out_host (numpy) slab by slab, redoing everything with a coarser unit on overflow."""
    accumulator_bits, unit_exponents, max_slab_planes, info = options
    # CuPy is optional (a CUDA GPU only): imported on first use, so the CPU deposit runs without it
    import cupy

    kernels = _kernels()
    nq = displacement.shape[1]
    scale = size / nq
    cell_mass = size**3 / float(nq) ** 3
    max_refine = max(1, MAX_REFINE_FACTOR * math.ceil(scale))
    displacement = np.ascontiguousarray(displacement, dtype=np.float64)
    plane_lo = np.empty((nq, nq, nq), dtype=np.int64)
    plane_hi = np.empty((nq, nq, nq), dtype=np.int64)
    cell_refine = np.empty((nq, nq, nq), dtype=np.int64)
    cell_plane_ranges(displacement, scale, max_refine, plane_lo, plane_hi, cell_refine)
    d_displacement = cupy.asarray(displacement)
    d_plane_lo = cupy.asarray(plane_lo)
    d_plane_hi = cupy.asarray(plane_hi)
    d_refine = cupy.asarray(cell_refine.astype(np.int32))
    word = np.dtype(np.uint64 if accumulator_bits == 64 else np.uint32)
    itemsize = np.dtype(dtype).itemsize
    bytes_per_plane = size * size * (word.itemsize + (itemsize if out_host is not None else 0))
    planes = _slab_planes(size, bytes_per_plane, max_slab_planes)
    accumulator = cupy.empty(planes * size * size, dtype=word)
    staging = cupy.empty(planes * size * size, dtype=dtype) if out_host is not None else None
    overflow = cupy.zeros(1, dtype=np.uint32)
    deposit_kernel = kernels[f"deposit_tracers_u{accumulator_bits}"]
    map_kernel = kernels[f"counts_u{accumulator_bits}_to_{dtype}"]
    deposit_blocks = _launch_blocks(max_refine * nq**3)
    log_lo = float(log_range[0])
    gain = 255.0 / (float(log_range[1]) - log_lo)
    reported = 0.0
    for attempt, exponent in enumerate(unit_exponents, start=1):
        unit = math.ldexp(1.0, -exponent)
        overflowed = False
        for z0 in range(0, size, planes):
            thickness = min(planes, size - z0)
            count = thickness * size * size
            slab = accumulator[:count]
            slab.fill(0)
            deposit_kernel(
                (deposit_blocks,),
                (BLOCK_THREADS,),
                (
                    d_displacement,
                    d_refine,
                    d_plane_lo,
                    d_plane_hi,
                    np.int32(nq),
                    np.float64(scale),
                    np.int32(max_refine),
                    np.int64(size),
                    np.int64(z0),
                    np.int64(thickness),
                    np.float64(cell_mass),
                    np.float64(math.ldexp(1.0, exponent)),
                    slab,
                    overflow,
                ),
            )
            if int(overflow.get()[0]) != 0:
                overflowed = True
                break
            target = out_device[z0 : z0 + thickness].reshape(count) if out_host is None else staging[:count]
            map_args = (slab, target, np.int64(count), np.float64(unit))
            if dtype == "uint8":
                map_args += (np.float64(log_lo), np.float64(gain))
            map_kernel((_launch_blocks(count),), (BLOCK_THREADS,), map_args)
            if out_host is not None:
                target.reshape(thickness, size, size).get(out=out_host[z0 : z0 + thickness])
            else:
                cupy.cuda.get_current_stream().synchronize()
            fraction = (z0 + thickness) / size
            if progress is not None and fraction > reported:
                reported = fraction
                progress(fraction)
        if not overflowed:
            if info is not None:
                info.update(
                    {
                        "accumulator_bits": accumulator_bits,
                        "unit_exponent": exponent,
                        "attempts": attempt,
                        "slab_planes": planes,
                        "slabs": -(-size // planes),
                    }
                )
            return
        overflow.fill(0)
    raise RuntimeError(
        f"GPU deposit: some voxel overflows {accumulator_bits}-bit words even with the coarsest "
        f"unit 2^-{unit_exponents[-1]}"
    )


def _free_pools() -> None:
    """Return CuPy's cached (unused) device and pinned blocks to the driver."""
    # CuPy is optional (a CUDA GPU only): imported on first use, so the CPU deposit runs without it
    import cupy

    cupy.get_default_memory_pool().free_all_blocks()
    cupy.get_default_pinned_memory_pool().free_all_blocks()


def deposit_lattice_gpu(
    displacement: np.ndarray,
    log_range: tuple[float, float],
    size: int,
    dtype: str,
    progress: Callable[[float], None] | None = None,
    *,
    accumulator_bits: int = 64,
    unit_exponents: tuple[int, ...] | None = None,
    max_slab_planes: int | None = None,
    info: dict[str, Any] | None = None,
) -> Any:
    """The (size, size, size) uint8 or float32 density of the displaced lattice, as a cupy array, on the GPU.

    Values as deposit.deposit_lattice writes them: float32 density in units of the mean, or
    uint8 log10 density mapped from log_range (lo, hi) to 0..255. displacement: (3, nq, nq,
    nq), components (x, y, z), in output voxel units. progress(fraction) is called after each
    slab. accumulator_bits (64 or 32) picks the fixed-point word; unit_exponents the units
    2^-e tried in turn on overflow (default UNIT_EXPONENTS[accumulator_bits]); max_slab_planes
    caps the slab thickness; info, if given, receives the unit exponent, attempts and slab
    layout used.
    """
    size = int(size)
    dtype = _check_inputs(displacement, size, dtype)
    options = _options(accumulator_bits, unit_exponents, max_slab_planes, info)
    require_gpu()
    # CuPy is optional (a CUDA GPU only): imported on first use, so the CPU deposit runs without it
    import cupy

    out = cupy.empty((size, size, size), dtype=dtype)
    try:
        _deposit(displacement, size, dtype, log_range, progress, options, out, None)
    except BaseException:
        del out
        _free_pools()
        raise
    _free_pools()
    return out


def deposit_lattice_gpu_into(
    displacement: np.ndarray,
    out: np.ndarray,
    log_range: tuple[float, float] = (-1.0, 3.0),
    progress: Callable[[float], None] | None = None,
    *,
    accumulator_bits: int = 64,
    unit_exponents: tuple[int, ...] | None = None,
    max_slab_planes: int | None = None,
    info: dict[str, Any] | None = None,
) -> np.ndarray:
    """Fill the numpy (or memory-mapped) cube out slab by slab from the GPU, like deposit.deposit_lattice; return out.

    Only a slab of the accumulation grid and of the output lives on the GPU at a time.
    progress(fraction) is called after each slab; the keyword arguments are those of
    deposit_lattice_gpu.
    """
    size = out.shape[0]
    if out.shape != (size, size, size):
        raise ValueError(f"output must be a cube, got {out.shape}")
    dtype = _check_inputs(displacement, size, out.dtype)
    options = _options(accumulator_bits, unit_exponents, max_slab_planes, info)
    require_gpu()
    target = out if out.flags.c_contiguous else np.empty(out.shape, dtype=out.dtype)
    try:
        _deposit(displacement, size, dtype, log_range, progress, options, None, target)
    finally:
        _free_pools()
    if target is not out:
        out[...] = target
    return out
