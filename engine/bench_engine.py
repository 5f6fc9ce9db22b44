"""Engine benchmark: per-phase build times and bricks/s at 256^3 and 512^3, and naive vs BVH
render time of a 512x512 image, on one backend; prints a table and writes JSON.

    python -m engine.bench_engine [--backend cpu|cuda] [--sizes 256 512] [--out FILE]

Volumes come from datasets_gen's n-body generator with its sparse preset (`--source nbody`,
the default) or from a labelled stand-in of clustered blobs (`--source standin`).
Timings: one warm-up, then the median of --repeats runs. Not a test: nothing is asserted.
"""
from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

import engine
from engine import ceilings


def clustered_standin(size: int, seed: int = 0) -> tuple[np.ndarray, engine.TransferFunction]:
    """Stand-in sparse volume: log-density of Gaussian clusters along random filaments (uint8)."""
    rng = np.random.default_rng(seed)
    vol = np.zeros((size, size, size), np.float32)
    centres = rng.uniform(0.05, 0.95, (max(8, size // 8), 3)) * size
    radius = size / 64.0
    r = int(4 * radius) + 1
    g = np.arange(-r, r + 1, dtype=np.float32)
    kernel = np.exp(-(g[:, None, None] ** 2 + g[None, :, None] ** 2 + g[None, None, :] ** 2) / (2 * radius**2))
    for c in centres.astype(int):
        lo = np.maximum(c - r, 0)
        hi = np.minimum(c + r + 1, size)
        k = kernel[lo[2] - c[2] + r: hi[2] - c[2] + r, lo[1] - c[1] + r: hi[1] - c[1] + r, lo[0] - c[0] + r: hi[0] - c[0] + r]
        vol[lo[2]:hi[2], lo[1]:hi[1], lo[0]:hi[0]] += k * rng.uniform(0.5, 1.0)
    arr = np.clip(vol * 255, 0, 255).astype(np.uint8)
    tf = engine.TransferFunction.from_points([(0, 0, 0, 0, 0), (40, 0.2, 0.3, 0.9, 0.0), (120, 0.9, 0.6, 0.2, 0.3),
                                              (255, 1, 1, 1, 0.9)], (0, 255), n=256)
    return arr, tf


def nbody_volume(size: int, seed: int = 0):
    """n-body volume (uint8) and its sparse preset from datasets_gen."""
    from datasets_gen import nbody, presets

    data = nbody.generate(size, dtype="uint8", seed=seed)
    preset = presets.get("nbody", "sparse", dtype="uint8")
    arr = np.asarray(getattr(data, "array", data))
    return arr, engine.TransferFunction(preset.table, preset.domain)


def _median(values):
    return statistics.median(values) if values else float("nan")


def bench_size(size: int, backend: str, source: str, repeats: int, image: int) -> dict:
    t0 = time.perf_counter()
    arr, tf = nbody_volume(size) if source == "nbody" else clustered_standin(size)
    gen_s = time.perf_counter() - t0
    vol = engine.Volume(arr, backend=backend)
    row = {"size": size, "source": source, "generate_s": gen_s, "upload_ms": vol.upload_ms,
           "brick_ranges_ms": vol.ranges_ms, "bricks_total": vol.brick_count, "modes": {}}
    for mode in ("range", "vote", "paper"):
        for refit in ("bottom_up", "walk_to_root") if mode == "range" else ("bottom_up",):
            runs = []
            engine.build_lbvh(vol, tf, mode=mode, refit=refit, cache=False)
            for _ in range(repeats):
                tree, info = engine.build_lbvh(vol, tf, mode=mode, refit=refit, cache=False)
                runs.append(info)
            phases = {p: _median([r.phases[p] for r in runs]) for p in engine.PHASES}
            total = _median([r.total_ms for r in runs])
            post = sum(v for k, v in phases.items() if k != "classify")
            n = runs[0].bricks_nonempty
            row["modes"][f"{mode}/{refit}"] = {
                "phases_ms": phases, "build_ms": total, "bricks_nonempty": n,
                "bricks_per_s_build": n / (total / 1e3) if total > 0 else None,
                "bricks_per_s_post_classify": n / (post / 1e3) if post > 0 else None,
                "classify_bricks_per_s": vol.brick_count / (phases["classify"] / 1e3) if phases["classify"] > 0 else None,
            }
    n = row["modes"]["range/bottom_up"]["bricks_nonempty"]
    bare_sort = ceilings.sort_pairs_ms(backend, max(n, 1))
    row["ceilings"] = {"copy_gbs": ceilings.copy_bandwidth_gbs(backend, 1 << 30 if backend == "cuda" else 1 << 28),
                       "bare_sort_ms": bare_sort, "sort_over_bare": row["modes"]["range/bottom_up"]["phases_ms"]["sort"] / bare_sort}
    vote_ms = row["modes"]["vote/bottom_up"]["phases_ms"]["classify"]
    row["ceilings"]["vote_read_gbs"] = arr.nbytes / (vote_ms * 1e6) if vote_ms > 0 else None
    tree, _ = engine.build_lbvh(vol, tf, mode="range")
    cam = engine.OrthoCamera.fit(vol, image, image, (20, 30, 0))
    renders = {}
    for name, accel in (("naive", None), ("bvh", tree)):
        engine.render(vol, tf, cam, accel, path="bvh")
        times, info = [], None
        for _ in range(repeats):
            img, info = engine.render(vol, tf, cam, accel, path="bvh")
            times.append(info.ms)
        renders[name] = {"ms": _median(times), "samples": info.samples, "leaves": info.leaves, "nodes": info.nodes,
                         "fetches": info.fetches, "per_ray": info.per_ray(), "path": info.path,
                         "samples_per_s": info.samples / (_median(times) / 1e3)}
    renders["speedup_bvh_over_naive"] = renders["naive"]["ms"] / renders["bvh"]["ms"]
    renders["image"] = f"{image}x{image}"
    row["render"] = renders
    row["shapes"] = bench_shapes(vol, tf, cam, renders["naive"]["ms"], repeats)
    return row


BENCH_SHAPES = ("binary", "merged", "wide8", "merged-wide8", "merged0.75-wide8")


def bench_shapes(vol, tf, cam, naive_ms: float, repeats: int) -> dict:
    """Per tree shape: range rebuild with its shape phase, forced-tree and automatic renders,
    and the counters per ray entering the volume (the same on every backend)."""
    out = {}
    for name in BENCH_SHAPES:
        opts = engine.NAMED_SHAPES[name]
        builds = [engine.build_lbvh(vol, tf, mode="range", cache=False, **opts) for _ in range(repeats + 1)][1:]
        tree = builds[-1][0]
        entry = {"build_ms": _median([i.total_ms for _, i in builds]),
                 "shape_ms": _median([i.phases["shape"] for _, i in builds])}
        for path in ("bvh", "auto"):
            engine.render(vol, tf, cam, tree, path=path)
            runs = [engine.render(vol, tf, cam, tree, path=path)[1] for _ in range(repeats)]
            info = runs[-1]
            entry[path] = {"ms": _median([r.ms for r in runs]), "path": info.path, "per_ray": info.per_ray()}
        entry["speedup_auto_over_naive"] = naive_ms / entry["auto"]["ms"] if entry["auto"]["ms"] > 0 else None
        out[name] = entry
    return out


def print_table(rows):
    widths = (9, 8, 7, 7, 7, 7, 7, 7)
    print(f"\n{'size':>5} {'mode/refit':<18} " + " ".join(f"{p:>{w}}" for p, w in zip(engine.PHASES, widths))
          + f" {'build ms':>9} {'bricks':>8} {'Mbricks/s':>9}")
    for row in rows:
        for key, m in row["modes"].items():
            p = m["phases_ms"]
            rate = (m["bricks_per_s_build"] or 0) / 1e6
            print(f"{row['size']:>5} {key:<18} " + " ".join(f"{p[k]:>{w}.3f}" for k, w in
                  zip(engine.PHASES, widths)) + f" {m['build_ms']:>9.3f} {m['bricks_nonempty']:>8} {rate:>9.2f}")
    print(f"\n{'size':>5} {'image':>9} {'naive ms':>10} {'bvh ms':>10} {'speedup':>8} {'naive Msamples':>15} {'bvh Msamples':>13}")
    for row in rows:
        r = row["render"]
        print(f"{row['size']:>5} {r['image']:>9} {r['naive']['ms']:>10.2f} {r['bvh']['ms']:>10.2f} "
              f"{r['speedup_bvh_over_naive']:>8.2f} {r['naive']['samples'] / 1e6:>15.2f} {r['bvh']['samples'] / 1e6:>13.2f}")
    print(f"\n{'size':>5} {'shape':<17} {'build ms':>9} {'shape ms':>9} {'tree ms':>9} {'auto ms':>9} {'auto path':<10} "
          f"{'x naive':>8} {'fetch/ray':>9} {'tests/ray':>9} {'leaves/ray':>10} {'samples/ray':>11}")
    for row in rows:
        for name, sh in row.get("shapes", {}).items():
            pr = sh["bvh"]["per_ray"]
            print(f"{row['size']:>5} {name:<17} {sh['build_ms']:>9.3f} {sh['shape_ms']:>9.3f} {sh['bvh']['ms']:>9.2f} "
                  f"{sh['auto']['ms']:>9.2f} {sh['auto']['path']:<10} {sh['speedup_auto_over_naive'] or 0:>8.2f} "
                  f"{pr['fetches']:>9.1f} {pr['box_tests']:>9.1f} {pr['leaves']:>10.2f} {pr['samples']:>11.1f}")
    print(f"\n{'size':>5} {'copy GB/s':>10} {'vote read GB/s':>15} {'bare sort ms':>13} {'sort/bare':>10}")
    for row in rows:
        c = row["ceilings"]
        print(f"{row['size']:>5} {c['copy_gbs']:>10.1f} {c['vote_read_gbs'] or 0:>15.1f} {c['bare_sort_ms']:>13.3f} "
              f"{c['sort_over_bare']:>10.2f}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--backend", default="cpu", choices=engine._backend.BACKENDS)
    ap.add_argument("--sizes", type=int, nargs="+", default=[256, 512])
    ap.add_argument("--source", choices=("nbody", "standin"), default="nbody")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--image", type=int, default=512)
    ap.add_argument("--out", type=Path, default=Path("reports/bench_engine.json"))
    args = ap.parse_args(argv)
    rows = []
    for size in args.sizes:
        print(f"[bench] {args.backend} {size}^3 ({args.source}) ...", flush=True)
        rows.append(bench_size(size, args.backend, args.source, args.repeats, args.image))
    result = {"machine": {"platform": platform.platform(), "python": sys.version.split()[0],
                          **engine.device_info(args.backend)}, "rows": rows}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2))
    print_table(rows)
    print(f"\nwrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
