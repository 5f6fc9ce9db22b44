"""Stress cases of errors and memory: NaN/Inf voxels are refused clearly, and large images stay O(pixels)."""

from __future__ import annotations

import numpy as np

import engine
from engine.scenes import blob_volume, ramp_tf
from harness.accuracy.image_metrics import image_error
from harness.accuracy.reference_renderer import render_reference
from harness.accuracy.stress.check import TOL_GRID
from harness.accuracy.stress.registry import StressResult, case, fast_and_slow
from harness.accuracy.stress.rss import render_in_subprocess


@case("NaN/Inf voxels")
def nonfinite_voxels() -> StressResult:
    """NaN, +Inf and -Inf voxels are rejected with a ValueError naming the count and the first
    position; ``nonfinite=<value>`` replaces them and renders like the replaced array."""
    failures, messages = [], {}
    base = blob_volume((12, 10, 14), seed=15, count=3, radius=2.5, dtype=np.float32)
    for bad in (np.nan, np.inf, -np.inf):
        arr = base.copy()
        arr[3, 4, 5] = bad
        arr[7, 1, 2] = bad
        try:
            engine.Volume(arr)
            failures.append(f"{bad}: accepted")
        except ValueError as err:
            messages[str(bad)] = str(err)
            if "NaN/Inf" not in str(err) or "x=5, y=4, z=3" not in str(err) or "2 NaN" not in str(err):
                failures.append(f"{bad}: unclear message {err}")
        try:
            render_reference(arr, ramp_tf(30), engine.OrthoCamera((7, 5, -5), (0, 0, 1), (0, 1, 0), 2, 2, 1.0))
            failures.append(f"{bad}: the reference renderer accepted it")
        except ValueError:
            pass
    arr = base.copy()
    arr[3, 4, 5] = np.nan
    replaced = base.copy()
    replaced[3, 4, 5] = 0.0
    tf = ramp_tf(30)
    cam = engine.OrthoCamera.fit(engine.Volume(base), 16, 16, (10, 20, 30))
    a, _ = engine.render(engine.Volume(arr, nonfinite=0.0), tf, cam)
    b, _ = engine.render(engine.Volume(replaced), tf, cam)
    if not np.array_equal(a, b):
        failures.append("nonfinite=0 renders unlike the replaced array")
    result = (
        "ValueError naming count and first position; nonfinite=0 renders as replaced"
        if not failures
        else "; ".join(failures)
    )
    return StressResult(
        "NaN/Inf voxels",
        "clear ValueError (count, first position); documented replacement",
        result,
        not failures,
        {"messages": messages},
    )


BYTES_PER_PIXEL_BOUND = 96  # engine image + per-pixel counters + the returned copy, with slack


def _large_image_case(name, size) -> StressResult:
    try:
        info, naive_pick = render_in_subprocess(size)
    except RuntimeError as err:
        return StressResult(name, "memory bounded", f"subprocess failed: {err}", False, {})
    pixels = size * size
    growth = info["after"] - info["before_rss"]
    bound = BYTES_PER_PIXEL_BOUND * pixels + (64 << 20)
    arr = blob_volume((32, 32, 32), seed=16, count=5, radius=4.0)
    vol = engine.Volume(arr)
    cam = engine.OrthoCamera.fit(vol, size, size, (20, 30, 0))
    pick = np.asarray(info.pop("pick"))
    grid = render_reference(arr, ramp_tf(30), cam, step=0.5, rule="engine", pixels=pick)
    eg = image_error(naive_pick, grid)
    details = {
        **info,
        "pixels": pixels,
        "peak_growth_bytes": growth,
        "bound_bytes": bound,
        "bytes_per_pixel": growth / pixels,
        "grid_subset": eg.as_dict(),
        "subset_pixels": int(pick.size),
    }
    failures = []
    if growth > bound:
        failures.append(f"peak RSS grew by {growth / 2**20:.0f} MiB > bound {bound / 2**20:.0f} MiB")
    if not info["equal_on_subset"]:
        failures.append("BVH differs from naive on the pixel subset")
    if eg.max_abs > TOL_GRID:
        failures.append(f"naive vs float64 same grid on {pick.size} pixels: {eg.max_abs:.3g}")
    if not info["max_alpha"] > 0:
        failures.append("the view sees nothing")
    result = (
        f"{size}x{size}: peak RSS +{growth / 2**20:.0f} MiB ({growth / pixels:.0f} B/pixel, bound "
        f"{BYTES_PER_PIXEL_BOUND} B/pixel + 64 MiB); naive {info['naive_ms']:.0f} ms, bvh {info['bvh_ms']:.0f} ms; "
        f"equal to naive and within {eg.max_abs:.1g} of float64 on {pick.size} pixels"
    )
    if failures:
        result = "; ".join(failures)
    return StressResult(
        name,
        f"memory O(pixels) (<= {BYTES_PER_PIXEL_BOUND} B/pixel + 64 MiB), BVH == naive, naive "
        f"within {TOL_GRID:g} of float64 same grid (pixel subset)",
        result,
        not failures,
        details,
    )


# A 1024x1024 and a 4096x4096 render in a fresh process: peak RSS growth per pixel.
fast_and_slow(_large_image_case, ("1024x1024 image (memory)", 1024), ("4096x4096 image (memory)", 4096))
