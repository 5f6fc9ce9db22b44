"""Cosmological initial conditions: a Gaussian random field with a power-law spectrum and
the Zel'dovich approximation for the particles' starting displacements and momenta.

Method: Zel'dovich (1970) first-order Lagrangian perturbation theory, as used to start
n-body runs (Efstathiou, Davis, Frenk & White 1985). Units: lengths in particle-lattice
cells, Einstein-de Sitter background, linear growth D(a) = a.
"""

from __future__ import annotations

import numpy as np


def wavenumbers(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Angular wavenumbers (kz, ky, kx) of an n^3 real FFT grid with unit cell size, broadcastable."""
    k_full = 2.0 * np.pi * np.fft.fftfreq(n)
    k_half = 2.0 * np.pi * np.fft.rfftfreq(n)
    return k_full[:, None, None], k_full[None, :, None], k_half[None, None, :]


def gaussian_density_modes(n: int, spectral_index: float, sigma: float, rng: np.random.Generator) -> np.ndarray:
    """Fourier modes of a Gaussian random density field with P(k) ~ k^n, real-space rms `sigma`.

    White noise is drawn in real space (so the field is reproducible from the generator
    state), transformed, and coloured by sqrt(P(k)); the spectrum is smoothly cut off
    towards the Nyquist wavenumber to keep the lattice out of the final structure.
    """
    noise = rng.standard_normal((n, n, n))
    modes = np.fft.rfftn(noise)
    kz, ky, kx = wavenumbers(n)
    k2 = kz * kz + ky * ky + kx * kx
    k2[0, 0, 0] = 1.0
    k_cut = 0.5 * np.pi
    amplitude = k2 ** (0.25 * spectral_index) * np.exp(-0.5 * k2 / (k_cut * k_cut))
    amplitude[0, 0, 0] = 0.0
    modes *= amplitude
    rms = np.fft.irfftn(modes, s=(n, n, n), axes=(0, 1, 2)).std()
    modes *= sigma / rms
    return modes


def zeldovich_displacement(density_modes: np.ndarray, n: int) -> np.ndarray:
    """Linear displacement field psi (3, n, n, n), components (x, y, z), with delta = -div psi."""
    kz, ky, kx = wavenumbers(n)
    k2 = kz * kz + ky * ky + kx * kx
    k2[0, 0, 0] = 1.0
    potential = density_modes / k2
    potential[0, 0, 0] = 0.0
    nyquist = n // 2
    displacement = np.empty((3, n, n, n))
    for component, k in enumerate((kx, ky, kz)):
        mode = 1j * k * potential
        if n % 2 == 0:
            mode[nyquist, :, :] = 0.0
            mode[:, nyquist, :] = 0.0
            mode[:, :, -1] = 0.0
        displacement[component] = np.fft.irfftn(mode, s=(n, n, n), axes=(0, 1, 2))
    return displacement
