"""GPU n-body deposit (CuPy): agreement with the CPU deposit, determinism, slab splits, overflow fallback, wiring.

The tests marked gpu need CuPy and a CUDA device and are skipped elsewhere; the rest check,
on any machine, that asking for the GPU without one fails clearly and that CPU cache keys
did not change.
"""

from __future__ import annotations

import argparse
import functools
import hashlib
import json

import numpy as np
import pytest

from datasets_gen import cache, deposit_gpu, nbody
from datasets_gen.deposit import deposit_lattice
from datasets_gen.deposit_gpu import deposit_lattice_gpu, deposit_lattice_gpu_into
from harness import datasets_cli as cli

RANGE = nbody.LOG10_DENSITY_RANGE


@pytest.fixture(scope="module")
def gpu():
    """CuPy, or skip where it or a CUDA device is missing."""
    cupy = pytest.importorskip("cupy")
    if not deposit_gpu.gpu_available():
        pytest.skip("no CUDA GPU here")
    return cupy


@functools.cache
def _simulation(seed: int) -> np.ndarray:
    """The (size-independent) particle-mesh displacements of a seed, in lattice cells."""
    return nbody.simulate(seed)


def displacement(seed: int, size: int) -> np.ndarray:
    """Displacements of a seed in voxel units of a size^3 grid, as nbody.generate passes them to the deposit."""
    return _simulation(seed) * (size / nbody.LATTICE_SIZE)


def cpu_deposit(disp: np.ndarray, size: int, dtype: str) -> np.ndarray:
    """deposit.py's result."""
    out = np.empty((size, size, size), dtype=dtype)
    deposit_lattice(disp, out, RANGE)
    return out


def gpu_deposit(disp: np.ndarray, size: int, dtype: str, **kwargs) -> np.ndarray:
    """deposit_lattice_gpu's result, copied to the host."""
    return deposit_lattice_gpu(disp, RANGE, size, dtype, **kwargs).get()


def assert_close_to_cpu(
    gpu_density: np.ndarray, cpu_density: np.ndarray, gpu_log: np.ndarray, cpu_log: np.ndarray, rtol: float = 1e-4
) -> None:
    """Float32 densities within rtol relative where the density exceeds 1e-3; uint8 within 1 in < 0.1 % of voxels."""
    assert gpu_density.dtype == np.float32 and gpu_log.dtype == np.uint8
    dense = cpu_density > 1e-3
    relative = np.abs(gpu_density.astype(np.float64) - cpu_density)[dense] / cpu_density[dense]
    assert relative.max() < rtol
    assert np.all(gpu_density[cpu_density == 0] == 0)
    assert gpu_density.mean(dtype=np.float64) == pytest.approx(1.0, rel=1e-6)
    diff = np.abs(gpu_log.astype(np.int16) - cpu_log.astype(np.int16))
    assert diff.max() <= 1
    assert np.mean(diff > 0) < 1e-3


@pytest.mark.gpu
@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.parametrize("size", [32, 64, 96])
def test_gpu_deposit_matches_cpu(gpu, size, seed):
    disp = displacement(seed, size)
    info = {}
    density = gpu_deposit(disp, size, "float32", info=info)
    assert density.shape == (size, size, size) and info["accumulator_bits"] == 64 and info["attempts"] == 1
    assert_close_to_cpu(
        density, cpu_deposit(disp, size, "float32"), gpu_deposit(disp, size, "uint8"), cpu_deposit(disp, size, "uint8")
    )


@pytest.mark.gpu
def test_gpu_deposit_with_32_bit_words_is_close_to_cpu(gpu):
    size = 64
    disp = displacement(0, size)
    info = {}
    density = gpu_deposit(disp, size, "float32", accumulator_bits=32, info=info)
    assert info["accumulator_bits"] == 32 and info["unit_exponent"] == 18
    cpu_density = cpu_deposit(disp, size, "float32")
    # 2^-18 units: rounding of up to half a unit per contribution, so only a looser relative bound.
    dense = cpu_density > 0.1
    assert (np.abs(density.astype(np.float64) - cpu_density)[dense] / cpu_density[dense]).max() < 2e-3
    diff = np.abs(
        gpu_deposit(disp, size, "uint8", accumulator_bits=32).astype(np.int16) - cpu_deposit(disp, size, "uint8")
    )
    assert diff.max() <= 1 and np.mean(diff > 0) < 5e-3


@pytest.mark.gpu
@pytest.mark.parametrize("bits", [64, 32])
@pytest.mark.parametrize("dtype", ["uint8", "float32"])
def test_gpu_deposit_is_bit_identical_run_to_run(gpu, dtype, bits):
    disp = displacement(1, 64)
    first = gpu_deposit(disp, 64, dtype, accumulator_bits=bits)
    second = gpu_deposit(disp, 64, dtype, accumulator_bits=bits)
    assert first.tobytes() == second.tobytes()


@pytest.mark.gpu
@pytest.mark.parametrize("dtype", ["uint8", "float32"])
def test_slab_split_is_bit_identical_to_one_slab(gpu, dtype):
    size = 96
    disp = displacement(0, size)
    whole_info, split_info = {}, {}
    whole = gpu_deposit(disp, size, dtype, info=whole_info)
    split = gpu_deposit(disp, size, dtype, max_slab_planes=7, info=split_info)
    assert whole_info["slabs"] == 1 and split_info["slabs"] == 14 and split_info["slab_planes"] == 7
    assert split.tobytes() == whole.tobytes()
    into = np.zeros((size, size, size), dtype=dtype)
    assert deposit_lattice_gpu_into(disp, into, RANGE, max_slab_planes=10) is into
    assert into.tobytes() == whole.tobytes()


@pytest.mark.gpu
@pytest.mark.parametrize("bits, fine, coarse", [(64, 60, 32), (32, 26, 18), (32, 40, 18)])
def test_overflow_falls_back_to_the_coarser_unit(gpu, bits, fine, coarse):
    # 2^-60 (64-bit) and 2^-26 (32-bit) units cap a voxel at 16 and 64 times the mean density,
    # far below the densest voxels: partial sums wrap. With 2^-40 in 32-bit words a single
    # contribution already exceeds the word.
    size = 32
    disp = displacement(0, size)
    expected = gpu_deposit(disp, size, "float32", accumulator_bits=bits, unit_exponents=(coarse,))
    for planes in (None, 5):
        info = {}
        seen = []
        result = gpu_deposit(
            disp,
            size,
            "float32",
            progress=seen.append,
            accumulator_bits=bits,
            unit_exponents=(fine, coarse),
            max_slab_planes=planes,
            info=info,
        )
        assert info["attempts"] == 2 and info["unit_exponent"] == coarse
        assert result.tobytes() == expected.tobytes()
        assert seen == sorted(seen) and seen[-1] == 1.0
    with pytest.raises(RuntimeError, match="overflows"):
        gpu_deposit(disp, size, "uint8", accumulator_bits=bits, unit_exponents=(fine,))


@pytest.mark.gpu
def test_smallest_size_and_argument_errors(gpu):
    cpu_density = nbody.generate(8, "float32", seed=3).array
    gpu_volume = nbody.generate(8, "float32", seed=3, device="gpu")
    assert gpu_volume.meta["device"] == "gpu"
    # At 8^3 every voxel sums ~30000 small float32 contributions on the CPU, whose rounding
    # reaches ~1e-4 relative: a looser bound than at 32^3 and up.
    assert_close_to_cpu(
        gpu_volume.array,
        cpu_density,
        nbody.generate(8, "uint8", seed=3, device="gpu").array,
        nbody.generate(8, "uint8", seed=3).array,
        rtol=1e-3,
    )
    with pytest.raises(ValueError, match="at least 8"):
        nbody.generate(7, "uint8", seed=0, device="gpu")
    with pytest.raises(ValueError, match="dtype"):
        nbody.generate(8, "uint16", seed=0, device="gpu")
    disp = displacement(0, 8)
    with pytest.raises(ValueError, match="uint8 or float32"):
        deposit_lattice_gpu(disp, RANGE, 8, "uint16")
    with pytest.raises(ValueError, match="cube"):
        deposit_lattice_gpu_into(disp, np.zeros((8, 8, 7), np.uint8), RANGE)
    with pytest.raises(ValueError, match="shape"):
        deposit_lattice_gpu(disp[:2], RANGE, 8, "uint8")
    with pytest.raises(ValueError, match="accumulator_bits"):
        deposit_lattice_gpu(disp, RANGE, 8, "uint8", accumulator_bits=16)


@pytest.mark.gpu
def test_generate_on_gpu_fills_out_reports_progress_and_caches_separately(gpu, tmp_path):
    size = 48
    out = np.lib.format.open_memmap(tmp_path / "v.npy", mode="w+", dtype=np.uint8, shape=(size,) * 3)
    seen = []
    volume = nbody.generate(size, "uint8", seed=2, out=out, progress=seen.append, device="gpu")
    assert volume.array is out and seen == sorted(seen) and seen[-1] == pytest.approx(1.0)
    np.testing.assert_array_equal(np.asarray(out), gpu_deposit(displacement(2, size), size, "uint8"))
    assert nbody.generate(size, "uint8", seed=2, device="auto").meta["device"] == "cpu"
    on_gpu = cache.get_or_generate("nbody", size, "uint8", seed=2, directory=tmp_path / "c", device="gpu")
    on_cpu = cache.get_or_generate("nbody", size, "uint8", seed=2, directory=tmp_path / "c")
    assert "-gpu-" in on_gpu.meta["cache_path"] and "-gpu-" not in on_cpu.meta["cache_path"]
    assert on_gpu.meta["device"] == "gpu" and np.array_equal(on_gpu.array, np.asarray(out))
    again = cache.get_or_generate("nbody", size, "uint8", seed=2, directory=tmp_path / "c", device="gpu")
    assert again.meta["cache_path"] == on_gpu.meta["cache_path"]
    assert len(cache.list_entries(tmp_path / "c")) == 2


def test_gpu_device_without_a_gpu_fails_clearly(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(deposit_gpu, "gpu_available", lambda: False)
    with pytest.raises(RuntimeError, match="needs .*CUDA GPU"):
        nbody.generate(16, "uint8", seed=0, device="gpu")
    with pytest.raises(RuntimeError, match="needs .*CUDA GPU"):
        cache.get_or_generate("nbody", 16, "uint8", seed=0, directory=tmp_path, device="gpu")
    assert list(tmp_path.iterdir()) == []
    assert deposit_gpu.resolve_device("auto", 4096) == "cpu"
    auto = nbody.generate(16, "uint8", seed=0, device="auto")
    assert auto.meta["device"] == "cpu"
    assert auto.array.tobytes() == nbody.generate(16, "uint8", seed=0).array.tobytes()
    with pytest.raises(ValueError, match="device must be one of"):
        nbody.generate(16, "uint8", seed=0, device="tpu")
    with pytest.raises(ValueError, match="no GPU path"):
        cache.get_or_generate("aneurism", 32, "uint8", directory=tmp_path, device="gpu")
    parser = argparse.ArgumentParser(prog="bvhbench")
    cli.register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["generate", "nbody", "--size", "16", "--device", "gpu", "--cache-dir", str(tmp_path)])
    assert args.func(args) == 2
    assert "CUDA GPU" in capsys.readouterr().err


def test_cpu_cache_keys_are_unchanged_and_gpu_keys_differ():
    params = {"generator": "nbody", "version": nbody.GENERATOR_VERSION, "size": 256, "dtype": "uint8", "seed": 0}
    old_key = hashlib.sha256(json.dumps(params, sort_keys=True).encode()).hexdigest()[:16]
    key, record = cache.cache_key("nbody", 256, "uint8", 0)
    assert (key, record) == (old_key, params)
    assert cache.cache_key("nbody", 256, "uint8", 0, "cpu") == (old_key, params)
    assert cache.entry_stem(record, key) == f"nbody-256-uint8-seed0-{old_key}"
    gpu_key, gpu_record = cache.cache_key("nbody", 256, "uint8", 0, "gpu")
    assert gpu_key != old_key and gpu_record == {**params, "device": "gpu"}
    assert cache.entry_stem(gpu_record, gpu_key) == f"nbody-256-uint8-seed0-gpu-{gpu_key}"
    with pytest.raises(ValueError, match="device"):
        cache.cache_key("nbody", 256, "uint8", 0, "auto")
