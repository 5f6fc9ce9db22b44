"""`python -m benchmarks.gpu`: checks and times the engine's GPU targets in one run and writes JSON.

On the n-body volumes of datasets_gen (sparse preset, uint8; generated on the GPU where CuPy
is there) at 1024^3 and 2048^3 with a 2160x2160 orthographic camera, measured side by side:
  - ceilings: device copy bandwidth (bytes read + written per second) and a bare CUB radix sort
    of as many 32-bit key/value pairs as each build has bricks;
  - vote and paper classification (voxel bytes read per second against the copy bandwidth);
  - range mode full rebuilds after a transfer-function change (two tables alternate), per phase;
  - post-classify phases (compact .. world) in bricks/s, and the sort against the bare sort,
    on the dense preset at the largest size (every brick non-empty: millions of bricks);
  - rendering: naive marching against BVH traversal, samples/s and skipped samples, and the
    whole frame (rebuild + render);
  - tree shapes (merged leaves, 4/8-wide nodes, engine.build_lbvh): per shape the rebuild, its
    extra cost over the binary tree, the forced-tree render with node fetches, box tests,
    leaves and samples per ray, the automatic path's choice and time, and equality to naive;
  - PLOC trees (engine.build_ploc, radius 8 and 16): build and bricks/s, SAH cost against the
    LBVH's, the ordered traversal's render with counters, equality;
  - cell grids (engine.build_grid: the macrocell DDA and distance fields): rebuild beside the
    LBVH's range rebuild, render with cell reads, steps, bricks and samples per ray, equality;
  - the dense preset: what the engine does by default (it marches naively when no brick is
    empty) against naive marching, with the forced BVH beside it;
  - the paper's variants (walk-to-root refit, per-voxel vote) beside ours;
  - determinism (repeated builds give identical trees), BVH images equal to naive images bit
    for bit, and GPU images against the CPU backend's at a smaller image.
Each target is printed PASS or MISS with its margin; nothing is asserted (this is a benchmark).
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np

import engine
from baselines.registry import PLOC_RADII  # engine.build_ploc search radii, as the registry names its builders
from benchmarks.common import PER_RAY_HEADER, per_ray_cells
from benchmarks.common import median as _median
from datasets_gen import nbody, presets
from engine import ceilings
from engine.build import NAMED_SHAPES as SHAPES  # tree shapes measured side by side
from harness.cli_types import add_backend_option
from harness.run.machine_info import commit_info

DEFAULT_OUT = Path("reports/bench/bench_gpu.json")
ROTATION = (20.0, 30.0, 0.0)


SECTIONS = ("shapes", "grids", "ploc")  # optional per-size sections of the benchmark


def build_parser() -> argparse.ArgumentParser:
    """The command line of `python -m benchmarks.gpu`."""
    p = argparse.ArgumentParser(
        prog="python -m benchmarks.gpu",
        description="check and time the engine's GPU targets; print a table, write JSON",
    )
    p.add_argument("--sizes", type=int, nargs="+", default=[1024, 2048], help="n-body edge lengths (default 1024 2048)")
    p.add_argument("--image", type=int, default=2160, help="square image edge in pixels (default 2160)")
    add_backend_option(
        p, "cuda", help="engine backend to time (default cuda; cpu runs the same checks, for smoke tests)"
    )
    p.add_argument(
        "--generate-on",
        default="auto",
        choices=("auto", "gpu", "cpu"),
        help="where to generate the n-body volumes (default auto: the GPU when CuPy and a GPU are there)",
    )
    p.add_argument("--repeats", type=int, default=7, help="timed repeats per measurement, after warm-ups (default 7)")
    p.add_argument(
        "--compare-image",
        type=int,
        default=256,
        help="image edge of the GPU-vs-CPU image comparison on the first size (default 256; 0: skip)",
    )
    p.add_argument(
        "--skip",
        nargs="+",
        default=[],
        choices=SECTIONS,
        metavar="SECTION",
        help=f"sections not to run ({', '.join(SECTIONS)}); their rows and targets are left out",
    )
    p.add_argument("--out", type=Path, default=DEFAULT_OUT, help=f"JSON output (default {DEFAULT_OUT})")
    return p


class Log:
    """Progress lines with the elapsed time since the benchmark started."""

    def __init__(self):
        self.t0 = time.perf_counter()

    def __call__(self, message: str) -> None:
        print(f"[{time.perf_counter() - self.t0:7.1f} s] {message}", flush=True)


def _tf(preset):
    return engine.TransferFunction(preset.table, preset.domain)


def changed_tf(preset):
    """The preset with alpha scaled by 0.9: a different table (so a rebuild follows a real change), same empty set."""
    table = preset.table.copy()
    table[:, 3] *= 0.9
    return engine.TransferFunction(table, preset.domain)


def generate_nbody(size: int, where: str, log: Log) -> tuple[np.ndarray, float, str]:
    """The n-body sparse-preset volume (uint8) of edge `size`; returns (array, seconds, where it was made)."""
    t0 = time.perf_counter()
    data = nbody.generate(size, "uint8", seed=0, device=where)
    seconds = time.perf_counter() - t0
    made_on = data.meta.get("device", where)
    log(f"generated n-body {size}^3 on {made_on} in {seconds:.1f} s")
    return np.asarray(data.array), seconds, made_on


def time_builds(volume, tfs, mode: str, refit: str, repeats: int, warmup: int = 2, shape: dict | None = None) -> dict:
    """Builds with cache off, cycling through tfs; medians of phases, their sum and the wall time (ms)."""
    runs, walls = [], []
    for r in range(warmup + repeats):
        tf = tfs[r % len(tfs)]
        t0 = time.perf_counter()
        tree, info = engine.build_lbvh(
            volume, tf, mode=mode, refit=refit, cache=False, **(shape or engine.NAMED_SHAPES["binary"])
        )
        wall = (time.perf_counter() - t0) * 1e3
        if r >= warmup:
            runs.append(info)
            walls.append(wall)
    phases = {p: _median([i.phases[p] for i in runs]) for p in engine.PHASES}
    total = _median([i.total_ms for i in runs])
    post = _median([sum(v for k, v in i.phases.items() if k != "classify") for i in runs])
    n = runs[0].bricks_nonempty
    return {
        "mode": mode,
        "refit": refit,
        "phases_ms": phases,
        "build_ms": total,
        "wall_ms": _median(walls),
        "post_classify_ms": post,
        "bricks_nonempty": n,
        "bricks_total": runs[0].bricks_total,
        "post_classify_bricks_per_s": n / (post / 1e3) if post > 0 else None,
        "tree": tree,
    }


def time_render(volume, tf, camera, accel, repeats: int, force_bvh: bool = False, path: str = "auto") -> dict:
    """Median render time (ms) after one warm-up, with samples, samples/s, the path taken and
    how it was chosen, and the counters per ray entering the volume."""
    engine.render(volume, tf, camera, accel, force_bvh=force_bvh, path=path)
    times, image, info = [], None, None
    for _ in range(repeats):
        image, info = engine.render(volume, tf, camera, accel, force_bvh=force_bvh, path=path)
        times.append(info.ms)
    ms = _median(times)
    return {
        "ms": ms,
        "path": info.path,
        "choice": info.choice,
        "samples": info.samples,
        "samples_per_s": info.samples / (ms / 1e3) if ms > 0 else None,
        "box_tests": info.box_tests,
        "fetches": info.fetches,
        "leaves": info.leaves,
        "rays_hit": info.rays_hit,
        "rays_in_volume": info.rays_in_volume,
        "per_ray": info.per_ray(),
        "cost_naive": info.cost_naive,
        "cost_bvh": info.cost_bvh,
        "probe_ms": info.probe_ms,
        "image": image,
    }


def trees_identical(trees) -> bool:
    """True if every tree has the same nodes, leaf ranges and brick ids as the first."""
    first = trees[0].arrays
    for t in trees[1:]:
        a = t.arrays
        if any(not np.array_equal(first[k], a[k]) for k in ("lo", "hi", "left", "right", "prims")):
            return False
        if not np.array_equal(trees[0].bricks.ids, t.bricks.ids):
            return False
    return True


def bench_size(size: int, args, log: Log, ceiling: dict, first: bool) -> dict:
    """All measurements of one volume size."""
    arr, gen_s, made_on = generate_nbody(size, args.generate_on, log)
    sparse_p, dense_p = presets.get("nbody", "sparse"), presets.get("nbody", "dense")
    sparse, sparse2, dense = _tf(sparse_p), changed_tf(sparse_p), _tf(dense_p)
    vol = engine.Volume(arr, backend=args.backend)
    row = {
        "size": size,
        "generate_s": gen_s,
        "generated_on": made_on,
        "voxel_bytes": int(arr.nbytes),
        "upload_ms": vol.upload_ms,
        "brick_ranges_ms": vol.ranges_ms,
        "bricks_total": vol.brick_count,
    }
    log(f"{size}^3: uploaded ({vol.upload_ms:.1f} ms, ranges {vol.ranges_ms:.1f} ms), {vol.brick_count} bricks")

    builds = {}
    for mode, refit in (
        ("range", "bottom_up"),
        ("range", "walk_to_root"),
        ("vote", "bottom_up"),
        ("paper", "bottom_up"),
    ):
        b = time_builds(vol, (sparse, sparse2), mode, refit, args.repeats)
        builds[f"{mode}/{refit}"] = b
        log(
            f"{size}^3 {mode}/{refit}: build {b['build_ms']:.3f} ms (classify {b['phases_ms']['classify']:.3f}), "
            f"{b['bricks_nonempty']} bricks"
        )
    trees = [builds["range/bottom_up"]["tree"]]
    for _ in range(2):
        trees.append(engine.build_lbvh(vol, sparse, mode="range", cache=False, **engine.NAMED_SHAPES["binary"])[0])
    row["deterministic_trees"] = trees_identical(trees)
    for key in ("vote/bottom_up", "paper/bottom_up"):
        c = builds[key]["phases_ms"]["classify"]
        builds[key]["classify_read_gbs"] = arr.nbytes / (c * 1e6) if c > 0 else None
        builds[key]["classify_fraction_of_copy"] = (builds[key]["classify_read_gbs"] or 0) / ceiling["copy_gbs"]
    n = builds["range/bottom_up"]["bricks_nonempty"]
    bare = ceilings.sort_pairs_ms(args.backend, max(n, 1))
    row["bare_sort_ms"] = bare
    row["sort_over_bare"] = builds["range/bottom_up"]["phases_ms"]["sort"] / bare if bare > 0 else None

    cam = engine.OrthoCamera.fit(vol, args.image, args.image, ROTATION)
    tree = builds["range/bottom_up"]["tree"]
    naive = time_render(vol, sparse, cam, None, args.repeats)
    bvh = time_render(vol, sparse, cam, tree, args.repeats, path="bvh")
    row["render"] = {
        "image": f"{args.image}x{args.image}",
        "rotation": list(ROTATION),
        "naive": {k: v for k, v in naive.items() if k != "image"},
        "bvh": {k: v for k, v in bvh.items() if k != "image"},
        "speedup_bvh_over_naive": naive["ms"] / bvh["ms"] if bvh["ms"] > 0 else None,
        "samples_skipped_fraction": 1.0 - bvh["samples"] / naive["samples"] if naive["samples"] else None,
        "bvh_equals_naive_bitwise": bool(np.array_equal(naive["image"], bvh["image"])),
        "frame_ms": builds["range/bottom_up"]["build_ms"] + bvh["ms"],
    }
    log(
        f"{size}^3 render: naive {naive['ms']:.2f} ms, BVH {bvh['ms']:.2f} ms, "
        f"equal bitwise: {row['render']['bvh_equals_naive_bitwise']}"
    )

    sections = {"shapes": bench_shapes, "grids": bench_grids, "ploc": bench_ploc}
    for name, bench in sections.items():
        if name not in getattr(args, "skip", ()):
            row[name] = bench(vol, (sparse, sparse2), cam, naive, builds["range/bottom_up"], args, log, size)

    if first:
        row["render"]["brick_size_16"] = render_with_brick_size(arr, sparse, args, 16)
        log(
            f"{size}^3 brick size 16: build {row['render']['brick_size_16']['build_ms']:.3f} ms, "
            f"BVH {row['render']['brick_size_16']['bvh_ms']:.2f} ms"
        )

    dense_build = time_builds(vol, (dense,), "range", "bottom_up", args.repeats)
    row["dense"] = {k: v for k, v in dense_build.items() if k != "tree"}
    dense_bare = ceilings.sort_pairs_ms(args.backend, max(dense_build["bricks_nonempty"], 1))
    row["dense"]["bare_sort_ms"] = dense_bare
    row["dense"]["sort_over_bare"] = dense_build["phases_ms"]["sort"] / dense_bare if dense_bare > 0 else None
    log(
        f"{size}^3 dense: build {dense_build['build_ms']:.3f} ms, {dense_build['bricks_nonempty']} bricks, "
        f"post-classify {(dense_build['post_classify_bricks_per_s'] or 0) / 1e9:.2f} G bricks/s"
    )
    if first:
        dtree = dense_build["tree"]
        d_naive = time_render(vol, dense, cam, None, args.repeats)
        d_default = time_render(vol, dense, cam, dtree, args.repeats)
        d_forced = time_render(vol, dense, cam, dtree, args.repeats, force_bvh=True)
        wide_dense = time_builds(vol, (dense,), "range", "bottom_up", 1, warmup=0, shape=SHAPES["merged-wide8"])
        d_wide = time_render(vol, dense, cam, wide_dense["tree"], args.repeats)
        row["dense"]["render"] = {
            "naive_ms": d_naive["ms"],
            "default_path": d_default["path"],
            "default_render_ms": d_default["ms"],
            "default_frame_ms": dense_build["build_ms"] + d_default["ms"],
            "forced_bvh_ms": d_forced["ms"],
            "default_over_naive": (dense_build["build_ms"] + d_default["ms"]) / d_naive["ms"],
            "forced_bvh_over_naive": d_forced["ms"] / d_naive["ms"],
            "default_equals_naive_bitwise": bool(np.array_equal(d_naive["image"], d_default["image"])),
            "merged_wide8_auto_path": d_wide["path"],
            "merged_wide8_auto_ms": d_wide["ms"],
            "forced_equals_naive_bitwise": bool(np.array_equal(d_naive["image"], d_forced["image"])),
        }
        log(
            f"{size}^3 dense render: naive {d_naive['ms']:.2f} ms, default frame "
            f"{row['dense']['render']['default_frame_ms']:.2f} ms ({d_default['path']}), forced BVH {d_forced['ms']:.2f} ms"
        )
        if args.compare_image and args.backend != "cpu":
            row["cross_backend"] = compare_backends(vol, arr, sparse, tree, args.compare_image, log)
    for b in builds.values():
        b.pop("tree")
    row["builds"] = builds
    del vol, arr
    return row


def bench_shapes(vol, tfs, cam, naive: dict, binary_build: dict, args, log: Log, size: int) -> dict:
    """Every tree shape on the sparse preset: rebuild (and its extra over the binary tree), the
    forced-tree render with its counters, the automatic render, equality to naive, frame."""
    out = {}
    for name, opts in SHAPES.items():
        b = time_builds(vol, tfs, "range", "bottom_up", args.repeats, shape=opts)
        forced = time_render(vol, tfs[0], cam, b["tree"], args.repeats, path="bvh")
        auto = time_render(vol, tfs[0], cam, b["tree"], args.repeats, path="auto")
        stats = b["tree"].validate()
        out[name] = {
            "options": opts,
            "build_ms": b["build_ms"],
            "shape_ms": b["phases_ms"]["shape"],
            "extra_build_ms": b["build_ms"] - binary_build["build_ms"],
            "nodes": stats.nodes,
            "wide_nodes": stats.wide_nodes,
            "mean_children": stats.mean_children,
            "leaves": stats.wide_leaves or stats.leaves,
            "wide_max_depth": stats.wide_max_depth,
            "forced": {k: v for k, v in forced.items() if k != "image"},
            "auto": {k: v for k, v in auto.items() if k != "image"},
            "speedup_forced_over_naive": naive["ms"] / forced["ms"] if forced["ms"] > 0 else None,
            "speedup_auto_over_naive": naive["ms"] / auto["ms"] if auto["ms"] > 0 else None,
            "frame_ms": b["build_ms"] + min(forced["ms"], auto["ms"]),
            "auto_frame_ms": b["build_ms"] + auto["ms"],
            "forced_equals_naive_bitwise": bool(np.array_equal(naive["image"], forced["image"])),
            "auto_equals_naive_bitwise": bool(np.array_equal(naive["image"], auto["image"])),
        }
        pr = forced["per_ray"]
        log(
            f"{size}^3 shape {name}: build {b['build_ms']:.3f} ms (shape {b['phases_ms']['shape']:.3f}), tree "
            f"{forced['ms']:.2f} ms, auto {auto['ms']:.2f} ms ({auto['path']}), per ray: fetches "
            f"{pr['fetches']:.1f}, tests {pr['box_tests']:.1f}, leaves {pr['leaves']:.2f}, samples {pr['samples']:.1f}, "
            f"skips {pr['skips']:.1f}; equal {out[name]['forced_equals_naive_bitwise'] and out[name]['auto_equals_naive_bitwise']}"
        )
    return out


def _structure_frame(build_ms: float, rend: dict, naive: dict) -> dict:
    """A structure's render (without its image), its frame (rebuild + render) and whether its image equals naive's."""
    return {
        "render": {k: v for k, v in rend.items() if k != "image"},
        "frame_ms": build_ms + rend["ms"],
        "equals_naive_bitwise": bool(np.array_equal(naive["image"], rend["image"])),
    }


GRID_RADII = (1, 8, 16)  # engine.build_grid max_radius: 1 the macrocell grid, more the distance field


def bench_grids(vol, tfs, cam, naive: dict, binary_build: dict, args, log: Log, size: int) -> dict:
    """The cell grids (macrocell DDA, distance fields) on the sparse preset: rebuild after a TF
    change beside the LBVH's range rebuild, render with counters, equality to naive, frame."""
    out = {}
    for radius in GRID_RADII:
        runs = []
        for r in range(2 + args.repeats):
            grid, info = engine.build_grid(vol, tfs[r % len(tfs)], mode="range", max_radius=radius)
            runs.append(info)
        runs = runs[2:]
        build_ms = _median([i.total_ms for i in runs])
        rend = time_render(vol, tfs[0], cam, grid, args.repeats)
        out[grid.builder] = {
            "max_radius": radius,
            "build_ms": build_ms,
            "phases_ms": {p: _median([i.phases[p] for i in runs]) for p in engine.GRID_PHASES},
            "build_over_lbvh_range_rebuild": build_ms / binary_build["build_ms"] if binary_build["build_ms"] else None,
            "speedup_over_naive": naive["ms"] / rend["ms"] if rend["ms"] > 0 else None,
            **_structure_frame(build_ms, rend, naive),
        }
        pr = rend["per_ray"]
        log(
            f"{size}^3 {grid.builder}: build {build_ms:.3f} ms ({out[grid.builder]['build_over_lbvh_range_rebuild']:.2f}x "
            f"the LBVH range rebuild), render {rend['ms']:.2f} ms, per ray: cell reads {pr['fetches']:.1f}, steps "
            f"{pr['box_tests']:.1f}, bricks {pr['leaves']:.2f}, samples {pr['samples']:.1f}; "
            f"equal {out[grid.builder]['equals_naive_bitwise']}"
        )
    return out


def bench_ploc(vol, tfs, cam, naive: dict, binary_build: dict, args, log: Log, size: int) -> dict:
    """PLOC trees on the sparse preset beside the binary LBVH: build (and bricks/s), SAH cost,
    node visits per ray and render time of the ordered traversal, equality to naive."""
    lbvh_sah = binary_build["tree"].validate().sah_cost
    out = {}
    for radius in PLOC_RADII:
        runs = [engine.build_ploc(vol, tfs[r % len(tfs)], mode="range", radius=radius) for r in range(2 + args.repeats)]
        build_ms = _median([info.total_ms for _, info in runs[2:]])
        tree, info = runs[-1]
        rend = time_render(vol, tfs[0], cam, tree, args.repeats, path="bvh")
        sah = tree.validate().sah_cost
        post = build_ms - _median([i.phases["classify"] for _, i in runs[2:]])
        out[f"ploc-r{radius}"] = {
            "radius": radius,
            "build_ms": build_ms,
            "phases_ms": {p: _median([i.phases[p] for _, i in runs[2:]]) for p in engine.PLOC_PHASES},
            "bricks_per_s": info.bricks_nonempty / (build_ms / 1e3) if build_ms > 0 else None,
            "post_classify_bricks_per_s": info.bricks_nonempty / (post / 1e3) if post > 0 else None,
            "sah_cost": sah,
            "lbvh_sah_cost": lbvh_sah,
            **_structure_frame(build_ms, rend, naive),
        }
        pr = rend["per_ray"]
        log(
            f"{size}^3 ploc-r{radius}: build {build_ms:.3f} ms (LBVH {binary_build['build_ms']:.3f}), SAH {sah:.1f} "
            f"(LBVH {lbvh_sah:.1f}), render {rend['ms']:.2f} ms ({rend['path']}), per ray: fetches {pr['fetches']:.1f}, "
            f"leaves {pr['leaves']:.2f}; equal {out[f'ploc-r{radius}']['equals_naive_bitwise']}"
        )
    return out


def render_with_brick_size(arr, tf, args, brick_size: int) -> dict:
    """Range rebuild and BVH render with another brick size (fewer, larger leaves): not a target, the trade-off."""
    vol = engine.Volume(arr, brick_size=brick_size, backend=args.backend)
    b = time_builds(vol, (tf,), "range", "bottom_up", args.repeats)
    cam = engine.OrthoCamera.fit(vol, args.image, args.image, ROTATION)
    r = time_render(vol, tf, cam, b["tree"], args.repeats)
    return {
        "brick_size": brick_size,
        "bricks_nonempty": b["bricks_nonempty"],
        "build_ms": b["build_ms"],
        "bvh_ms": r["ms"],
        "samples": r["samples"],
        "box_tests": r["box_tests"],
        "leaves": r["leaves"],
        "frame_ms": b["build_ms"] + r["ms"],
    }


def compare_backends(vol, arr, tf, tree, edge: int, log: Log) -> dict:
    """GPU against CPU backend images (naive and BVH) at a small image: max abs difference per channel."""
    cpu = engine.Volume(arr, backend="cpu")
    cam = engine.OrthoCamera.fit(vol, edge, edge, ROTATION)
    cpu_tree, _ = engine.build_lbvh(cpu, tf, mode="range", cache=False, **engine.NAMED_SHAPES["binary"])
    out = {"image": f"{edge}x{edge}", "same_tree": bool(np.array_equal(cpu_tree.bricks.ids, tree.bricks.ids))}
    for name, g_acc, c_acc in (("naive", None, None), ("bvh", tree, cpu_tree)):
        g, _ = engine.render(vol, tf, cam, g_acc)
        c, _ = engine.render(cpu, tf, cam, c_acc)
        diff = float(np.max(np.abs(g.astype(np.float64) - c.astype(np.float64)))) if g.size else 0.0
        out[name] = {"max_abs_diff": diff, "bit_identical": bool(np.array_equal(g, c))}
    log(
        f"GPU vs CPU at {edge}^2: naive max diff {out['naive']['max_abs_diff']:.3g}, "
        f"BVH max diff {out['bvh']['max_abs_diff']:.3g}"
    )
    return out


def targets(result: dict) -> list[dict]:
    """Each target of the GPU performance issue: measured value, bound, PASS/MISS and the factor off."""
    out = []

    def add(name, value, bound, kind, unit):
        if value is None:
            return
        ok = value >= bound if kind == ">=" else value <= bound
        factor = (bound / value if kind == ">=" else value / bound) if value else float("inf")
        out.append(
            {
                "target": name,
                "value": value,
                "bound": bound,
                "kind": kind,
                "unit": unit,
                "pass": bool(ok),
                "off_by": None if ok else factor,
            }
        )

    rows = result["rows"]
    for row in rows:
        s = row["size"]
        for mode in ("vote", "paper"):
            add(
                f"{mode} classify {s}^3, fraction of copy bandwidth",
                row["builds"][f"{mode}/bottom_up"]["classify_fraction_of_copy"],
                0.8,
                ">=",
                "",
            )
        bound = 1.0 if s <= 1024 else 5.0
        add(f"range rebuild {s}^3 (classify..world)", row["builds"]["range/bottom_up"]["build_ms"], bound, "<=", "ms")
        if row["render"]:
            r = row["render"]
            add(f"BVH over naive {s}^3 (binary tree)", r["speedup_bvh_over_naive"], 3.0, ">=", "x")
            add(f"BVH image == naive image {s}^3", 1.0 if r["bvh_equals_naive_bitwise"] else 0.0, 1.0, ">=", "bool")
        if row.get("shapes"):
            shapes = row["shapes"]
            best = min(shapes, key=lambda k: shapes[k]["auto_frame_ms"])
            sb = shapes[best]
            add(f"best shape ({best}) auto render over naive {s}^3", sb["speedup_auto_over_naive"], 3.0, ">=", "x")
            add(f"frame {s}^3 (rebuild + render, {best})", sb["auto_frame_ms"], 10.0 if s <= 1024 else 20.0, "<=", "ms")
            add(f"extra build of {best} over binary {s}^3", max(sb["extra_build_ms"], 0.0), 0.2, "<=", "ms")
            add(
                f"every shape's image == naive {s}^3",
                1.0
                if all(v["forced_equals_naive_bitwise"] and v["auto_equals_naive_bitwise"] for v in shapes.values())
                else 0.0,
                1.0,
                ">=",
                "bool",
            )
        for name, g in row.get("grids", {}).items():
            add(f"{name} rebuild / LBVH range rebuild {s}^3", g["build_over_lbvh_range_rebuild"], 1.0, "<=", "x")
        for name, p in row.get("ploc", {}).items():
            if row["builds"]["range/bottom_up"]["bricks_nonempty"] >= 100_000:
                add(f"{name} build {s}^3", p["bricks_per_s"] / 1e9, 0.5, ">=", "G bricks/s")
            add(
                f"{name} SAH / LBVH SAH {s}^3",
                p["sah_cost"] / p["lbvh_sah_cost"] if p["lbvh_sah_cost"] else None,
                1.0,
                "<=",
                "x",
            )
            add(f"{name} image == naive {s}^3", 1.0 if p["equals_naive_bitwise"] else 0.0, 1.0, ">=", "bool")
        if row.get("grids"):
            add(
                f"every grid's image == naive {s}^3",
                1.0 if all(g["equals_naive_bitwise"] for g in row["grids"].values()) else 0.0,
                1.0,
                ">=",
                "bool",
            )
        add(
            f"identical trees over repeated builds {s}^3", 1.0 if row["deterministic_trees"] else 0.0, 1.0, ">=", "bool"
        )
        d = row["dense"]
        if d["bricks_nonempty"] >= 4_000_000:
            add(
                f"post-classify {s}^3 dense ({d['bricks_nonempty'] / 1e6:.1f} M bricks)",
                d["post_classify_bricks_per_s"] / 1e9,
                1.0,
                ">=",
                "G bricks/s",
            )
            add(f"sort / bare sort {s}^3 dense", d["sort_over_bare"], 1.5, "<=", "x")
        if "render" in d:
            add(f"dense default frame / naive {s}^3", d["render"]["default_over_naive"], 1.2, "<=", "x")
        if "cross_backend" in row:
            add(f"GPU vs CPU max abs diff {s}^3 (BVH)", row["cross_backend"]["bvh"]["max_abs_diff"], 1e-5, "<=", "")
    if rows:
        add(f"sort / bare sort {rows[0]['size']}^3 sparse", rows[0]["sort_over_bare"], 1.5, "<=", "x")
    return out


def print_tables(result: dict) -> None:
    """Phase table, render table and the target list."""
    print(f"\ndevice: {result['machine'].get('device')}  copy {result['ceilings']['copy_gbs']:.0f} GB/s")
    head = " ".join(f"{p[:8]:>8}" for p in engine.PHASES)
    print(f"{'size':>5} {'build':<18} {head} {'total':>8} {'wall':>8} {'bricks':>9}")
    for row in result["rows"]:
        items = list(row["builds"].items()) + [("dense range", row["dense"])]
        for key, b in items:
            p = b["phases_ms"]
            print(
                f"{row['size']:>5} {key:<18} "
                + " ".join(f"{p[k]:>8.3f}" for k in engine.PHASES)
                + f" {b['build_ms']:>8.3f} {b['wall_ms']:>8.3f} {b['bricks_nonempty']:>9}"
            )
    print(
        f"\n{'size':>5} {'naive ms':>9} {'bvh ms':>8} {'speedup':>8} {'frame ms':>9} {'skipped':>8} "
        f"{'bvh Gsamples/s':>15} {'vote GB/s':>10} {'paper GB/s':>11}"
    )
    for row in result["rows"]:
        r = row["render"]
        print(
            f"{row['size']:>5} {r['naive']['ms']:>9.2f} {r['bvh']['ms']:>8.2f} {r['speedup_bvh_over_naive']:>8.2f} "
            f"{r['frame_ms']:>9.2f} {r['samples_skipped_fraction']:>8.3f} {r['bvh']['samples_per_s'] / 1e9:>15.2f} "
            f"{row['builds']['vote/bottom_up']['classify_read_gbs'] or 0:>10.0f} "
            f"{row['builds']['paper/bottom_up']['classify_read_gbs'] or 0:>11.0f}"
        )
    print(
        f"\n{'size':>5} {'shape':<17} {'build':>7} {'shape':>6} {'tree ms':>8} {'auto ms':>8} {'auto path':<10} "
        f"{'x naive':>7} {'frame':>7} {PER_RAY_HEADER} {'skips/ray':>9} eq"
    )
    for row in result["rows"]:
        for name, sh in row.get("shapes", {}).items():
            pr = sh["forced"]["per_ray"]
            print(
                f"{row['size']:>5} {name:<17} {sh['build_ms']:>7.3f} {sh['shape_ms']:>6.3f} {sh['forced']['ms']:>8.2f} "
                f"{sh['auto']['ms']:>8.2f} {sh['auto']['path']:<10} {sh['speedup_auto_over_naive']:>7.2f} "
                f"{sh['auto_frame_ms']:>7.2f} {per_ray_cells(pr)} {pr.get('skips', 0.0):>9.1f} "
                f"{int(sh['forced_equals_naive_bitwise'] and sh['auto_equals_naive_bitwise'])}"
            )
    print(
        f"\n{'size':>5} {'structure':<17} {'build':>7} {'ratio':>7} {'render':>8} {'path':<11} {'x naive':>7} "
        f"{'frame':>7} {PER_RAY_HEADER} eq"
    )
    print("      (ratio: grids, rebuild / LBVH range rebuild; PLOC, SAH / LBVH SAH)")
    for row in result["rows"]:
        items = [(n, g, g["build_over_lbvh_range_rebuild"]) for n, g in row.get("grids", {}).items()]
        items += [
            (n, p, p["sah_cost"] / p["lbvh_sah_cost"] if p["lbvh_sah_cost"] else None)
            for n, p in row.get("ploc", {}).items()
        ]
        for name, x, ratio in items:
            pr, ms = x["render"]["per_ray"], x["render"]["ms"]
            print(
                f"{row['size']:>5} {name:<17} {x['build_ms']:>7.3f} {ratio or 0:>7.2f} {ms:>8.2f} "
                f"{x['render']['path']:<11} {row['render']['naive']['ms'] / ms if ms > 0 else 0:>7.2f} "
                f"{x['frame_ms']:>7.2f} {per_ray_cells(pr)} {int(x['equals_naive_bitwise'])}"
            )
    for row in result["rows"]:
        b16 = row["render"].get("brick_size_16")
        if b16:
            print(
                f"{row['size']:>5} brick size 16 (not a target): {b16['bricks_nonempty']} bricks, build "
                f"{b16['build_ms']:.3f} ms, BVH {b16['bvh_ms']:.2f} ms, frame {b16['frame_ms']:.2f} ms"
            )
    print(f"\n{'target':<58} {'value':>10} {'bound':>10}  result")
    for t in result["targets"]:
        verdict = "PASS" if t["pass"] else f"MISS ({t['off_by']:.2f}x off)"
        print(f"{t['target']:<58} {t['value']:>10.4g} {t['kind']:>2}{t['bound']:>8.4g}  {verdict}")


def bench_gpu_command(args) -> int:
    """Runs every measurement, writes the JSON and prints the tables; exit 2 if the backend is missing."""
    if args.backend not in engine.available_backends():
        print(
            f"benchmarks.gpu: the {args.backend} backend is not available here "
            f"(available: {', '.join(engine.available_backends()) or 'none'})",
            file=sys.stderr,
        )
        return 2
    if any(s < 8 for s in args.sizes) or args.image < 1 or args.repeats < 1:
        print("benchmarks.gpu: sizes must be >= 8, --image and --repeats >= 1", file=sys.stderr)
        return 2
    log = Log()
    copy_bytes = 1 << 30 if args.backend == "cuda" else 1 << 26
    result = {
        "command": " ".join(sys.argv),
        **commit_info(),
        "machine": {
            "platform": platform.platform(),
            "python": sys.version.split()[0],
            **engine.device_info(args.backend),
        },
        "ceilings": {"copy_gbs": ceilings.copy_bandwidth_gbs(args.backend, copy_bytes), "copy_bytes": copy_bytes},
        "settings": {
            "sizes": args.sizes,
            "image": args.image,
            "repeats": args.repeats,
            "backend": args.backend,
            "skipped": list(args.skip),
            "dataset": "nbody seed 0, uint8, sparse preset (dense preset for the dense rows)",
            "brick_size": 8,
            "step": 0.5,
            "ert": 0.99,
            "rotation": list(ROTATION),
        },
        "rows": [],
    }
    log(f"copy bandwidth {result['ceilings']['copy_gbs']:.0f} GB/s on {result['machine']['device']}")
    for i, size in enumerate(args.sizes):
        result["rows"].append(bench_size(size, args, log, result["ceilings"], first=(i == 0)))
    result["targets"] = targets(result)
    result["total_s"] = time.perf_counter() - log.t0
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2, default=float))
    print_tables(result)
    print(f"\nwrote {args.out} ({result['total_s']:.0f} s in all)")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of `python -m benchmarks.gpu`."""
    return bench_gpu_command(build_parser().parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
