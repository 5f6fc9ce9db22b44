"""Benchmark (not a test): does the LBVH sort phase on the CPU depend on what ran before in the process?

Issue 13's stall: after numba generated a volume in the same process, every CPU sort phase was
4-100x slower, because numba's OpenMP threading layer switches libgomp's nesting on and Thrust's
OpenMP sort then opened nested teams. Three fresh processes each time `builds` range builds
(cache off) of the same n-body volume and report the phase medians:

- `generated`: the volume generated in that process by numba (numba's default threading layer);
- `cached`: the volume read from the dataset cache (numba never runs);
- `nesting on`: read from the cache, then libgomp's max-active-levels set to 8 by hand.

It prints the medians and the ratios against `cached` (1.0 everywhere when nothing leaks into
the measurement). Run: `python -m benchmarks.thread_pools [--size 128] [--builds 30]`.

Measured on the shared two-core machine (load 4-7 from other jobs), n-body 128^3: before the
fix the sort phase was 0.085 ms generated / 0.077 ms nesting on / 0.020 ms cached (4.3x, 3.9x;
only the sort moved); after it 0.018-0.020 ms in all three. Separately, about one fresh process
in four ran *every* phase 4-6x slower for its whole life (compact 0.02 -> 0.13 ms), in any of
the three states, with and without OMP_WAIT_POLICY=passive: machine load, not process state,
as far as 17 runs tell. Compare runs, not single processes, and watch the bimodal flags.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import textwrap

from benchmarks.common import median

PHASES = ("compact", "morton", "sort", "split", "refit")

CHILD = textwrap.dedent("""
    import ctypes, json, re, sys
    import numpy as np
    import engine
    from datasets_gen import cache, presets
    how, size, builds = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
    data = cache.get_or_generate("nbody", size, "uint8", 0) if how == "generated" else \\
        cache.lookup("nbody", size, "uint8", 0)
    volume = engine.Volume(np.array(data.array), data.spacing, data.origin, brick_size=8, backend="cpu")
    if how == "nesting on":  # the engine's libgomp is loaded now
        path = next(l.split()[-1] for l in open("/proc/self/maps") if re.search(r"/libgomp[^/]*\\.so", l))
        ctypes.CDLL(path).omp_set_max_active_levels(8)
    p = presets.get("nbody", "sparse", "uint8")
    tf = engine.TransferFunction(p.table, p.domain)
    phases = [engine.build_lbvh(volume, tf, mode="range", cache=False, leaves="brick")[1].phases for _ in range(builds)]
    numba = sys.modules.get("numba")
    layer = numba.threading_layer() if numba is not None and how == "generated" else "not started"
    print(json.dumps({"layer": layer, "phases": phases[3:]}))
""")


def run_child(how: str, size: int, builds: int, cache_dir: str) -> dict:
    """Runs one measuring process; returns its numba layer and per-build phase times."""
    env = {**os.environ, "BVHBENCH_CACHE": cache_dir}
    done = subprocess.run(
        [sys.executable, "-c", CHILD, how, str(size), str(builds)], env=env, capture_output=True, text=True, check=True
    )
    return json.loads(done.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    """Measures the three processes and prints their phase medians and ratios against the cached one."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=128, help="n-body volume edge (default 128)")
    parser.add_argument("--builds", type=int, default=30, help="range builds per process (default 30)")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="bvhbench-bench-pools-") as cache_dir:
        results = {
            how: run_child(how, args.size, args.builds, cache_dir) for how in ("generated", "cached", "nesting on")
        }
    medians = {how: {p: median(b[p] for b in r["phases"]) for p in PHASES} for how, r in results.items()}
    print(f"n-body {args.size}^3, range builds, median ms per phase over {args.builds - 3} builds (3 discarded)")
    print(f"{'process':<12} {'numba layer':<12} " + " ".join(f"{p:>9}" for p in PHASES))
    for how, m in medians.items():
        print(f"{how:<12} {results[how]['layer']:<12} " + " ".join(f"{m[p]:>9.4f}" for p in PHASES))
    for how in ("generated", "nesting on"):
        print(f"{how + ' / cached':<25} " + " ".join(f"{medians[how][p] / medians['cached'][p]:>9.2f}" for p in PHASES))
    return 0


if __name__ == "__main__":
    sys.exit(main())
