"""n-body generator: determinism, shapes and dtypes, physics sanity of the PM solver, sparsity of the presets."""

from __future__ import annotations

import numba
import numpy as np
import pytest

from datasets_gen import nbody, presets, sparsity
from datasets_gen.initial_conditions import gaussian_density_modes, zeldovich_displacement
from datasets_gen.pm_gravity import PoissonSolver, cic_mass_assignment, run_particle_mesh


@pytest.fixture(scope="module")
def volume_256():
    return nbody.generate(256, "uint8", seed=0)


def test_same_seed_same_bytes_and_seed_matters():
    a = nbody.generate(24, "uint8", seed=5).array
    b = nbody.generate(24, "uint8", seed=5).array
    c = nbody.generate(24, "uint8", seed=6).array
    assert a.tobytes() == b.tobytes()
    assert a.tobytes() != c.tobytes()


def test_result_does_not_depend_on_thread_count():
    threads = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        single = nbody.generate(40, "float32", seed=2).array
    finally:
        numba.set_num_threads(threads)
    parallel = nbody.generate(40, "float32", seed=2).array
    assert single.tobytes() == parallel.tobytes()


@pytest.mark.parametrize("size", [16, 40])
def test_shapes_dtypes_and_mass_conservation(size):
    density = nbody.generate(size, "float32", seed=1)
    assert density.array.shape == (size, size, size) and density.array.dtype == np.float32
    assert density.array.flags.c_contiguous
    assert density.array.min() >= 0.0
    assert density.array.mean(dtype=np.float64) == pytest.approx(1.0, rel=1e-4)
    log_scaled = nbody.generate(size, "uint8", seed=1)
    assert log_scaled.array.dtype == np.uint8 and log_scaled.array.shape == (size,) * 3
    expected = np.zeros(density.array.shape)
    positive = density.array > 0
    expected[positive] = np.clip(np.floor(255 * (np.log10(density.array[positive]) + 1) / 4 + 0.5), 0, 255)
    assert np.abs(expected - log_scaled.array).max() <= 1


def test_generates_into_given_array_and_rejects_wrong_ones(tmp_path):
    out = np.lib.format.open_memmap(tmp_path / "v.npy", mode="w+", dtype=np.uint8, shape=(24, 24, 24))
    result = nbody.generate(24, "uint8", seed=5, out=out)
    assert result.array is out
    np.testing.assert_array_equal(np.asarray(out), nbody.generate(24, "uint8", seed=5).array)
    with pytest.raises(ValueError, match="out must be"):
        nbody.generate(24, "uint8", seed=5, out=np.zeros((24, 24, 23), np.uint8))
    with pytest.raises(ValueError, match="dtype"):
        nbody.generate(24, "uint16", seed=5)


def test_progress_reaches_one():
    seen = []
    nbody.generate(16, "uint8", seed=0, progress=seen.append)
    assert seen == sorted(seen) and seen[-1] == pytest.approx(1.0)


def test_deposit_progress_advances_in_steps():
    """The deposit (the last 70 % of the bar) reports at least four steps, not one jump to 100 %."""
    seen = []
    nbody.generate(64, "uint8", seed=0, progress=seen.append)
    deposit = [f for f in seen if f > 0.3 + 1e-9]
    assert len(deposit) >= 4 and max(b - a for a, b in zip([0.3] + deposit, deposit)) <= 0.7 / 4 + 1e-9


def test_poisson_solver_attracts_towards_mass():
    n = 32
    density = np.zeros((n, n, n))
    density[16, 16, 16] = n**3
    acc = PoissonSolver(n).acceleration(density)
    assert acc[16, 16, 20, 0] < 0 < acc[16, 16, 12, 0]
    assert acc[16, 20, 16, 1] < 0 < acc[16, 12, 16, 1]
    assert acc[20, 16, 16, 2] < 0 < acc[12, 16, 16, 2]


def test_mass_assignment_conserves_mass():
    rng = np.random.default_rng(0)
    positions = rng.random((5000, 3)) * 40 - 4
    rho = cic_mass_assignment(positions, 16)
    assert rho.mean() == pytest.approx(1.0)


def test_linear_growth_matches_zeldovich():
    """In the linear regime displacements grow like D(a) = a (Einstein-de Sitter)."""
    n = 32
    psi = zeldovich_displacement(gaussian_density_modes(n, -2.5, 0.01, np.random.default_rng(4)), n)
    lattice = np.indices((n, n, n), dtype=np.float64)[::-1].reshape(3, -1).T
    psi = psi.reshape(3, -1).T
    a0, a1 = 0.1, 1.0
    positions = lattice + a0 * psi
    momenta = a0**1.5 * psi
    run_particle_mesh(positions, momenta, n, a0, a1, 10)
    grown = positions - lattice
    gain = np.sum(grown * psi) / np.sum(psi * psi)
    assert gain == pytest.approx(a1, rel=0.1)
    assert np.corrcoef(grown.ravel(), psi.ravel())[0, 1] > 0.98


def test_structure_is_clustered(volume_256):
    density = volume_256.array
    # voids: most voxels well under the mean (uint8 value of density 1 is ~64); halos: a few very dense voxels
    assert np.median(density) < 64
    assert (density >= 200).sum() > 100


def test_sparsity_at_256(volume_256):
    fractions = {
        p: sparsity.nonempty_brick_fraction(volume_256.array, presets.get("nbody", p, "uint8"))
        for p in presets.PRESET_NAMES
    }
    assert 0.05 <= fractions["sparse"] <= 0.30
    assert fractions["dense"] == 1.0
    assert 0.0 < fractions["narrow"] < fractions["sparse"]


def test_float32_sparsity_at_256():
    volume = nbody.generate(256, "float32", seed=0)
    fraction = sparsity.nonempty_brick_fraction(volume.array, presets.get("nbody", "sparse", "float32"))
    assert 0.05 <= fraction <= 0.30


@pytest.mark.slow
def test_sparsity_at_512():
    volume = nbody.generate(512, "uint8", seed=0)
    assert 0.05 <= sparsity.nonempty_brick_fraction(volume.array, presets.get("nbody", "sparse")) <= 0.30
    assert sparsity.nonempty_brick_fraction(volume.array, presets.get("nbody", "dense")) == 1.0
