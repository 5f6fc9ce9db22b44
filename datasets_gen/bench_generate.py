"""Generation speed benchmark (issue item 6): times the generators and prints them; asserts nothing.

Each (dataset, size, dtype) runs in a fresh subprocess so its peak memory is its own; the
volume is written into a memory-mapped .npy in a temporary directory, as the cache does.
Numba's compiled kernels are cached on disk; a small warm-up run before timing keeps
compilation out of the measured time (its time is printed separately).
Targets: n-body 256^3 < 10 s and 1024^3 < 3 min on 2 cores, 2048^3 < 5 min on 16 cores.

    python -m datasets_gen.bench_generate --sizes 256 1024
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


def run_one(name: str, size: int, dtype: str, seed: int) -> dict:
    """Generate one volume into a temporary memory-mapped file; return timings, peak RSS and brick fractions."""
    import numba
    import numpy as np

    from datasets_gen import presets, sparsity
    from datasets_gen.generators import get_generator

    generator = get_generator(name)
    started = time.perf_counter()
    generator.run(32, dtype, seed, None, None)
    warmup = time.perf_counter() - started
    with tempfile.TemporaryDirectory(dir=os.environ.get("BVHBENCH_BENCH_DIR")) as tmp:
        out = np.lib.format.open_memmap(os.path.join(tmp, "volume.npy"), mode="w+", dtype=dtype,
                                        shape=(size, size, size))
        started = time.perf_counter()
        generator.run(size, dtype, seed, out, None)
        out.flush()
        seconds = time.perf_counter() - started
        peak_rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
        started = time.perf_counter()
        brick_min, brick_max = sparsity.brick_value_ranges(out)
        fractions = {p: float(sparsity.nonempty_bricks(brick_min, brick_max, presets.get(name, p, dtype)).mean())
                     for p in presets.PRESET_NAMES}
        sparsity_seconds = time.perf_counter() - started
        del out
    return {"name": name, "size": size, "dtype": dtype, "threads": numba.get_num_threads(),
            "seconds": seconds, "warmup_seconds": warmup, "peak_rss_bytes": peak_rss,
            "output_bytes": size ** 3 * np.dtype(dtype).itemsize, "fractions": fractions,
            "sparsity_seconds": sparsity_seconds}


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark matrix, one subprocess per case, and print a table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--datasets", nargs="+", default=["nbody", "aneurism"])
    parser.add_argument("--sizes", nargs="+", type=int, default=[256, 1024], help="n-body sizes (aneurism: 256)")
    parser.add_argument("--dtypes", nargs="+", default=["uint8"])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--one", nargs=3, metavar=("NAME", "SIZE", "DTYPE"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.one:
        print(json.dumps(run_one(args.one[0], int(args.one[1]), args.one[2], args.seed)))
        return 0
    print(f"{'dataset':9} {'size':>6} {'dtype':8} {'threads':>7} {'seconds':>8} {'warm-up':>8} "
          f"{'peak RSS':>10} {'output':>10}  non-empty bricks sparse/dense/narrow")
    for name in args.datasets:
        for size in (args.sizes if name == "nbody" else [256]):
            for dtype in args.dtypes:
                done = subprocess.run([sys.executable, "-m", "datasets_gen.bench_generate", "--seed", str(args.seed),
                                       "--one", name, str(size), dtype], capture_output=True, text=True)
                if done.returncode != 0:
                    print(f"{name:9} {size:>6} {dtype:8} failed:\n{done.stderr}")
                    continue
                r = json.loads(done.stdout.strip().splitlines()[-1])
                f = r["fractions"]
                print(f"{name:9} {size:>6} {dtype:8} {r['threads']:>7} {r['seconds']:>8.1f} "
                      f"{r['warmup_seconds']:>8.1f} {r['peak_rss_bytes'] / 2**30:>8.2f} G "
                      f"{r['output_bytes'] / 2**30:>8.2f} G  "
                      f"{100 * f['sparse']:.1f}% / {100 * f['dense']:.1f}% / {100 * f['narrow']:.1f}%", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
