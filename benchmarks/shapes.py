"""Tree-shape benchmark (not a test): the CPU-proxy targets of the traversal work, in one run.

    python -m benchmarks.shapes [--sizes 512 1024] [--image 256] [--time-sizes 128 256] [--repeats 5]

1. Counters (the same on every backend): on the n-body volumes (sparse preset, range mode) at
   --sizes, from the axis view (0, 0, 0) and the rotated view (20, 30, 0), every named tree
   shape's node fetches, box tests, leaves entered and samples per ray entering the volume, and
   their ratios to the binary one-brick-per-leaf tree; targets: fetches <= 1/3 and leaves <= 1/2.
   Beside them, the floor of any tree whose leaves are exact boxes (no empty brick inside):
   per ray, the runs of consecutive samples in non-empty bricks up to where naive marching
   stops. Samples of one run may share a leaf; two runs never can, since a box holding both
   would hold the empty samples between them. So no exact-box tree enters fewer leaves (up to
   samples on brick faces), and the ratio of the floor to the binary tree's leaves says how
   far any exact merging could go.
2. CPU render time of each shape against the binary tree on the quick suite's volumes (n-body
   at --time-sizes and the aneurism-like 256^3), three views. Time is the process CPU time of a
   render on one thread, the minimum over --repeats interleaved rounds: on a shared machine wall
   time mostly measures the neighbours. Target: not worse than the binary tree (ratio printed;
   'not worse' is read as <= 1.03, the spread of this measure here).
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

import engine
from benchmarks.common import benchmark_parser
from datasets_gen import cache, presets

VIEWS = {"axis": (0.0, 0.0, 0.0), "rotated": (20.0, 30.0, 0.0)}
TIME_VIEWS = ((0.0, 0.0, 0.0), (30.0, 45.0, 0.0), (90.0, 20.0, 60.0))
TIME_TOLERANCE = 1.03


def _scene(dataset: str, size: int):
    arr = np.asarray(cache.get_or_generate(dataset, size, "uint8", 0).array)
    p = presets.get(dataset, "sparse", dtype="uint8")
    return engine.Volume(arr), engine.TransferFunction(p.table, p.domain)


def exact_leaf_floor(mask: np.ndarray, brick_size: int, rays: dict, samples_taken: np.ndarray, step: float) -> int:
    """Sum over rays of the runs of consecutive samples in non-empty bricks (see the module doc).

    mask: (bnz, bny, bnx) non-empty bricks; rays: engine.ray_setup's dict; samples_taken: the
    samples naive marching took per pixel (it stops at early termination), so later runs count not.
    """
    e = rays["entry"].reshape(-1, 3).astype(np.float64)
    d = rays["dir"].reshape(-1, 3).astype(np.float64)
    n = np.minimum(samples_taken.reshape(-1), rays["samples"].reshape(-1)).astype(np.int64)
    hi = np.array(mask.shape[::-1]) - 1
    total = 0
    chunk = 2048
    for s in range(0, len(n), chunk):
        nn = n[s : s + chunk]
        m = int(nn.max(initial=0))
        if m == 0:
            continue
        t = np.arange(m) * float(step)
        pos = e[s : s + chunk, None, :] + t[None, :, None] * d[s : s + chunk, None, :]
        b = np.clip(np.floor(pos / brick_size).astype(np.int64), 0, hi)
        f = mask[b[..., 2], b[..., 1], b[..., 0]] & (np.arange(m)[None, :] < nn[:, None])
        total += int(np.count_nonzero(f[:, 0])) + int(np.count_nonzero(f[:, 1:] & ~f[:, :-1]))
    return total


def counters(sizes, image: int, log=print) -> list[dict]:
    """Per size, view and shape: counters per ray entering the volume and ratios to binary."""
    rows = []
    for size in sizes:
        volume, tf = _scene("nbody", size)
        trees = {name: engine.build_lbvh(volume, tf, **opts)[0] for name, opts in engine.NAMED_SHAPES.items()}
        mask = volume.classify(tf, "range").mask()
        for view, rot in VIEWS.items():
            cam = engine.OrthoCamera.fit(volume, image, image, rot)
            _, naive = engine.render(volume, tf, cam, None, path="naive", pixel_stats=True)
            runs = exact_leaf_floor(
                mask, volume.brick_size, engine.ray_setup(volume, cam), naive.pixel_stats["samples"], 0.5
            )
            floor = runs / max(naive.rays_in_volume, 1)
            base = None
            for name, tree in trees.items():
                _, info = engine.render(volume, tf, cam, tree, path="bvh")
                pr = info.per_ray()
                base = base or pr
                rows.append(
                    {
                        "size": size,
                        "view": view,
                        "shape": name,
                        **pr,
                        "fetch_ratio": pr["fetches"] / base["fetches"],
                        "leaf_ratio": pr["leaves"] / base["leaves"],
                        "sample_ratio": pr["samples"] / base["samples"],
                        "leaf_floor": floor,
                        "leaf_floor_ratio": floor / base["leaves"],
                    }
                )
                log(
                    f"{size}^3 {view:8s} {name:17s} fetches {pr['fetches']:7.1f} ({rows[-1]['fetch_ratio']:.2f}) "
                    f"tests {pr['box_tests']:7.1f} leaves {pr['leaves']:6.2f} ({rows[-1]['leaf_ratio']:.2f}) "
                    f"samples {pr['samples']:7.1f} ({rows[-1]['sample_ratio']:.2f}) skips {pr['skips']:5.1f}"
                )
            log(f"{size}^3 {view:8s} exact-box floor   leaves {floor:6.2f} ({rows[-1]['leaf_floor_ratio']:.2f})")
    return rows


def cpu_times(sizes, image: int, repeats: int, log=print) -> list[dict]:
    """Per quick-suite volume and view: each shape's CPU time over the binary tree's (1 thread)."""
    engine._backend.set_thread_count("cpu", 1)
    rows = []
    for dataset, size in [("nbody", s) for s in sizes] + [("aneurism", 256)]:
        volume, tf = _scene(dataset, size)
        trees = {name: engine.build_lbvh(volume, tf, **opts)[0] for name, opts in engine.NAMED_SHAPES.items()}
        for rot in TIME_VIEWS:
            cam = engine.OrthoCamera.fit(volume, image, image, rot)
            best = {name: float("inf") for name in trees}
            for _ in range(repeats):
                for name, tree in trees.items():
                    start = time.process_time()
                    engine.render(volume, tf, cam, tree, path="bvh")
                    best[name] = min(best[name], (time.process_time() - start) * 1e3)
            for name in trees:
                rows.append(
                    {
                        "dataset": dataset,
                        "size": size,
                        "view": list(rot),
                        "shape": name,
                        "cpu_ms": best[name],
                        "ratio": best[name] / best["binary"],
                    }
                )
            log(f"{dataset}{size} {str(rot):18s} " + " ".join(f"{n}={best[n] / best['binary']:.2f}" for n in trees))
    return rows


def summary(count_rows: list[dict], time_rows: list[dict]) -> list[dict]:
    """Per shape: worst fetch and leaf ratios over sizes and views, worst CPU time ratio, verdicts."""
    out = []
    for name in engine.NAMED_SHAPES:
        c = [r for r in count_rows if r["shape"] == name]
        t = [r for r in time_rows if r["shape"] == name]
        fetch = max(r["fetch_ratio"] for r in c) if c else float("nan")
        leaf = max(r["leaf_ratio"] for r in c) if c else float("nan")
        slow = max(r["ratio"] for r in t) if t else float("nan")
        out.append(
            {
                "shape": name,
                "worst_fetch_ratio": fetch,
                "worst_leaf_ratio": leaf,
                "worst_cpu_time_ratio": slow,
                "fetch_pass": fetch <= 1 / 3,
                "leaf_pass": leaf <= 0.5,
                "time_pass": slow <= TIME_TOLERANCE,
            }
        )
    return out


def mark(ok: bool) -> str:
    """PASS or MISS."""
    return "PASS" if ok else "MISS"


def main(argv=None) -> int:
    ap = benchmark_parser(
        __doc__, sizes=[512, 1024], image=256, repeats=5, backend=None, sizes_help="n-body sizes of the counter rows"
    )
    ap.add_argument("--time-sizes", type=int, nargs="+", default=[128, 256], help="n-body sizes of the time rows")
    ap.add_argument("--out", type=Path, default=Path("reports/bench/shapes_cpu.json"))
    args = ap.parse_args(argv)
    count_rows = counters(args.sizes, args.image)
    time_rows = cpu_times(args.time_sizes, args.image, args.repeats)
    table = summary(count_rows, time_rows)
    print(
        f"\n{'shape':<18} {'fetches/binary':>14} {'leaves/binary':>13} {'CPU time/binary':>15}  "
        f"(worst over sizes and views; targets <= 0.333, <= 0.5, <= {TIME_TOLERANCE})"
    )
    for r in table:
        print(
            f"{r['shape']:<18} {r['worst_fetch_ratio']:>9.3f} {mark(r['fetch_pass'])} {r['worst_leaf_ratio']:>8.3f} "
            f"{mark(r['leaf_pass'])} {r['worst_cpu_time_ratio']:>10.3f} {mark(r['time_pass'])}"
        )
    floors = [r["leaf_floor_ratio"] for r in count_rows]
    print(f"{'exact-box floor':<18} {'':>14} {max(floors):>8.3f}       (fewest leaves any exact-box tree can enter)")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(
        json.dumps(
            {"machine": engine.device_info("cpu"), "counters": count_rows, "cpu_times": time_rows, "summary": table},
            indent=2,
            default=float,
        )
    )
    print(f"\nwrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
