"""Runs each kernel the GPU targets depend on exactly once, for a profiler to attach to:
vote and paper classification, a range build, naive and BVH renders of the n-body volume.

    ncu --kernel-name regex:'byte_runs_kernel|PixelRenderer' --section SpeedOfLight \
        python -m benchmarks.profile_kernels --size 1024 --image 2160

Not a benchmark (no repeats, no timing printed beyond the engine's own): see `python -m benchmarks.gpu`.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

import engine
from datasets_gen import nbody, presets


def main(argv=None) -> int:
    """Generates the volume, then classifies, builds and renders once each."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=1024)
    ap.add_argument("--image", type=int, default=2160)
    ap.add_argument("--backend", default="cuda", choices=engine.BACKENDS)
    ap.add_argument("--generate-on", default="auto", choices=("auto", "gpu", "cpu"))
    args = ap.parse_args(argv)
    arr = np.asarray(nbody.generate(args.size, "uint8", seed=0, device=args.generate_on).array)
    p = presets.get("nbody", "sparse")
    tf = engine.TransferFunction(p.table, p.domain)
    vol = engine.Volume(arr, backend=args.backend)
    for mode in ("vote", "paper"):
        print(mode, "classify ms", vol.classify(tf, mode).classify_ms, flush=True)
    tree, info = engine.build_lbvh(vol, tf, mode="range", cache=False)
    print("range build ms", info.total_ms, "bricks", info.bricks_nonempty, flush=True)
    cam = engine.OrthoCamera.fit(vol, args.image, args.image, (20.0, 30.0, 0.0))
    for name, accel in (("naive", None), ("bvh", tree)):
        _, r = engine.render(vol, tf, cam, accel)
        print(name, "render ms", r.ms, "samples", r.samples, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
