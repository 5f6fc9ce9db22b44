"""Path-choice benchmark: fits the render cost model of engine/include/bvh/render/path_cost.h and checks
the automatic choice between naive marching and tree traversal.

    python -m benchmarks.path_choice [--backend cpu|cuda] [--sizes 128 256] [--image 256] [--out FILE]

On n-body and aneurism-like volumes under the sparse, narrow and dense presets, from three
views, it renders naive, and with every tree shape forced and automatic. A least-squares fit
(non-negative) of the forced renders' times against their counters gives the weights of one
node fetch, box test, leaf and tree sample in units of one naive sample, per tree width class
(binary, wide). Then, per configuration, the automatic render's time against the better of
naive and forced-tree time: the choice target is at most 5 % slower. Timings: one warm-up,
the median of --repeats. The choice is judged by the forced render of the path it took plus
the probe's share, so that render-to-render noise is not counted as a wrong choice. Not a
test: nothing is asserted.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np
from scipy.optimize import nnls

import engine
from benchmarks.common import benchmark_parser, median
from datasets_gen import cache, presets
from harness.run.machine_info import commit_info

SHAPES = {
    k: engine.NAMED_SHAPES[k]
    for k in ("binary", "merged", "merged0.5", "cost", "wide8", "merged-wide8", "merged0.5-wide8")
}
VIEWS = ((0.0, 0.0, 0.0), (30.0, 45.0, 0.0), (90.0, 20.0, 60.0))
PRESETS = ("sparse", "narrow", "dense")


# Measure the process's CPU time instead of the engine's wall time (cpu backend, one thread):
# on a shared machine wall time mostly measures the neighbours.
CPU_TIME = {"on": False}


def median_render(volume, tf, cam, accel, path: str, repeats: int):
    """(median ms, last RenderInfo) of `repeats` renders after one warm-up."""
    engine.render(volume, tf, cam, accel, path=path)
    times, info = [], None
    for _ in range(repeats):
        start = time.process_time()
        _, info = engine.render(volume, tf, cam, accel, path=path)
        times.append((time.process_time() - start) * 1e3 if CPU_TIME["on"] else info.ms)
    return median(times), info


def measure(backend: str, sizes, image: int, repeats: int, log=print) -> list[dict]:
    """One row per (volume, preset, view, shape): naive, forced and automatic times and counters."""
    rows = []
    for dataset in ("nbody", "aneurism"):
        for size in sizes if dataset == "nbody" else [max(sizes)]:
            arr = np.asarray(cache.get_or_generate(dataset, size, "uint8", 0, device="auto").array)
            volume = engine.Volume(arr, backend=backend)
            for preset in PRESETS:
                p = presets.get(dataset, preset, dtype="uint8")
                tf = engine.TransferFunction(p.table, p.domain)
                trees = {name: engine.build_lbvh(volume, tf, **opts)[0] for name, opts in SHAPES.items()}
                for view in VIEWS:
                    cam = engine.OrthoCamera.fit(volume, image, image, view)
                    naive_ms, naive = median_render(volume, tf, cam, None, "naive", repeats)
                    for name, tree in trees.items():
                        tree_ms, forced = median_render(volume, tf, cam, tree, "bvh", repeats)
                        auto_ms, auto = median_render(volume, tf, cam, tree, "auto", repeats)
                        rows.append(
                            {
                                "dataset": dataset,
                                "size": size,
                                "preset": preset,
                                "view": list(view),
                                "shape": name,
                                "width": tree.width,
                                "bricks_fraction": tree.bricks.fraction,
                                "naive_ms": naive_ms,
                                "tree_ms": tree_ms,
                                "auto_ms": auto_ms,
                                "auto_path": auto.path,
                                "naive_samples": naive.samples,
                                "samples": forced.samples,
                                "skips": forced.skips,
                                "fetches": forced.fetches,
                                "box_tests": forced.box_tests,
                                "leaves": forced.leaves,
                                "cost_naive": auto.cost_naive,
                                "cost_bvh": auto.cost_bvh,
                                "probe_ms": auto.probe_ms,
                                "probe": auto.probe_counts,
                            }
                        )
                        log(
                            f"{dataset}{size} {preset:6s} {str(view):18s} {name:13s} naive {naive_ms:8.2f} "
                            f"tree {tree_ms:8.2f} auto {auto_ms:8.2f} ({auto.path})"
                        )
    return rows


NAIVE_EMPTY_GRID = tuple(round(0.02 * i, 2) for i in range(51))  # candidate weights of an empty naive position


def naive_units(naive_samples: float, taken: float, empty: float) -> float:
    """path_cost.h's PathCost::naive: naive marching's cost in interpolated-sample units, its positions
    in empty bricks (all but about the tree path's `taken` samples) at weight `empty`."""
    full = min(taken, naive_samples)
    return full + empty * (naive_samples - full)


def _fit_class(sub: list[dict], empty: float) -> dict | None:
    """Non-negative least-squares weights (sample, skip, fetch, test, leaf) of the forced tree
    renders `sub`, in units of one interpolated naive sample of the same scene (its naive time over
    naive_units with weight `empty`), with their median relative error; None for too few rows."""
    if len(sub) < 5:
        return None
    a = np.array([[r["samples"], r.get("skips", 0), r["fetches"], r["box_tests"], r["leaves"]] for r in sub], float)
    b = np.array([r["tree_ms"] * naive_units(r["naive_samples"], r["samples"], empty) / r["naive_ms"] for r in sub])
    scale = a.max(axis=0)
    scale[scale == 0] = 1.0
    w, _ = nnls(a / scale, b)
    w = w / scale
    pred = a @ w
    return {
        "sample_tree": w[0],
        "skip": w[1],
        "fetch": w[2],
        "test": w[3],
        "leaf": w[4],
        "rows": len(sub),
        "median_abs_rel_error": float(np.median(np.abs(pred - b) / np.maximum(b, 1e-9))),
    }


WIDTH_CLASSES = (("binary", lambda r: r["width"] == 2), ("wide", lambda r: r["width"] > 2))


def _usable(r: dict) -> bool:
    return r["naive_samples"] > 0 and r["samples"] + r["fetches"] > 0


def _fit_classes(rows: list[dict], empty: float) -> dict:
    """_fit_class per width class of `rows` (those with a fit)."""
    out = {}
    for cls, pick in WIDTH_CLASSES:
        fit = _fit_class([r for r in rows if pick(r) and _usable(r)], empty)
        if fit:
            out[cls] = fit
    return out


def fit_weights(rows: list[dict]) -> dict:
    """Least-squares weights per width class (binary, wide): a tree sample, jump over an empty
    brick, node fetch, box test and leaf, each in units of one interpolated naive sample of the same
    scene (tree time over the scene's naive time per unit, so that scenes with dearer samples weigh
    alike); non-negative. The weight of a naive position in an empty brick (`naive_empty`) is the
    one of NAIVE_EMPTY_GRID under which one set of tree weights fits every scene best (the least
    summed median error): it makes the scenes' units agree. Also the same fit per dataset left out
    ("held_out", with the same naive_empty), for judging choices on unseen scenes."""

    def error(fits: dict) -> float:
        return sum(f["median_abs_rel_error"] for f in fits.values()) if fits else float("inf")

    empty = min(NAIVE_EMPTY_GRID, key=lambda e: error(_fit_classes(rows, e)))
    out = {"naive_empty": empty, "classes": _fit_classes(rows, empty), "held_out": {}}
    for dataset in sorted({r["dataset"] for r in rows}):
        held = _fit_classes([r for r in rows if r["dataset"] != dataset], empty)
        if held:
            out["held_out"][dataset] = held
    return out


def over_best(r: dict, takes_naive: bool) -> tuple[float, float]:
    """(time of the path taken over the better path's, probe share) for row r: the path is timed
    by its own forced render (render-to-render noise is no wrong choice) plus the automatic
    render's measured probe share."""
    best = min(r["naive_ms"], r["tree_ms"])
    chosen = r["naive_ms"] if takes_naive else r["tree_ms"]
    probe = r["probe_ms"] / r["auto_ms"] if r["auto_ms"] > 0 else 0.0
    return (chosen * (1.0 + probe) / best if best > 0 else float("nan")), probe


def refit_choice(rows: list[dict], fit: dict) -> list[dict]:
    """The choice each automatic render would have made with the weights fitted on the other
    datasets (fit["held_out"]), from its probe's counts, judged by over_best."""
    out = []
    for r in rows:
        cls = "binary" if r["width"] == 2 else "wide"
        w = fit["held_out"].get(r["dataset"], {}).get(cls)
        p = r.get("probe")
        if not w or not p:
            continue
        cost_bvh = (
            w["sample_tree"] * p["samples"]
            + w["skip"] * p.get("skips", 0)
            + w["fetch"] * p["fetches"]
            + w["test"] * p["box_tests"]
            + w["leaf"] * p["leaves"]
        )
        path = "naive" if cost_bvh > naive_units(p["naive_samples"], p["samples"], fit["naive_empty"]) else "tree"
        out.append({"auto_over_best": over_best(r, path == "naive")[0], "path": path})
    return out


def choice_table(rows: list[dict]) -> list[dict]:
    """Per row: the path the automatic render chose, judged by over_best against the better of
    naive and forced tree."""
    out = []
    for r in rows:
        ratio, probe = over_best(r, r["auto_path"] == "naive")
        out.append(
            {
                **{k: r[k] for k in ("dataset", "size", "preset", "view", "shape", "auto_path")},
                "naive_ms": r["naive_ms"],
                "tree_ms": r["tree_ms"],
                "auto_ms": r["auto_ms"],
                "probe_share": probe,
                "auto_over_best": ratio,
            }
        )
    return out


def print_report(fit: dict, table: list[dict], refit: list[dict] | None = None) -> None:
    print("\ncost-model fit (path_cost.h weights, units of one interpolated naive sample):")
    print(f"naive position in an empty brick: {fit['naive_empty']:.2f}")
    for cls, w in fit["classes"].items():
        print(
            f"{cls:7s} weights (naive-sample units): sample {w['sample_tree']:.3f} skip {w['skip']:.3f} "
            f"fetch {w['fetch']:.3f} "
            f"test {w['test']:.3f} leaf {w['leaf']:.3f}  ({w['rows']} renders, median |rel err| "
            f"{100 * w['median_abs_rel_error']:.1f} %)"
        )
    print(f"\n{'scene':<30} {'shape':<13} {'naive':>8} {'tree':>8} {'auto':>8} {'path':<10} {'auto/best':>9}")
    for t in table:
        scene = f"{t['dataset']}{t['size']} {t['preset']} {tuple(int(v) for v in t['view'])}"
        flag = "" if t["auto_over_best"] <= 1.05 else "  > 5 %"
        print(
            f"{scene:<30} {t['shape']:<13} {t['naive_ms']:>8.2f} {t['tree_ms']:>8.2f} {t['auto_ms']:>8.2f} "
            f"{t['auto_path']:<10} {t['auto_over_best']:>9.3f}{flag}"
        )
    worst = max(t["auto_over_best"] for t in table)
    within = sum(t["auto_over_best"] <= 1.05 for t in table)
    print(f"\nautomatic choice within 5 % of the better path: {within}/{len(table)}; worst {worst:.3f}x")
    if refit:
        worst = max(t["auto_over_best"] for t in refit)
        within = sum(t["auto_over_best"] <= 1.05 for t in refit)
        print(
            f"with the weights fitted on the other dataset (held out), same probes: {within}/{len(refit)} "
            f"within 5 %; worst {worst:.3f}x"
        )


def main(argv=None) -> int:
    ap = benchmark_parser(
        __doc__, sizes=[128, 256], image=256, repeats=3, sizes_help="n-body sizes (aneurism: the largest)"
    )
    ap.add_argument("--out", type=Path, default=Path("reports/bench/path_choice.json"))
    ap.add_argument(
        "--cpu-time",
        action="store_true",
        help="cpu backend: time renders by process CPU time on one thread (for a shared machine)",
    )
    args = ap.parse_args(argv)
    if args.cpu_time:
        if args.backend != "cpu":
            print("--cpu-time applies to the cpu backend", file=sys.stderr)
            return 2
        CPU_TIME["on"] = True
        engine._backend.set_thread_count("cpu", 1)
    if args.backend not in engine.available_backends():
        print(f"backend {args.backend} is not available here", file=sys.stderr)
        return 2
    rows = measure(args.backend, args.sizes, args.image, args.repeats)
    fit = fit_weights(rows)
    table = choice_table(rows)
    refit = refit_choice(rows, fit)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(
        json.dumps(
            {
                **commit_info(),
                "machine": engine.device_info(args.backend),
                "fit": fit,
                "rows": rows,
                "choice": table,
                "held_out_choice": refit,
            },
            indent=2,
            default=float,
        )
    )
    print_report(fit, table, refit)
    print(f"\nwrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
