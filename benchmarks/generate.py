"""Generation speed benchmark (issue item 6): times the generators and prints them; asserts nothing.

Each (dataset, size, dtype) runs in a fresh subprocess so its peak memory is its own; the
volume is written into a memory-mapped .npy in a temporary directory, as the cache does.
Numba's compiled kernels are cached on disk; a small warm-up run before timing keeps
compilation out of the measured time (its time is printed separately).
Targets: n-body 256^3 < 10 s and 1024^3 < 3 min on 2 cores, 2048^3 < 5 min on 16 cores.
With --device gpu the n-body deposit runs on the GPU (deposit_gpu.py): each size also
reports the simulation time, the deposit alone into GPU memory and the deposit written to the
host file, the fixed-point unit and the slab split (warm-up compiles the kernel first).

    python -m benchmarks.generate --sizes 256 1024
    python -m benchmarks.generate --datasets nbody --device gpu --sizes 512 1024 2048 --skip-sparsity
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time

import numba
import numpy as np

from datasets_gen import nbody, presets, sparsity
from datasets_gen.deposit_gpu import deposit_lattice_gpu
from datasets_gen.generators import get_generator


def gpu_deposit_timings(size: int, dtype: str, seed: int) -> dict:
    """Time the n-body simulation and the GPU deposit alone (result left in GPU memory, synchronised)."""
    # CuPy is optional (a CUDA GPU only): imported on first use, so the CPU deposit runs without it
    import cupy

    started = time.perf_counter()
    displacement = nbody.simulate(seed) * (size / nbody.LATTICE_SIZE)
    simulate_seconds = time.perf_counter() - started
    info: dict = {}
    started = time.perf_counter()
    volume = deposit_lattice_gpu(displacement, nbody.LOG10_DENSITY_RANGE, size, dtype, info=info)
    cupy.cuda.Device().synchronize()
    deposit_seconds = time.perf_counter() - started
    del volume
    cupy.get_default_memory_pool().free_all_blocks()
    return {"simulate_seconds": simulate_seconds, "gpu_deposit_seconds": deposit_seconds, "gpu_info": info}


def run_one(name: str, size: int, dtype: str, seed: int, device: str = "cpu", sparsity_stats: bool = True) -> dict:
    """Generate one volume into a temporary memory-mapped file; return timings, peak RSS and brick fractions."""
    generator = get_generator(name)
    device_args = {} if device == "cpu" else {"device": device}
    started = time.perf_counter()
    generator.run(32, dtype, seed, None, None, **device_args)
    warmup = time.perf_counter() - started
    result = {"name": name, "size": size, "dtype": dtype, "threads": numba.get_num_threads(), "device": device}
    if device == "gpu":
        result.update(gpu_deposit_timings(size, dtype, seed))
    with tempfile.TemporaryDirectory(dir=os.environ.get("BVHBENCH_BENCH_DIR")) as tmp:
        out = np.lib.format.open_memmap(
            os.path.join(tmp, "volume.npy"), mode="w+", dtype=dtype, shape=(size, size, size)
        )
        started = time.perf_counter()
        generator.run(size, dtype, seed, out, None, **device_args)
        out.flush()
        seconds = time.perf_counter() - started
        peak_rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
        fractions = {}
        sparsity_seconds = 0.0
        if sparsity_stats:
            started = time.perf_counter()
            brick_min, brick_max = sparsity.brick_value_ranges(out)
            fractions = {
                p: float(sparsity.nonempty_bricks(brick_min, brick_max, presets.get(name, p, dtype)).mean())
                for p in presets.PRESET_NAMES
            }
            sparsity_seconds = time.perf_counter() - started
        del out
    result.update(
        {
            "seconds": seconds,
            "warmup_seconds": warmup,
            "peak_rss_bytes": peak_rss,
            "output_bytes": size**3 * np.dtype(dtype).itemsize,
            "fractions": fractions,
            "sparsity_seconds": sparsity_seconds,
        }
    )
    return result


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark matrix, one subprocess per case, and print a table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--datasets", nargs="+", default=["nbody", "aneurism"])
    parser.add_argument("--sizes", nargs="+", type=int, default=[256, 1024], help="n-body sizes (aneurism: 256)")
    parser.add_argument("--dtypes", nargs="+", default=["uint8"])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--device",
        choices=("cpu", "gpu"),
        default="cpu",
        help="where the n-body deposit runs (gpu: CuPy; the aneurism generator is CPU only)",
    )
    parser.add_argument("--skip-sparsity", action="store_true", help="do not compute the brick fractions")
    parser.add_argument("--one", nargs=3, metavar=("NAME", "SIZE", "DTYPE"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.one:
        device = args.device if args.one[0] == "nbody" else "cpu"
        print(
            json.dumps(run_one(args.one[0], int(args.one[1]), args.one[2], args.seed, device, not args.skip_sparsity))
        )
        return 0
    print(
        f"{'dataset':9} {'size':>6} {'dtype':8} {'device':>6} {'threads':>7} {'seconds':>8} {'warm-up':>8} "
        f"{'peak RSS':>10} {'output':>10}  non-empty bricks sparse/dense/narrow"
    )
    for name in args.datasets:
        for size in args.sizes if name == "nbody" else [256]:
            for dtype in args.dtypes:
                command = [
                    sys.executable,
                    "-m",
                    "benchmarks.generate",
                    "--seed",
                    str(args.seed),
                    "--device",
                    args.device,
                    "--one",
                    name,
                    str(size),
                    dtype,
                ]
                if args.skip_sparsity:
                    command.insert(-4, "--skip-sparsity")
                done = subprocess.run(command, capture_output=True, text=True)
                if done.returncode != 0:
                    print(f"{name:9} {size:>6} {dtype:8} failed:\n{done.stderr}")
                    continue
                r = json.loads(done.stdout.strip().splitlines()[-1])
                f = r["fractions"]
                bricks = f"{100 * f['sparse']:.1f}% / {100 * f['dense']:.1f}% / {100 * f['narrow']:.1f}%" if f else "-"
                print(
                    f"{name:9} {size:>6} {dtype:8} {r['device']:>6} {r['threads']:>7} {r['seconds']:>8.1f} "
                    f"{r['warmup_seconds']:>8.1f} {r['peak_rss_bytes'] / 2**30:>8.2f} G "
                    f"{r['output_bytes'] / 2**30:>8.2f} G  {bricks}",
                    flush=True,
                )
                if "gpu_deposit_seconds" in r:
                    g = r["gpu_info"]
                    print(
                        f"{'':9} {size:>6} gpu: simulate {r['simulate_seconds']:.1f} s, deposit into GPU memory "
                        f"{r['gpu_deposit_seconds']:.2f} s ({g['accumulator_bits']}-bit words, unit "
                        f"2^-{g['unit_exponent']}, {g['attempts']} attempt(s), {g['slabs']} slab(s) of "
                        f"{g['slab_planes']} planes)",
                        flush=True,
                    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
