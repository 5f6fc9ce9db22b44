"""Engine benchmark: per-phase build times and bricks/s at 256^3 and 512^3, and naive vs BVH
render time of a 512x512 image, on one backend; prints a table and writes JSON.

    python -m benchmarks.engine [--backend cpu|cuda] [--sizes 256 512] [--out FILE]
                                  [--build-sizes 256 512 1024] [--threads 1 2]

Memory-floor rows (all measured in the same run as their ceilings, once per thread count):
vote/paper classification of uint8, uint16 and float32 copies of each volume against one read
of it at the measured copy bandwidth (target <= 5x, aim 2x), and the LBVH build after
classification (range mode, the builder call alone) against obvhs `fastest` (target: 2x
faster) and Embree's commit (10x faster) on the same bricks, with the sort against the bare
sort of as many pairs (cpu backend; obvhs and Embree rows need cargo and embreex).

Volumes come from datasets_gen's n-body generator with its sparse preset (`--source nbody`,
the default) or from a labelled stand-in of clustered blobs (`--source standin`).
Timings: one warm-up, then the median of --repeats runs. Not a test: nothing is asserted.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

import engine
from baselines import obvhs
from baselines.embree import EmbreeBrickScene
from benchmarks.common import PER_RAY_HEADER, benchmark_parser, median, per_ray_cells, write_json
from datasets_gen import cache, nbody, presets
from engine import ceilings
from engine.scenes import clustered_standin


def nbody_volume(size: int, seed: int = 0):
    """n-body volume (uint8) and its sparse preset from datasets_gen."""
    data = nbody.generate(size, dtype="uint8", seed=seed)
    preset = presets.get("nbody", "sparse", dtype="uint8")
    arr = np.asarray(getattr(data, "array", data))
    return arr, engine.TransferFunction(preset.table, preset.domain)


def bench_size(size: int, backend: str, source: str, repeats: int, image: int) -> dict:
    t0 = time.perf_counter()
    arr, tf = nbody_volume(size) if source == "nbody" else clustered_standin(size)
    gen_s = time.perf_counter() - t0
    vol = engine.Volume(arr, backend=backend)
    row = {
        "size": size,
        "source": source,
        "generate_s": gen_s,
        "upload_ms": vol.upload_ms,
        "brick_ranges_ms": vol.ranges_ms,
        "bricks_total": vol.brick_count,
        "modes": {},
    }
    for mode in ("range", "vote", "paper"):
        for refit in ("bottom_up", "walk_to_root") if mode == "range" else ("bottom_up",):
            runs = []
            engine.build_lbvh(vol, tf, mode=mode, refit=refit, cache=False, leaves="brick")
            for _ in range(repeats):
                tree, info = engine.build_lbvh(vol, tf, mode=mode, refit=refit, cache=False, leaves="brick")
                runs.append(info)
            phases = {p: median([r.phases[p] for r in runs]) for p in engine.PHASES}
            total = median([r.total_ms for r in runs])
            post = sum(v for k, v in phases.items() if k != "classify")
            n = runs[0].bricks_nonempty
            row["modes"][f"{mode}/{refit}"] = {
                "phases_ms": phases,
                "build_ms": total,
                "bricks_nonempty": n,
                "bricks_per_s_build": n / (total / 1e3) if total > 0 else None,
                "bricks_per_s_post_classify": n / (post / 1e3) if post > 0 else None,
                "classify_bricks_per_s": vol.brick_count / (phases["classify"] / 1e3)
                if phases["classify"] > 0
                else None,
            }
    n = row["modes"]["range/bottom_up"]["bricks_nonempty"]
    bare_sort = ceilings.sort_pairs_ms(backend, max(n, 1))
    row["ceilings"] = {
        "copy_gbs": ceilings.copy_bandwidth_gbs(backend, 1 << 30 if backend == "cuda" else 1 << 28),
        "bare_sort_ms": bare_sort,
        "sort_over_bare": row["modes"]["range/bottom_up"]["phases_ms"]["sort"] / bare_sort,
    }
    vote_ms = row["modes"]["vote/bottom_up"]["phases_ms"]["classify"]
    row["ceilings"]["vote_read_gbs"] = arr.nbytes / (vote_ms * 1e6) if vote_ms > 0 else None
    tree, _ = engine.build_lbvh(vol, tf, mode="range", leaves="brick")
    cam = engine.OrthoCamera.fit(vol, image, image, (20, 30, 0))
    renders = {}
    for name, accel in (("naive", None), ("bvh", tree)):
        engine.render(vol, tf, cam, accel, path="bvh")
        times, info = [], None
        for _ in range(repeats):
            img, info = engine.render(vol, tf, cam, accel, path="bvh")
            times.append(info.ms)
        renders[name] = {
            "ms": median(times),
            "samples": info.samples,
            "leaves": info.leaves,
            "box_tests": info.box_tests,
            "fetches": info.fetches,
            "per_ray": info.per_ray(),
            "path": info.path,
            "samples_per_s": info.samples / (median(times) / 1e3),
        }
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
        entry = {
            "build_ms": median([i.total_ms for _, i in builds]),
            "shape_ms": median([i.phases["shape"] for _, i in builds]),
        }
        for path in ("bvh", "auto"):
            engine.render(vol, tf, cam, tree, path=path)
            runs = [engine.render(vol, tf, cam, tree, path=path)[1] for _ in range(repeats)]
            info = runs[-1]
            entry[path] = {"ms": median([r.ms for r in runs]), "path": info.path, "per_ray": info.per_ray()}
        entry["speedup_auto_over_naive"] = naive_ms / entry["auto"]["ms"] if entry["auto"]["ms"] > 0 else None
        out[name] = entry
    return out


def _timed(fn, repeats):
    """Median ms of fn() (which returns its own ms) after one warm-up."""
    fn()
    return median([fn() for _ in range(repeats)])


def scaled_copies(arr: np.ndarray, tf):
    """uint8, uint16 (x257) and float32 copies of a uint8 volume, with the transfer function for each."""
    lo, hi = tf.domain
    yield "uint8", arr, tf
    yield "uint16", arr.astype(np.uint16) * np.uint16(257), engine.TransferFunction(tf.table, (lo * 257, hi * 257))
    yield "float32", arr.astype(np.float32), tf


def classify_floor(arr: np.ndarray, tf, backend: str, copy_gbs: float, repeats: int) -> list[dict]:
    """vote/paper classification per voxel type against one read of the volume at copy bandwidth."""
    out = []
    for dtype, data, dtf in scaled_copies(arr, tf):
        vol = engine.Volume(data, backend=backend)
        read_ms = data.nbytes / (copy_gbs * 1e6)
        for mode in ("vote", "paper"):
            ms = _timed(lambda: vol.classify(dtf, mode).classify_ms, repeats)
            out.append(
                {
                    "dtype": dtype,
                    "mode": mode,
                    "ms": ms,
                    "bytes": data.nbytes,
                    "read_ms": read_ms,
                    "gbs": data.nbytes / (ms * 1e6),
                    "x_read": ms / read_ms,
                    "fraction_of_copy": read_ms / ms,
                }
            )
        del vol
    return out


def build_floor(arr: np.ndarray, tf, backend: str, repeats: int, baselines: bool) -> dict:
    """LBVH build after classification (range mode) against obvhs fastest and Embree on the same bricks."""
    vol = engine.Volume(arr, backend=backend)
    infos = []
    engine.build_lbvh(vol, tf, mode="range", cache=False, leaves="brick")
    for _ in range(repeats):
        infos.append(engine.build_lbvh(vol, tf, mode="range", cache=False, leaves="brick")[1])
    post = median([sum(v for k, v in i.phases.items() if k != "classify") for i in infos])
    n = infos[0].bricks_nonempty
    row = {
        "bricks": n,
        "lbvh_post_classify_ms": post,
        "lbvh_build_ms": median([i.total_ms for i in infos]),
        "sort_ms": median([i.phases["sort"] for i in infos]),
        "bare_sort_ms": ceilings.sort_pairs_ms(backend, max(n, 1)),
    }
    row["sort_over_bare"] = row["sort_ms"] / row["bare_sort_ms"]
    if baselines:
        bricks = vol.classify(tf, mode="range")
        try:
            row["obvhs_fastest_ms"] = obvhs.build(bricks, "fastest", max_prims_per_leaf=1, repeats=repeats).timings_ms[
                "builder"
            ]
            row["obvhs_over_lbvh"] = row["obvhs_fastest_ms"] / post
        except Exception as err:  # no cargo / crate build failure: report, don't stop the run
            row["obvhs_error"] = str(err)[:120]
        try:
            row["embree_commit_ms"] = median(
                [
                    EmbreeBrickScene.from_brick_set(bricks, vol.dims).timings_ms["commit"]
                    for _ in range(max(1, min(repeats, 3)))
                ]
            )
            row["embree_over_lbvh"] = row["embree_commit_ms"] / post
        except Exception as err:
            row["embree_error"] = str(err)[:120]
    return row


def floor_rows(sizes, build_sizes, backend: str, repeats: int, threads: list[int]) -> dict:
    """Memory-floor rows for every thread count: ceilings, classification and build (see the module doc)."""
    out = {"threads": {}}
    volumes = {}
    for size in sorted(set(sizes) | set(build_sizes)):
        volumes[size] = np.asarray(cache.get_or_generate("nbody", size, "uint8", 0).array)
    tf = nbody_volume_tf()
    for t in threads:
        engine._backend.set_thread_count(backend, t)
        copy_gbs = ceilings.copy_bandwidth_gbs(backend, 1 << 30 if backend == "cuda" else 1 << 28)
        rows = {"copy_gbs": copy_gbs, "classify": {}, "build": {}}
        for size in sizes:
            print(f"[bench] floor {backend} {t} threads classify {size}^3 ...", flush=True)
            rows["classify"][size] = classify_floor(volumes[size], tf, backend, copy_gbs, repeats)
        for size in build_sizes:
            print(f"[bench] floor {backend} {t} threads build {size}^3 ...", flush=True)
            rows["build"][size] = build_floor(volumes[size], tf, backend, repeats, backend == "cpu")
        out["threads"][t] = rows
    engine._backend.set_thread_count(backend, max(threads))
    return out


def nbody_volume_tf():
    """The n-body sparse preset (uint8) as a TransferFunction."""
    preset = presets.get("nbody", "sparse", dtype="uint8")
    return engine.TransferFunction(preset.table, preset.domain)


def print_floor(floor):
    def fmt(v, spec):
        return format(v, spec) if isinstance(v, (int, float)) else "-".rjust(int(spec.split(".")[0].lstrip(">") or 1))

    print(
        f"\n{'thr':>3} {'size':>5} {'dtype':>8} {'mode':>5} {'ms':>8} {'GB/s':>7} {'1 read ms':>9} {'x read':>7} "
        f"{'of copy':>7}   (target x read <= 5, aim 2)"
    )
    for t, rows in floor["threads"].items():
        for size, items in rows["classify"].items():
            for c in items:
                print(
                    f"{t:>3} {size:>5} {c['dtype']:>8} {c['mode']:>5} {c['ms']:>8.2f} {c['gbs']:>7.1f} {c['read_ms']:>9.2f} "
                    f"{c['x_read']:>7.2f} {c['fraction_of_copy']:>7.2f}   copy {rows['copy_gbs']:.1f} GB/s"
                )
    print(
        f"\n{'thr':>3} {'size':>5} {'bricks':>7} {'lbvh ms':>8} {'obvhs ms':>9} {'embree ms':>10} {'obvhs/lbvh':>10} "
        f"{'embree/lbvh':>11} {'sort ms':>8} {'bare ms':>8} {'sort/bare':>9}   (lbvh: after classify; targets 2x, 10x)"
    )
    for t, rows in floor["threads"].items():
        for size, b in rows["build"].items():
            print(
                f"{t:>3} {size:>5} {b['bricks']:>7} {b['lbvh_post_classify_ms']:>8.3f} {fmt(b.get('obvhs_fastest_ms'), '>9.3f')} "
                f"{fmt(b.get('embree_commit_ms'), '>10.2f')} {fmt(b.get('obvhs_over_lbvh'), '>10.2f')} "
                f"{fmt(b.get('embree_over_lbvh'), '>11.1f')} {b['sort_ms']:>8.3f} {b['bare_sort_ms']:>8.3f} {b['sort_over_bare']:>9.2f}"
            )


def print_render_bound(rows):
    """Naive vs BVH sample rates and the bound on the BVH speed-up: if skipping were free, the
    BVH frame would cost the naive one times the fraction of samples it keeps. The rest of the
    BVH frame (its time minus its samples at the naive rate) is traversal: per node visited."""
    print(
        f"\n{'size':>5} {'naive Ms/s':>11} {'bvh Ms/s':>9} {'kept':>6} {'bound x':>8} {'speedup':>8} {'of bound':>8} "
        f"{'march ms':>9} {'rest ms':>8} {'Mtests':>7} {'ns/test':>8}"
    )
    for row in rows:
        r = row["render"]
        kept = r["bvh"]["samples"] / r["naive"]["samples"] if r["naive"]["samples"] else float("nan")
        bound = 1.0 / kept if kept > 0 else float("nan")
        march_ms = r["bvh"]["samples"] / r["naive"]["samples_per_s"] * 1e3
        rest_ms = r["bvh"]["ms"] - march_ms
        box_tests = r["bvh"]["box_tests"] or 0
        print(
            f"{row['size']:>5} {r['naive']['samples_per_s'] / 1e6:>11.2f} {r['bvh']['samples_per_s'] / 1e6:>9.2f} "
            f"{kept:>6.3f} {bound:>8.2f} {r['speedup_bvh_over_naive']:>8.2f} {r['speedup_bvh_over_naive'] / bound:>8.2f} "
            f"{march_ms:>9.1f} {rest_ms:>8.1f} {box_tests / 1e6:>7.2f} {rest_ms * 1e6 / box_tests if box_tests else float('nan'):>8.1f}"
        )


def print_table(rows):
    widths = (9, 8, 7, 7, 7, 7, 7, 7)
    print(
        f"\n{'size':>5} {'mode/refit':<18} "
        + " ".join(f"{p:>{w}}" for p, w in zip(engine.PHASES, widths))
        + f" {'build ms':>9} {'bricks':>8} {'Mbricks/s':>9}"
    )
    for row in rows:
        for key, m in row["modes"].items():
            p = m["phases_ms"]
            rate = (m["bricks_per_s_build"] or 0) / 1e6
            print(
                f"{row['size']:>5} {key:<18} "
                + " ".join(f"{p[k]:>{w}.3f}" for k, w in zip(engine.PHASES, widths))
                + f" {m['build_ms']:>9.3f} {m['bricks_nonempty']:>8} {rate:>9.2f}"
            )
    print(
        f"\n{'size':>5} {'image':>9} {'naive ms':>10} {'bvh ms':>10} {'speedup':>8} {'naive Msamples':>15} {'bvh Msamples':>13}"
    )
    for row in rows:
        r = row["render"]
        print(
            f"{row['size']:>5} {r['image']:>9} {r['naive']['ms']:>10.2f} {r['bvh']['ms']:>10.2f} "
            f"{r['speedup_bvh_over_naive']:>8.2f} {r['naive']['samples'] / 1e6:>15.2f} {r['bvh']['samples'] / 1e6:>13.2f}"
        )
    print(
        f"\n{'size':>5} {'shape':<17} {'build ms':>9} {'shape ms':>9} {'tree ms':>9} {'auto ms':>9} {'auto path':<10} "
        f"{'x naive':>8} {PER_RAY_HEADER}"
    )
    for row in rows:
        for name, sh in row.get("shapes", {}).items():
            pr = sh["bvh"]["per_ray"]
            print(
                f"{row['size']:>5} {name:<17} {sh['build_ms']:>9.3f} {sh['shape_ms']:>9.3f} {sh['bvh']['ms']:>9.2f} "
                f"{sh['auto']['ms']:>9.2f} {sh['auto']['path']:<10} {sh['speedup_auto_over_naive'] or 0:>8.2f} "
                f"{per_ray_cells(pr)}"
            )
    print(f"\n{'size':>5} {'copy GB/s':>10} {'vote read GB/s':>15} {'bare sort ms':>13} {'sort/bare':>10}")
    for row in rows:
        c = row["ceilings"]
        print(
            f"{row['size']:>5} {c['copy_gbs']:>10.1f} {c['vote_read_gbs'] or 0:>15.1f} {c['bare_sort_ms']:>13.3f} "
            f"{c['sort_over_bare']:>10.2f}"
        )


def main(argv=None) -> int:
    ap = benchmark_parser(__doc__, sizes=[256, 512], image=512, repeats=3)
    ap.add_argument("--source", choices=("nbody", "standin"), default="nbody")
    ap.add_argument("--out", type=Path, default=Path("reports/bench_engine.json"))
    ap.add_argument(
        "--build-sizes",
        type=int,
        nargs="*",
        default=[256, 512, 1024],
        help="sizes of the LBVH-vs-obvhs/Embree build rows (n-body from the datasets_gen cache)",
    )
    ap.add_argument(
        "--threads",
        type=int,
        nargs="*",
        default=None,
        help="thread counts of the memory-floor rows (cpu; default 1 and all)",
    )
    ap.add_argument("--no-floor", dest="floor", action="store_false", help="skip the memory-floor rows")
    args = ap.parse_args(argv)
    rows = []
    for size in args.sizes:
        print(f"[bench] {args.backend} {size}^3 ({args.source}) ...", flush=True)
        rows.append(bench_size(size, args.backend, args.source, args.repeats, args.image))
    result = {"rows": rows}
    if args.floor:
        most = engine.device_info(args.backend)["threads"] or 1
        threads = args.threads or (sorted({1, most}) if args.backend == "cpu" else [most])
        result["floor"] = floor_rows(args.sizes, args.build_sizes, args.backend, args.repeats, threads)
    write_json(args.out, "engine", result, backend=args.backend)
    print_table(rows)
    print_render_bound(rows)
    if args.floor:
        print_floor(result["floor"])
    print(f"\nwrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
