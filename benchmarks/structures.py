"""Benchmark (not a test): PLOC trees and cell grids against the LBVH on the quick suite's
volumes, one backend.

    python -m benchmarks.structures --backend cpu [--sizes 128 256] [--image 256] [--repeats 3]

Per dataset and size, for naive marching, the LBVH (binary and merged-wide8, forced tree path),
PLOC (radius 8 and 16, ordered traversal), the macrocell grid and distance fields: rebuild after
a TF change (median ms), SAH cost of the trees, render (median ms), frame (their sum), per-ray
counters (fetches/cell reads, tests/steps, leaves/bricks, samples) and equality to naive.
Timings on a shared machine are noisy: compare ratios of one run.
"""

from __future__ import annotations


import numpy as np

import engine
from benchmarks.common import PER_RAY_HEADER, benchmark_parser, median, per_ray_cells
from datasets_gen import cache, presets

STRUCTURES = {
    "lbvh": dict(kind="lbvh"),
    "lbvh-merged-wide8": dict(kind="lbvh", leaves="merged", width=8),
    "ploc-r8": dict(kind="ploc", radius=8),
    "ploc-r16": dict(kind="ploc", radius=16),
    "grid-dda": dict(kind="grid", max_radius=1),
    "grid-distance8": dict(kind="grid", max_radius=8),
    "grid-distance16": dict(kind="grid", max_radius=16),
}


def _build(volume, tf, spec):
    opts = {k: v for k, v in spec.items() if k != "kind"}
    if spec["kind"] == "lbvh":
        return engine.build_lbvh(volume, tf, mode="range", cache=False, **opts)
    if spec["kind"] == "ploc":
        return engine.build_ploc(volume, tf, mode="range", **opts)
    return engine.build_grid(volume, tf, mode="range", **opts)


def bench_volume(array, tfs, backend: str, image: int, repeats: int) -> list[dict]:
    """Rows of one volume: naive first, then every structure."""
    volume = engine.Volume(array, backend=backend)
    cam = engine.OrthoCamera.fit(volume, image, image, (30, 45, 0))
    path = {"lbvh": "bvh", "ploc": "auto", "grid": "auto"}

    def render(accel, p="auto"):
        engine.render(volume, tfs[0], cam, accel, path=p)
        runs = [engine.render(volume, tfs[0], cam, accel, path=p) for _ in range(repeats)]
        return runs[-1][0], runs[-1][1], median(i.ms for _, i in runs)

    naive_img, ni, naive_ms = render(None)
    rows = [
        {
            "structure": "naive",
            "build_ms": 0.0,
            "render_ms": naive_ms,
            "frame_ms": naive_ms,
            "equal": True,
            "sah": None,
            **ni.per_ray(),
        }
    ]
    for name, spec in STRUCTURES.items():
        builds = [_build(volume, tfs[r % len(tfs)], spec) for r in range(1 + repeats)]
        build_ms = median(info.total_ms for _, info in builds[1:])
        accel = _build(volume, tfs[0], spec)[0]
        img, info, ms = render(accel, path[spec["kind"]])
        sah = accel.validate().sah_cost if isinstance(accel, engine.Tree) else None
        rows.append(
            {
                "structure": name,
                "build_ms": build_ms,
                "render_ms": ms,
                "frame_ms": build_ms + ms,
                "equal": bool(np.array_equal(img, naive_img)),
                "path": info.path,
                "sah": sah,
                **info.per_ray(),
            }
        )
    return rows


def main(argv=None) -> int:
    """Prints one table per dataset and size."""
    ap = benchmark_parser(__doc__, sizes=[128, 256], image=256, repeats=3)
    ap.add_argument("--datasets", nargs="+", default=["nbody", "aneurism"])
    args = ap.parse_args(argv)
    print(f"device: {engine.device_info(args.backend) if hasattr(engine, 'device_info') else args.backend}")
    for dataset in args.datasets:
        for size in args.sizes:
            if dataset == "aneurism" and size != 256:
                continue
            data = cache.get_or_generate(dataset, size, "uint8", 0)
            p = presets.get(dataset, "sparse", "uint8")
            table = p.table.copy()
            table[:, 3] *= 0.9
            tfs = (engine.TransferFunction(p.table, p.domain), engine.TransferFunction(table, p.domain))
            rows = bench_volume(np.array(data.array), tfs, args.backend, args.image, args.repeats)
            print(f"\n{dataset} {size}^3, {args.image}^2, sparse preset")
            print(
                f"{'structure':<18} {'build':>8} {'sah':>6} {'render':>8} {'frame':>8} {'x naive':>7} {PER_RAY_HEADER} eq"
            )
            for r in rows:
                sah = f"{r['sah']:>6.1f}" if r["sah"] is not None else f"{'-':>6}"
                print(
                    f"{r['structure']:<18} {r['build_ms']:>8.2f} {sah} {r['render_ms']:>8.1f} {r['frame_ms']:>8.1f} "
                    f"{rows[0]['frame_ms'] / r['frame_ms']:>7.2f} {per_ray_cells(r)} {int(r['equal'])}"
                )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
