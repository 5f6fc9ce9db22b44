"""Synthetic cosmological n-body volume: halos, filaments and voids from a particle-mesh simulation.

Pipeline: Gaussian random field initial conditions with a power-law spectrum and a
Zel'dovich start (initial_conditions.py), particle-mesh gravity with KDK leapfrog steps
(pm_gravity.py; Hockney & Eastwood 1988), then a Lagrangian-refined cloud-in-cell deposit
of the particles onto the requested grid in z-slabs (deposit.py, or the same algorithm on
a CUDA GPU through CuPy in deposit_gpu.py). The simulation is the same for every output
size, so a seed gives one universe sampled at any resolution.

Output: float32 holds the density in units of the mean; uint8 holds the log-scaled density
round(255 * (log10(density) + 1) / 4), clamped to [0, 255] (0.1x mean -> 0, 1000x mean -> 255).

The GPU deposit is deterministic run to run (fixed-point integer sums) but not bit-equal to
the CPU one, which sums float32 in a fixed order: from 32^3 up densities agree to about 1e-5
relative and uint8 values differ by at most 1, in a few voxels per million.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from datasets_gen.deposit import deposit_lattice
from datasets_gen.deposit_gpu import deposit_lattice_gpu_into, require_gpu, resolve_device
from datasets_gen.initial_conditions import gaussian_density_modes, zeldovich_displacement
from datasets_gen.pm_gravity import run_particle_mesh
from datasets_gen.volume import VolumeData, check_request

GENERATOR_VERSION = 1
LATTICE_SIZE = 128
MESH_SIZE = 128
SPECTRAL_INDEX = -2.5
LINEAR_SIGMA = 4.0
A_START = 0.04
A_END = 1.0
STEPS = 12
LOG10_DENSITY_RANGE = (-1.0, 3.0)
DTYPES = ("uint8", "float32")
MIN_SIZE = 8


def simulate(seed: int, progress: Callable[[float], None] | None = None) -> np.ndarray:
    """Run the particle-mesh simulation; return the final displacements (3, n, n, n) in lattice cells."""
    rng = np.random.default_rng(seed)
    n = LATTICE_SIZE
    psi = zeldovich_displacement(gaussian_density_modes(n, SPECTRAL_INDEX, LINEAR_SIGMA, rng), n)
    ratio = MESH_SIZE / n
    lattice = np.indices((n, n, n), dtype=np.float64)[::-1].reshape(3, -1).T * ratio
    psi = psi.reshape(3, -1).T * ratio
    positions = lattice + A_START * psi
    momenta = A_START**1.5 * psi
    del psi
    done = [0]

    def step_done(count: int) -> None:
        done[0] += count
        if progress is not None:
            progress(0.3 * done[0] / STEPS)

    run_particle_mesh(positions, momenta, MESH_SIZE, A_START, A_END, STEPS, step_done)
    return ((positions - lattice) / ratio).T.reshape(3, n, n, n)


def generate(
    size: int,
    dtype: str = "uint8",
    seed: int = 0,
    out: np.ndarray | None = None,
    progress: Callable[[float], None] | None = None,
    device: str = "cpu",
) -> VolumeData:
    """Generate the n-body density volume of shape (size, size, size), uint8 or float32, deterministic from seed.

    out: optional preallocated C-contiguous (size, size, size) array of that dtype (e.g. a
    memory-mapped .npy) that is filled in z-slabs; progress(fraction) reports 0..1.
    device: "cpu" (numba), "gpu" (CuPy; RuntimeError if CuPy or a GPU is missing) or "auto"
    (the GPU when available and size >= deposit_gpu.GPU_AUTO_MIN_SIZE). The simulation always
    runs on the CPU; the GPU deposit differs from the CPU one by float rounding only (see the
    module docstring) and is itself deterministic.
    """
    size, dtype = check_request("n-body", size, dtype, out, MIN_SIZE, DTYPES)
    if out is None:
        out = np.empty((size, size, size), dtype=dtype)
    device = resolve_device(device, size)
    if device == "gpu":
        require_gpu()
    displacement = simulate(seed, progress) * (size / LATTICE_SIZE)
    planes = [0]

    def planes_done(count: int) -> None:
        planes[0] += count
        if progress is not None:
            progress(0.3 + 0.7 * planes[0] / size)

    def fraction_done(fraction: float) -> None:
        if progress is not None:
            progress(0.3 + 0.7 * fraction)

    deposit_info: dict = {}
    if device == "gpu":
        deposit_lattice_gpu_into(displacement, out, LOG10_DENSITY_RANGE, fraction_done, info=deposit_info)
    else:
        deposit_lattice(displacement, out, LOG10_DENSITY_RANGE, planes_done)
    meta = {
        "generator": "nbody",
        "generator_version": GENERATOR_VERSION,
        "seed": int(seed),
        "quantity": "log10 density mapped to 0..255" if dtype == "uint8" else "density / mean density",
        "log10_density_range": list(LOG10_DENSITY_RANGE),
        "particles": LATTICE_SIZE**3,
        "pm_mesh": MESH_SIZE,
        "pm_steps": STEPS,
        "spectral_index": SPECTRAL_INDEX,
        "device": device,
    }
    if device == "gpu":
        meta["deposit_fixed_point"] = (
            f"{deposit_info['accumulator_bits']}-bit words, unit 2^-{deposit_info['unit_exponent']} of the mean density"
        )
    return VolumeData(out, (1.0, 1.0, 1.0), (0.0, 0.0, 0.0), "nbody", meta)
