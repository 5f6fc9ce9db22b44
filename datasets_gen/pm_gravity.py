"""Particle-mesh gravity on a periodic mesh with kick-drift-kick leapfrog steps in the scale factor.

Method: particle-mesh (PM) N-body integration, Hockney & Eastwood, "Computer Simulation
Using Particles" (1988): cloud-in-cell mass assignment, FFT Poisson solve with the
7-point Laplacian's Green's function, 2-point finite-difference gradient and CIC force
interpolation (the same kernel both ways, so there is no self-force). Time integration is
the comoving KDK leapfrog with exact drift/kick factors (Quinn, Katz, Stadel & Lake 1997)
in an Einstein-de Sitter background (H0 = 1): dp/da = -a^(-1/2) grad(phi), dx/da = a^(-3/2) p,
with laplacian(phi) = (3/2) delta.

Particles are stored particle-major, (P, 3) float64 with components (x, y, z), in mesh
cells; meshes are (z, y, x). Mass assignment sums a fixed number of particle groups into
private meshes in a fixed order, so results do not depend on the thread count.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numba
import numpy as np
import scipy.fft

from datasets_gen.initial_conditions import wavenumbers

ASSIGNMENT_GROUPS = 4


@numba.njit(cache=True, inline="always")
def _cic_corner(x: float, n: int) -> tuple[int, int, float]:
    """Lower and upper periodic mesh indices of a coordinate and its weight towards the upper one."""
    fl = math.floor(x)
    i0 = int(fl) % n
    i1 = i0 + 1
    if i1 == n:
        i1 = 0
    return i0, i1, x - fl


@numba.njit(parallel=True, cache=True)
def cic_mass_assignment(positions: np.ndarray, n: int) -> np.ndarray:
    """Cloud-in-cell density (mean 1) of particles at mesh-unit positions (P, 3) on a periodic n^3 mesh (z, y, x)."""
    count = positions.shape[0]
    weight = n * n * n / count
    groups = np.zeros((ASSIGNMENT_GROUPS, n, n, n))
    per_group = -(-count // ASSIGNMENT_GROUPS)
    for g in numba.prange(ASSIGNMENT_GROUPS):
        rho = groups[g]
        for p in range(g * per_group, min(count, (g + 1) * per_group)):
            i0, i1, fx = _cic_corner(positions[p, 0], n)
            j0, j1, fy = _cic_corner(positions[p, 1], n)
            k0, k1, fz = _cic_corner(positions[p, 2], n)
            gx = 1.0 - fx
            gy = 1.0 - fy
            gz = (1.0 - fz) * weight
            fz *= weight
            rho[k0, j0, i0] += gz * gy * gx
            rho[k0, j0, i1] += gz * gy * fx
            rho[k0, j1, i0] += gz * fy * gx
            rho[k0, j1, i1] += gz * fy * fx
            rho[k1, j0, i0] += fz * gy * gx
            rho[k1, j0, i1] += fz * gy * fx
            rho[k1, j1, i0] += fz * fy * gx
            rho[k1, j1, i1] += fz * fy * fx
    total = np.empty((n, n, n))
    for k in numba.prange(n):
        for j in range(n):
            for i in range(n):
                s = 0.0
                for g in range(ASSIGNMENT_GROUPS):
                    s += groups[g, k, j, i]
                total[k, j, i] = s
    return total


@numba.njit(parallel=True, cache=True)
def cic_kick(field: np.ndarray, positions: np.ndarray, momenta: np.ndarray, factor: float) -> None:
    """momenta += factor * (CIC interpolation of the periodic mesh vector field (n, n, n, 3) at the particles)."""
    n = field.shape[0]
    for p in numba.prange(positions.shape[0]):
        i0, i1, fx = _cic_corner(positions[p, 0], n)
        j0, j1, fy = _cic_corner(positions[p, 1], n)
        k0, k1, fz = _cic_corner(positions[p, 2], n)
        gx = 1.0 - fx
        gy = 1.0 - fy
        gz = 1.0 - fz
        w000 = gz * gy * gx
        w001 = gz * gy * fx
        w010 = gz * fy * gx
        w011 = gz * fy * fx
        w100 = fz * gy * gx
        w101 = fz * gy * fx
        w110 = fz * fy * gx
        w111 = fz * fy * fx
        for c in range(3):
            momenta[p, c] += factor * (
                w000 * field[k0, j0, i0, c]
                + w001 * field[k0, j0, i1, c]
                + w010 * field[k0, j1, i0, c]
                + w011 * field[k0, j1, i1, c]
                + w100 * field[k1, j0, i0, c]
                + w101 * field[k1, j0, i1, c]
                + w110 * field[k1, j1, i0, c]
                + w111 * field[k1, j1, i1, c]
            )


@numba.njit(parallel=True, cache=True)
def drift(positions: np.ndarray, momenta: np.ndarray, factor: float) -> None:
    """positions += factor * momenta (positions stay unwrapped; the mesh kernels wrap them)."""
    for p in numba.prange(positions.shape[0]):
        for c in range(3):
            positions[p, c] += factor * momenta[p, c]


@numba.njit(parallel=True, cache=True)
def central_difference_acceleration(potential: np.ndarray) -> np.ndarray:
    """-grad(potential) on a periodic mesh by 2-point central differences: (n, n, n, 3), components (x, y, z)."""
    n = potential.shape[0]
    acc = np.empty((n, n, n, 3), dtype=np.float32)
    for k in numba.prange(n):
        km = (k - 1) % n
        kp = (k + 1) % n
        for j in range(n):
            jm = (j - 1) % n
            jp = (j + 1) % n
            for i in range(n):
                im = (i - 1) % n
                ip = (i + 1) % n
                acc[k, j, i, 0] = 0.5 * (potential[k, j, im] - potential[k, j, ip])
                acc[k, j, i, 1] = 0.5 * (potential[k, jm, i] - potential[k, jp, i])
                acc[k, j, i, 2] = 0.5 * (potential[km, j, i] - potential[kp, j, i])
    return acc


class PoissonSolver:
    """Periodic FFT Poisson solver returning the mesh acceleration -grad(phi) for laplacian(phi) = (3/2) delta."""

    def __init__(self, n: int) -> None:
        self.n = n
        kz, ky, kx = wavenumbers(n)
        laplacian = -(4.0 * np.sin(0.5 * kx) ** 2 + 4.0 * np.sin(0.5 * ky) ** 2 + 4.0 * np.sin(0.5 * kz) ** 2)
        laplacian[0, 0, 0] = 1.0
        green = 1.5 / laplacian
        green[0, 0, 0] = 0.0
        self.green = green.astype(np.float32)

    def acceleration(self, density: np.ndarray) -> np.ndarray:
        """Acceleration field (n, n, n, 3), components (x, y, z), from a mean-1 density mesh."""
        workers = numba.get_num_threads()
        modes = scipy.fft.rfftn(density.astype(np.float32), workers=workers)
        modes *= self.green
        potential = scipy.fft.irfftn(modes, s=density.shape, axes=(0, 1, 2), workers=workers)
        return central_difference_acceleration(potential)


def run_particle_mesh(
    positions: np.ndarray,
    momenta: np.ndarray,
    mesh_size: int,
    a_start: float,
    a_end: float,
    steps: int,
    progress: Callable[[int], None] | None = None,
) -> None:
    """Advance particles (positions, momenta: (P, 3) float64, mesh units, updated in place) from a_start to a_end.

    `steps` KDK leapfrog steps, uniform in the scale factor a, with each step's closing half
    kick merged into the next step's opening one (one force evaluation per step);
    `progress(1)` is called after each step.
    """
    solver = PoissonSolver(mesh_size)

    a_grid = np.linspace(a_start, a_end, steps + 1)
    a_kicked = a_start
    for a0, a1 in zip(a_grid[:-1], a_grid[1:]):
        a_mid = 0.5 * (a0 + a1)
        field = solver.acceleration(cic_mass_assignment(positions, mesh_size))
        cic_kick(field, positions, momenta, 2.0 * (math.sqrt(a_mid) - math.sqrt(a_kicked)))
        drift(positions, momenta, 2.0 * (1.0 / math.sqrt(a0) - 1.0 / math.sqrt(a1)))
        a_kicked = a_mid
        if progress is not None:
            progress(1)
    field = solver.acceleration(cic_mass_assignment(positions, mesh_size))
    cic_kick(field, positions, momenta, 2.0 * (math.sqrt(a_end) - math.sqrt(a_kicked)))
