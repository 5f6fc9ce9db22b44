"""Accuracy benchmark: the full run-time-against-error sweep and the stability table, written under
reports/accuracy/ (``python -m benchmarks.error_sweep``).

Writes, in ``--out`` (default reports/accuracy):

- ``error_sweep.json`` / ``error_sweep.csv``: the rows of ``harness.accuracy.error_sweep.run_sweep``
  (every dataset x preset x builder x brick size x mode x classification x step x ert; one Pareto
  front per dataset, camera and sample classification);
- ``runtime_vs_error.png``: ``harness.report.accuracy_figures.plot_runtime_vs_error`` of those rows
  (point samples and pre-integrated segments as separate fronts);
- ``pareto.md``: the Pareto-optimal points per dataset;
- ``errors_per_step.json`` / ``.md``: naive error against the reference per step (ert off), and
  the reference's own self-convergence (reference at 2h against h);
- ``stability.json`` / ``stability.md``: the stress suite's table (case, expectation, result,
  passed) and details (``harness.accuracy.stress``), with ``--slow`` including the slow cases;
- ``meta.json``: the configuration, machine and commit.

Datasets come from datasets_gen (n-body and aneurism-like; ``--presets``, default "sparse" and "narrow")
at ``--size``. The float64 reference integrates the continuous model both classifications approximate
(``harness.accuracy.error_sweep``).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

import engine
from benchmarks.common import write_json
from datasets_gen import cache, presets
from harness.accuracy.error_sweep import (
    BRICK_SIZES,
    ERTS,
    MODES,
    STEPS,
    SweepConfig,
    SweepScene,
    available_builders,
    pareto_rows,
    run_sweep,
    write_rows,
)
from harness.accuracy.image_metrics import image_error
from harness.accuracy.reference_renderer import REFERENCE_STEP, render_reference
from harness.accuracy.stress import run_suite, stability_markdown, write_stability_table
from harness.report.accuracy_figures import plot_runtime_vs_error

ROTATION = (20.0, 30.0, 0.0)


def load_scenes(names, size, image, seed=0, preset_names=("sparse",)) -> list[SweepScene]:
    """The named datasets ("nbody", "aneurism") at ``size``^3 uint8 with each of the named presets (a
    scene "NAMESIZE", or "NAMESIZE-PRESET" for presets other than sparse), one rotated orthographic
    view of ``image``^2 pixels each."""
    scenes = []
    for name in names:
        data = cache.get_or_generate(name, size, "uint8", seed)
        for preset_name in preset_names:
            preset = presets.get(name, preset_name, "uint8")
            tf = engine.TransferFunction(preset.table, preset.domain)
            camera = {"ortho-rot": lambda v, n=image: engine.OrthoCamera.fit(v, n, n, ROTATION)}
            label = f"{name}{size}" + ("" if preset_name == "sparse" else f"-{preset_name}")
            scenes.append(SweepScene(label, np.ascontiguousarray(data.array), tf, camera, data.spacing, data.origin))
    return scenes


def errors_per_step(rows, scenes, reference_step) -> list[dict]:
    """Naive error per step (and classification) with ert off, and the reference's self-convergence, per dataset."""
    out = []
    for scene in scenes:
        naive = sorted(
            (r for r in rows if r["dataset"] == scene.name and r["builder"] == "naive" and r["ert"] is None),
            key=lambda r: (
                r.get("classification", engine.DEFAULT_CLASSIFICATION) != engine.DEFAULT_CLASSIFICATION,
                -r["step"],
            ),
        )
        vol = engine.Volume(scene.array, spacing=scene.spacing, origin=scene.origin)
        cam = next(iter(scene.cameras.values()))(vol)
        fine = render_reference(scene.array, scene.tf, cam, scene.spacing, scene.origin, step=reference_step)
        coarse = render_reference(scene.array, scene.tf, cam, scene.spacing, scene.origin, step=2 * reference_step)
        self_err = image_error(coarse, fine)
        out.append(
            {
                "dataset": scene.name,
                "reference_step": reference_step,
                "reference_2h_vs_h": self_err.as_dict(),
                "naive": [
                    {
                        "classification": r.get("classification", engine.DEFAULT_CLASSIFICATION),
                        "step": r["step"],
                        "rmse": r["rmse"],
                        "max_abs": r["max_abs"],
                        "psnr": r["psnr"],
                        "frac_off": r["frac_off"],
                        "render_ms": r["render_ms"],
                    }
                    for r in naive
                ],
            }
        )
    return out


def errors_markdown(summary) -> str:
    """The per-step error summary as Markdown."""
    lines = []
    for s in summary:
        ref = s["reference_2h_vs_h"]
        lines += [
            f"### {s['dataset']}",
            "",
            f"Reference: midpoint rule, step {s['reference_step']:g} voxel; at twice the step it moves by "
            f"RMSE {ref['rmse']:.2g}, max abs {ref['max_abs']:.2g} (its own error is below that).",
            "",
            "| classification | step | RMSE | max abs | PSNR dB | pixels > 1/255 | render ms |",
            "|---|---|---|---|---|---|---|",
        ]
        lines += [
            f"| {r.get('classification', engine.DEFAULT_CLASSIFICATION)} | {r['step']:g} | {r['rmse']:.3g} | {r['max_abs']:.3g} | {r['psnr']:.1f} | "
            f"{100 * r['frac_off']:.1f}% | {r['render_ms']:.2f} |"
            for r in s["naive"]
        ]
        lines.append("")
    return "\n".join(lines)


def pareto_markdown(rows) -> str:
    """The Pareto-optimal rows as a Markdown table."""
    lines = [
        "| dataset | classification | builder | mode | brick | step | ert | frame ms | build ms | RMSE | PSNR dB |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in pareto_rows(rows):
        lines.append(
            f"| {r['dataset']} | {r.get('classification', engine.DEFAULT_CLASSIFICATION)} | {r['builder']} | {r['mode'] or '-'} | {r['brick_size'] or '-'} | "
            f"{r['step']:g} | {r['ert'] if r['ert'] is not None else 'off'} | {r['frame_ms']:.2f} | "
            f"{r['build_ms']:.2f} | {r['rmse']:.3g} | {r['psnr']:.1f} |"
        )
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    """Runs the sweep and the stress suite; writes the files listed in the module docstring."""
    p = argparse.ArgumentParser(prog="python -m benchmarks.error_sweep", description=__doc__.splitlines()[0])
    p.add_argument("--datasets", default="nbody,aneurism", help="comma-separated datasets_gen names")
    p.add_argument("--size", type=int, default=64, help="volume edge in voxels (default 64)")
    p.add_argument("--presets", default="sparse,narrow", help="comma-separated transfer-function presets")
    p.add_argument("--image", type=int, default=96, help="image edge in pixels (default 96)")
    p.add_argument("--builders", default=None, help="comma-separated builders (default: every available one)")
    p.add_argument("--repeats", type=int, default=3, help="renders per point, median time (default 3)")
    p.add_argument("--reference-step", type=float, default=REFERENCE_STEP, help="reference step in voxels")
    p.add_argument("--quick", action="store_true", help="a reduced sweep (steps 1, 0.25; ert off, 0.95; bricks 8)")
    p.add_argument("--no-stress", action="store_true", help="skip the stress suite")
    p.add_argument("--slow", action="store_true", help="include the slow stress cases")
    p.add_argument("--out", type=Path, default=Path("reports/accuracy"))
    args = p.parse_args(argv)
    builders = tuple(args.builders.split(",")) if args.builders else tuple(available_builders())
    if args.quick:
        config = SweepConfig(
            steps=(1.0, 0.25),
            erts=(None, 0.95),
            brick_sizes=(8,),
            modes=MODES,
            builders=builders,
            repeats=args.repeats,
            reference_step=args.reference_step,
        )
    else:
        config = SweepConfig(
            steps=STEPS,
            erts=ERTS,
            brick_sizes=BRICK_SIZES,
            modes=MODES,
            builders=builders,
            repeats=args.repeats,
            reference_step=args.reference_step,
        )
    args.out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    scenes = load_scenes(args.datasets.split(","), args.size, args.image, preset_names=args.presets.split(","))
    rows = run_sweep(scenes, config, progress=lambda m: print(f"[{time.perf_counter() - start:7.1f}s] {m}", flush=True))
    write_rows(rows, args.out / "error_sweep.json", args.out / "error_sweep.csv")
    plot_runtime_vs_error(rows, args.out / "runtime_vs_error.png")
    (args.out / "pareto.md").write_text(pareto_markdown(rows))
    summary = errors_per_step(rows, scenes, args.reference_step)
    (args.out / "errors_per_step.json").write_text(json.dumps(summary, indent=1) + "\n")
    (args.out / "errors_per_step.md").write_text(errors_markdown(summary))
    print(errors_markdown(summary))
    stress_summary = None
    if not args.no_stress:
        results = run_suite(include_slow=args.slow)
        write_stability_table(results, args.out / "stability.json", args.out / "stability.md")
        print(stability_markdown(results))
        stress_summary = {
            "cases": len(results),
            "passed": sum(r.passed for r in results),
            "failed": [r.case for r in results if not r.passed],
        }
    meta = {
        "config": {k: v for k, v in vars(config).items()},
        "datasets": args.datasets,
        "size": args.size,
        "presets": args.presets,
        "image": args.image,
        "rotation": ROTATION,
        "rows": len(rows),
        "seconds": time.perf_counter() - start,
        "omp_wait_policy": os.environ.get("OMP_WAIT_POLICY"),
        "stress": stress_summary,
    }
    write_json(args.out / "meta.json", "error_sweep", meta, backend="cpu", indent=1)
    print(f"wrote {args.out}/ ({len(rows)} sweep rows) in {time.perf_counter() - start:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
