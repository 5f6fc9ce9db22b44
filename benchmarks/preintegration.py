"""Pre-integration targets (issue 26), measured in one run on one backend; prints ratios, asserts nothing.

    python -m benchmarks.preintegration [--size 256] [--image 256] [--pixels 2048] [--out FILE]

For each dataset (n-body and aneurism-like, ``--size``^3 uint8), one rotated orthographic view:

- narrow preset, step 0.5: error of point samples and of pre-integrated segments against the float64
  reference (harness.accuracy.reference_renderer, midpoint rule at ``--reference-step``, on ``--pixels``
  visible pixels, fixed seed): RMSE, the share of pixels off by more than 1/255 (target: at most 1 % for
  pre-integration) and PSNR;
- time at equal error: the largest plain step of ``PLAIN_STEPS`` whose RMSE reaches the pre-integrated
  step-0.5 RMSE, and its render time over the pre-integrated one (target: at least 3x);
- sparse preset, step 0.5: pre-integrated render time over plain (target: at most 1.3x);
- the segment table's build time (RenderInfo.preintegration_ms) at the preset's table size.

Renders use the default LBVH (engine.build_lbvh, range mode) with the automatic path; times are medians of
``--repeats`` renders after one warm-up, point and pre-integrated renders interleaved.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

import engine
from benchmarks.common import median, write_json
from datasets_gen import cache, presets
from harness.accuracy.image_metrics import image_error
from harness.accuracy.reference_renderer import render_reference

PRE = "preintegrated"
POINT = engine.DEFAULT_CLASSIFICATION
STEP = 0.5
PLAIN_STEPS = (0.5, 0.25, 0.125, 0.0625, 0.03125)
ROTATION = (30.0, 45.0, 0.0)
FRAC_OFF_TARGET = 0.01
EQUAL_ERROR_SPEEDUP_TARGET = 3.0
SPARSE_COST_TARGET = 1.3


def scene(name, preset_name, size):
    """(array, transfer function, spacing, origin) of a datasets_gen volume and preset."""
    data = cache.get_or_generate(name, size, "uint8", 0)
    preset = presets.get(name, preset_name, "uint8")
    return np.ascontiguousarray(data.array), engine.TransferFunction(preset.table, preset.domain), data


def timed(volume, tf, camera, tree, step, classification, repeats):
    """(image, median render ms, table build ms of the first render) after one warm-up render."""
    image, first = engine.render(volume, tf, camera, tree, step=step, classification=classification)
    times = []
    for _ in range(repeats):
        _, info = engine.render(volume, tf, camera, tree, step=step, classification=classification)
        times.append(info.ms)
    return image, median(times), first.preintegration_ms


def measure_dataset(name, size, image, pixels, reference_step, repeats, progress) -> dict:
    """The narrow preset's errors and time at equal error, and the sparse preset's cost, of one dataset."""
    out = {"dataset": f"{name}{size}"}
    arr, tf, data = scene(name, "narrow", size)
    volume = engine.Volume(arr, spacing=data.spacing, origin=data.origin)
    camera = engine.OrthoCamera.fit(volume, image, image, ROTATION)
    tree, _ = engine.build_lbvh(volume, tf, mode="range")
    pre, pre_ms, table_ms = timed(volume, tf, camera, tree, STEP, PRE, repeats)
    plain = {}
    for step in PLAIN_STEPS:
        plain[step] = timed(volume, tf, camera, tree, step, POINT, repeats)[:2]
    visible = np.flatnonzero((pre[..., 3] > 0).ravel() | (plain[STEP][0][..., 3] > 0).ravel())
    rng = np.random.default_rng(0)
    chosen = np.sort(rng.choice(visible, size=min(pixels, visible.size), replace=False))
    t0 = time.perf_counter()
    ref = render_reference(arr, tf, camera, data.spacing, data.origin, step=reference_step, pixels=chosen)
    progress(f"{name}{size} narrow: reference on {chosen.size} pixels in {time.perf_counter() - t0:.0f} s")

    def error(img):
        return image_error(img.reshape(-1, 4)[chosen], ref)

    pre_err = error(pre)
    plain_err = {step: error(img) for step, (img, _) in plain.items()}
    equal = next((s for s in PLAIN_STEPS if plain_err[s].rmse <= pre_err.rmse), None)
    out["narrow"] = {
        "pixels": int(chosen.size),
        "reference_step": reference_step,
        "table_entries": tf.size,
        "table_build_ms": table_ms,
        "preintegrated": {"step": STEP, "render_ms": pre_ms, **pre_err.as_dict()},
        "plain": [{"step": s, "render_ms": plain[s][1], **plain_err[s].as_dict()} for s in PLAIN_STEPS],
        "plain_step_at_equal_rmse": equal,
        "speedup_at_equal_rmse": plain[equal][1] / pre_ms if equal is not None else None,
    }
    arr, tf, data = scene(name, "sparse", size)
    volume = engine.Volume(arr, spacing=data.spacing, origin=data.origin)
    tree, _ = engine.build_lbvh(volume, tf, mode="range")
    point_times, pre_times = [], []
    for _ in range(repeats):  # interleaved, so that load changes hit both alike
        point_times.append(timed(volume, tf, camera, tree, STEP, POINT, 1)[1])
        pre_times.append(timed(volume, tf, camera, tree, STEP, PRE, 1)[1])
    out["sparse"] = {
        "step": STEP,
        "point_ms": median(point_times),
        "preintegrated_ms": median(pre_times),
        "cost": median(pre_times) / median(point_times),
    }
    return out


def report(rows) -> str:
    """The targets as text: one block per dataset."""
    lines = []
    for r in rows:
        n, s = r["narrow"], r["sparse"]
        p = n["preintegrated"]
        lines.append(f"{r['dataset']} (table {n['table_entries']} entries, built in {n['table_build_ms']:.1f} ms)")
        lines.append(
            f"  narrow step {STEP:g}: pre-integrated RMSE {p['rmse']:.3g}, PSNR {p['psnr']:.1f} dB, "
            f"{100 * p['frac_off']:.1f} % of pixels off by > 1/255 (target <= {100 * FRAC_OFF_TARGET:g} %)"
        )
        for q in n["plain"]:
            lines.append(
                f"  narrow step {q['step']:g}: plain RMSE {q['rmse']:.3g}, PSNR {q['psnr']:.1f} dB, "
                f"{100 * q['frac_off']:.1f} % off, {q['render_ms']:.1f} ms"
            )
        if n["plain_step_at_equal_rmse"] is None:
            lines.append(f"  time at equal error: no plain step down to {PLAIN_STEPS[-1]:g} reaches that RMSE")
        else:
            lines.append(
                f"  time at equal error: plain step {n['plain_step_at_equal_rmse']:g} is "
                f"{n['speedup_at_equal_rmse']:.2f}x the pre-integrated time {p['render_ms']:.1f} ms "
                f"(target >= {EQUAL_ERROR_SPEEDUP_TARGET:g}x)"
            )
        lines.append(
            f"  sparse step {STEP:g}: pre-integrated {s['preintegrated_ms']:.1f} ms / plain {s['point_ms']:.1f} ms "
            f"= {s['cost']:.2f}x (target <= {SPARSE_COST_TARGET:g}x)"
        )
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.preintegration", description=__doc__.splitlines()[0])
    p.add_argument("--datasets", default="nbody,aneurism", help="comma-separated datasets_gen names")
    p.add_argument("--size", type=int, default=256, help="volume edge in voxels (default 256)")
    p.add_argument("--image", type=int, default=256, help="image edge in pixels (default 256)")
    p.add_argument("--pixels", type=int, default=2048, help="visible pixels the reference renders (default 2048)")
    p.add_argument("--reference-step", type=float, default=1.0 / 32.0, help="reference step in voxels")
    p.add_argument("--repeats", type=int, default=3, help="timed renders per point (default 3)")
    p.add_argument("--out", type=Path, default=None, help="JSON output (benchmarks envelope)")
    args = p.parse_args(argv)
    start = time.perf_counter()

    def progress(message):
        print(f"[{time.perf_counter() - start:6.0f}s] {message}", flush=True)

    rows = []
    for name in args.datasets.split(","):
        rows.append(
            measure_dataset(name, args.size, args.image, args.pixels, args.reference_step, args.repeats, progress)
        )
        progress(f"{name}{args.size} done")
    print(report(rows))
    if args.out is not None:
        payload = {"rows": rows, "rotation": ROTATION, "image": args.image, "repeats": args.repeats}
        write_json(args.out, "preintegration", payload, backend="cpu")
    return 0


if __name__ == "__main__":
    sys.exit(main())
