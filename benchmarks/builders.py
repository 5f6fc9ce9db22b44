"""Benchmark every builder over the same brick sets: build time, tree statistics, render time, equality.

    python -m benchmarks.builders --sizes 256 512 --json reports/latest/builders.json

For each volume size of the dataset (default n-body, uint8, from the ``datasets_gen`` cache)
and its transfer-function preset (default ``sparse``), every registered builder is built ``--repeats`` times
after one warm-up (median reported, phases too) on each backend, and renders one
orthographic frame (``--image`` pixels square, ``--rotation`` degrees) ``--repeats`` times;
the image is compared bit for bit with the naive marcher's on the same backend. Ratios are
to ``lbvh`` on the cpu backend; ``call ms`` is the builder call alone on the classified
bricks (lbvh: its phases after classify; obvhs: the builder; Embree: the commit). For obvhs,
the crate's own any-hit traversal over the same camera rays is timed too (a traversal comparison: it visits the boxes, it does not march),
and for Embree the brick enumeration is timed on 1, 2, 4, ... threads up to the core count,
which shows whether embreex releases the GIL. A builder whose tree the engine cannot render
exactly (overlapping siblings) is reported with its build numbers and the reason.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

import engine
from baselines import obvhs, registry
from baselines.embree import EmbreeBrickScene, core_count
from baselines.render_build import render_build
from benchmarks.common import median, write_json
from datasets_gen import cache, presets


def load_volume(dataset: str, size: int, seed: int, cache_dir: Path | None) -> np.ndarray:
    """The dataset's uint8 volume of ``size``^3 from the datasets_gen cache (generated once), writable."""
    return np.array(cache.get_or_generate(dataset, size, "uint8", seed, directory=cache_dir).array)


def preset_tf(dataset: str, preset: str):
    """The datasets_gen transfer-function preset as an engine TransferFunction."""
    p = presets.get(dataset, preset, "uint8")
    return engine.TransferFunction(p.table, p.domain)


def time_builds(name, volume, tf, mode, repeats):
    """Warm-up build, then ``repeats`` builds; returns the last result and median phase timings.

    Each build releases the previous result first, as a rebuild does (the engine's builders then
    reuse the released tree's storage instead of allocating and first-touching it); obvhs builds
    ten times (or ``repeats``) inside its binary per call, so its builder time is a warm median too."""
    options = {"repeats": max(10, repeats)} if name.startswith("obvhs-") else {}
    result = registry.build(name, volume, tf, mode=mode, **options)
    timings, totals = [], []
    for _ in range(repeats):
        result = None
        result = registry.build(name, volume, tf, mode=mode, **options)
        timings.append(result.timings_ms)
        totals.append(result.build_ms)
    phases = {p: median([t[p] for t in timings]) for p in timings[-1]}
    return result, phases, median(totals)


def time_renders(result, volume, tf, camera, repeats, step):
    """Warm-up render, then ``repeats`` renders; returns the image and median times."""
    image, info = render_build(result, volume, tf, camera, step=step)
    infos = [render_build(result, volume, tf, camera, step=step)[1] for _ in range(repeats)]
    out = {k: median([getattr(i, k) for i in infos]) for k in ("render_ms", "enumerate_ms", "frame_ms")}
    out.update({k: getattr(info, k) for k in ("path", "samples", "box_tests", "leaves_visited", "rays_hit")})
    return image, out


def embree_thread_scaling(scene: EmbreeBrickScene, rays: dict, repeats: int) -> dict:
    """Brick-enumeration time (median ms) on 1, 2, 4, ... threads up to the core count."""
    cores = core_count()
    counts = sorted({1, cores, *[2**k for k in range(1, 8) if 2**k < cores]})
    scaling = {}
    for threads in counts:
        times = []
        for _ in range(repeats):
            start = time.perf_counter()
            scene.sequences(rays["entry"], rays["dir"], rays["length"], threads=threads)
            times.append((time.perf_counter() - start) * 1e3)
        scaling[str(threads)] = median(times)
    return scaling


def obvhs_traversal(preset, bricks, rays, repeats) -> dict:
    """obvhs's own any-hit traversal over the camera rays that hit the volume."""
    lo, hi = bricks.boxes()
    hit = rays["length"].reshape(-1) > 0
    result = obvhs.traverse_any_hit(
        lo,
        hi,
        rays["entry"].reshape(-1, 3)[hit],
        rays["dir"].reshape(-1, 3)[hit],
        rays["length"].reshape(-1)[hit],
        preset=preset,
        repeats=repeats,
    )
    return {
        "traverse_ms": result.traverse_ms,
        "rays": int(hit.sum()),
        "hits": int(result.hits.sum()),
        "threads": result.report["threads"],
    }


def bench_volume(array, size, backends, builders, args) -> list[dict]:
    """All rows for one volume."""
    tf = preset_tf(args.dataset, args.preset)
    rows = []
    for backend in backends:
        volume = engine.Volume(np.ascontiguousarray(array), backend=backend)
        camera = engine.OrthoCamera.fit(volume, args.image, args.image, rotation=tuple(args.rotation))
        rays = engine.ray_setup(volume, camera, step=args.step)
        naive = registry.build("naive", volume, tf)
        reference, naive_times = time_renders(naive, volume, tf, camera, args.repeats, args.step)
        for name in builders:
            row = {
                "dataset": args.dataset,
                "preset": args.preset,
                "size": size,
                "backend": backend,
                "builder": name,
                "mode": args.mode,
            }
            if name == "naive":
                row.update({"build_ms": 0.0, "phases_ms": {}, "stats": {}, **naive_times, "equal_to_naive": True})
                rows.append(row)
                print(_line(row), flush=True)
                continue
            result, phases, build_ms = time_builds(name, volume, tf, args.mode, args.repeats)
            row.update(
                {
                    "build_ms": build_ms,
                    "build_phases": list(result.build_phases),
                    "phases_ms": phases,
                    "bricks_total": result.bricks.total,
                    "bricks_nonempty": result.bricks.count,
                    "stats": {k: v for k, v in result.stats.items() if k != "preset_params"},
                }
            )
            try:
                image, times = time_renders(result, volume, tf, camera, args.repeats, args.step)
                row.update(times)
                row["equal_to_naive"] = bool(np.array_equal(image, reference))
                row["max_abs_diff"] = float(np.abs(image - reference).max())
            except ValueError as err:
                row["render_error"] = str(err)
            if name.startswith("obvhs-"):
                row["obvhs_any_hit"] = obvhs_traversal(name[len("obvhs-") :], result.bricks, rays, args.repeats)
            if name == "embree" and args.thread_scaling:
                row["enumerate_ms_by_threads"] = embree_thread_scaling(result.accelerator, rays, args.repeats)
            rows.append(row)
            print(_line(row), flush=True)
    _add_ratios(rows)
    return rows


# Phases that are the builder call alone (classification excluded) per builder family.
_CALL_PHASES = {"embree": ("commit",), "obvhs": ("builder",)}


def builder_call_ms(row) -> float | None:
    """The builder call alone on the classified bricks: lbvh's phases after classify, obvhs's
    builder, Embree's commit (the issue-18 comparison); None for naive."""
    phases = row.get("phases_ms") or {}
    if row["builder"] == "naive" or not phases:
        return None
    family = row["builder"].split("-")[0]
    keys = _CALL_PHASES.get(family) or [k for k in row.get("build_phases", phases) if k != "classify"]
    return float(sum(phases[k] for k in keys if k in phases))


def _add_ratios(rows):
    for r in rows:
        r["call_ms"] = builder_call_ms(r)
    for size in {r["size"] for r in rows}:
        ref = next((r for r in rows if r["size"] == size and r["builder"] == "lbvh" and r["backend"] == "cpu"), None)
        if ref is None:
            continue
        for r in rows:
            if r["size"] != size:
                continue
            if ref.get("build_ms"):
                r["build_ratio_to_lbvh_cpu"] = r["build_ms"] / ref["build_ms"]
            if ref.get("call_ms") and r.get("call_ms") is not None:
                r["call_ratio_to_lbvh_cpu"] = r["call_ms"] / ref["call_ms"]
            if ref.get("frame_ms") and r.get("frame_ms") is not None:
                r["frame_ratio_to_lbvh_cpu"] = r["frame_ms"] / ref["frame_ms"]


def _fmt(value, width=9, digits=2):
    if value is None:
        return "-".rjust(width)
    if isinstance(value, float):
        return f"{value:{width}.{digits}f}"
    return str(value).rjust(width)


HEADER = (
    f"{'size':>5} {'backend':>7} {'builder':>14} {'build ms':>9} {'nodes':>8} {'leaves':>8} {'depth':>5} "
    f"{'SAH':>8} {'overlap':>7} {'frame ms':>9} {'equal':>5} path"
)


def _line(r) -> str:
    s = r.get("stats", {})
    equal = "n/a" if "render_error" in r else ("yes" if r.get("equal_to_naive") else "NO")
    return (
        f"{r['size']:>5} {r['backend']:>7} {r['builder']:>14} {_fmt(r.get('build_ms'))} {_fmt(s.get('nodes'), 8)} "
        f"{_fmt(s.get('leaves'), 8)} {_fmt(s.get('max_depth'), 5)} {_fmt(s.get('sah_cost'), 8, 1)} "
        f"{_fmt(s.get('overlapping_fraction'), 7, 3)} {_fmt(r.get('frame_ms'))} {equal:>5} {r.get('path', '-')}"
    )


def summary(rows) -> str:
    """Table of build/frame ratios to lbvh-cpu and the extra timings."""
    out = [
        f"{'size':>5} {'backend':>7} {'builder':>14} {'build/lbvh':>10} {'call ms':>9} {'call/lbvh':>9} {'frame/lbvh':>10}  notes"
    ]
    for r in rows:
        notes = []
        if "render_error" in r:
            notes.append("not rendered: " + r["render_error"][:70])
        if "obvhs_any_hit" in r:
            notes.append(
                f"obvhs any-hit {r['obvhs_any_hit']['traverse_ms']:.2f} ms on {r['obvhs_any_hit']['threads']} threads"
            )
        if "enumerate_ms_by_threads" in r:
            notes.append(
                "enumerate ms by threads " + ", ".join(f"{k}: {v:.1f}" for k, v in r["enumerate_ms_by_threads"].items())
            )
        if r["builder"] != "naive" and r.get("phases_ms"):
            notes.append("phases " + ", ".join(f"{k} {v:.2f}" for k, v in r["phases_ms"].items()))
        out.append(
            f"{r['size']:>5} {r['backend']:>7} {r['builder']:>14} {_fmt(r.get('build_ratio_to_lbvh_cpu'), 10, 3)} "
            f"{_fmt(r.get('call_ms'), 9, 3)} {_fmt(r.get('call_ratio_to_lbvh_cpu'), 9, 2)} "
            f"{_fmt(r.get('frame_ratio_to_lbvh_cpu'), 10, 3)}  {'; '.join(notes)}"
        )
    return "\n".join(out)


def main(argv=None) -> int:
    """Command-line entry point."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[256, 512])
    parser.add_argument("--backends", nargs="+", default=["cpu"], choices=engine.BACKENDS)
    parser.add_argument("--builders", nargs="+", default=registry.builder_names())
    parser.add_argument("--mode", default="range", choices=list(engine.CLASSIFY_MODES))
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--image", type=int, default=512, help="square image size in pixels")
    parser.add_argument("--rotation", type=float, nargs=3, default=[20.0, 30.0, 0.0])
    parser.add_argument("--step", type=float, default=0.5)
    parser.add_argument("--dataset", default="nbody", choices=["nbody", "aneurism"])
    parser.add_argument("--preset", default="sparse", choices=["sparse", "dense", "narrow"])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--cache-dir", type=Path, default=None, help="volume cache (default: datasets_gen's)")
    parser.add_argument("--no-thread-scaling", dest="thread_scaling", action="store_false")
    parser.add_argument("--json", type=Path, default=None, help="write all rows here")
    args = parser.parse_args(argv)
    unknown = sorted(set(args.builders) - set(registry.builder_names()))
    if unknown:
        parser.error(f"unknown builders {unknown}; registered: {registry.builder_names()}")
    builders = list(dict.fromkeys(["naive", "lbvh", *args.builders]))
    backends = list(dict.fromkeys(["cpu", *args.backends]))
    missing = [b for b in backends if b not in engine.available_backends()]
    if missing:
        parser.error(f"backends {missing} are not available here")

    print(HEADER)
    rows = []
    for size in args.sizes:
        rows += bench_volume(load_volume(args.dataset, size, args.seed, args.cache_dir), size, backends, builders, args)
    print()
    print(summary(rows))
    if args.json is not None:
        devices = {b: engine.device_info(b) for b in engine.available_backends()}
        payload = {"devices": devices, "cores": core_count(), "args": {k: str(v) for k, v in vars(args).items()}}
        write_json(args.json, "builders", {**payload, "rows": rows}, indent=1)
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
