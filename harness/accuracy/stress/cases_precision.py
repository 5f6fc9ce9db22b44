"""Stress cases of precision: sample positions after 10^6 samples and steps of 1e-3 voxel (past 2^24 samples)."""

from __future__ import annotations

import numpy as np

import engine
from harness.accuracy.image_metrics import image_error
from harness.accuracy.reference_renderer import render_reference
from harness.accuracy.stress.float32_model import (
    POSITION_TARGET,
    engine_sample_count,
    engine_sample_offsets,
    sample_position_study,
)
from harness.accuracy.stress.registry import StressResult, case, fast_and_slow


@case("sample positions after 10^6 samples")
def sample_positions_1e6() -> StressResult:
    """Position error of the engine's s_k / p formula over the first 10^6 samples of rays through
    n^3 volumes (n = 128 .. 2048) with dt chosen so that 10^6 samples span the ray."""
    rows = []
    for n in (128, 256, 512, 1024, 2048):
        dt = n / 1e6  # 10^6 samples cover n voxels of the ray
        rows.append(sample_position_study(n, dt, rays=8, seed=n))
    ok = [r["n"] for r in rows if r["err_vs_float32_inputs"] <= POSITION_TARGET]
    bad = [r for r in rows if r["err_vs_float32_inputs"] > POSITION_TARGET]
    text = "; ".join(
        f"n={r['n']}: {r['err_vs_float32_inputs']:.2g} ({r['err_vs_float64_ray']:.2g} incl. input rounding)"
        for r in rows
    )
    result = f"within 1e-4 for n <= {max(ok) if ok else 0}; " + text
    if bad:
        result += " -- float32 positions cannot hold 1e-4 past |p| = 2048 (half an ulp is 1.2e-4)"
    return StressResult(
        "sample positions after 10^6 samples",
        "sample k's float32 position within 1e-4 voxel of exact after 10^6 samples (k-independent error)",
        result,
        not bad,
        {"rows": rows, "target": POSITION_TARGET},
    )


def _tiny_step_case(name, nz):
    """One ray along a 1x1xnz column at step 1e-3 through a low-opacity table (alpha' ~ 1e-5 per
    sample): counts, equality, image against float64 on the same grid, and s_k precision."""
    arr = (96 + 80 * np.sin(np.arange(nz) / 37.0)).astype(np.float32).reshape(nz, 1, 1)
    tf = engine.TransferFunction.from_points([(0, 0.2, 0.4, 0.8, 0.0), (255, 1.0, 0.8, 0.4, 0.01)], (0, 255), n=256)
    step = 1e-3
    cam = engine.OrthoCamera((0.5, 0.5, -2.0), (0, 0, 1), (0, 1, 0), 1, 1, 1.0)
    vol = engine.Volume(arr)
    rays = engine.ray_setup(vol, cam, step)
    K_engine = int(rays["samples"][0, 0])
    K_exact = engine_sample_count(rays["length"][0, 0], step)
    tree, _ = engine.build_lbvh(vol, tf, mode="range", cache=False)
    naive, ni = engine.render(vol, tf, cam, step=step, ert=None, pixel_stats=True)
    bvh, bi = engine.render(vol, tf, cam, tree, step=step, ert=None, force_bvh=True)
    grid = render_reference(arr, tf, cam, step=step, rule="engine")
    fine = render_reference(arr, tf, cam, step=step, rule="midpoint")
    k = np.arange(K_engine, dtype=np.int64)
    p = engine_sample_offsets(k, step)
    exact = k.astype(np.float64) * float(np.float32(step))
    pos_err = float(np.abs(p - exact).max())
    repeats = int(np.count_nonzero(np.diff(p) == 0))
    half_ulp = float(np.spacing(np.float32(nz))) / 2
    eg, ef = image_error(naive, grid), image_error(naive, fine)
    details = {
        "nz": nz,
        "step": step,
        "K_engine": K_engine,
        "K_exact": K_exact,
        "samples_taken": ni.samples,
        "pixel_samples": int(ni.pixel_stats["samples"][0, 0]),
        "past_2^24": K_engine > 2**24,
        "grid": eg.as_dict(),
        "reference": ef.as_dict(),
        "alpha": float(naive[0, 0, 3]),
        "position_err_max": pos_err,
        "position_half_ulp_bound": half_ulp,
        "coincident_samples": repeats,
    }
    failures = []
    if not (K_engine == K_exact == ni.samples == details["pixel_samples"] == bi.samples):
        failures.append(
            f"sample counts disagree: K={K_engine}, exact {K_exact}, taken {ni.samples}, "
            f"per pixel {details['pixel_samples']}, bvh {bi.samples}"
        )
    if not np.array_equal(naive, bvh):
        failures.append("BVH image differs from naive")
    if eg.max_abs > 1e-3:
        failures.append(f"naive vs float64 same grid {eg.max_abs:.3g} > 1e-3")
    if pos_err > half_ulp:
        failures.append(f"sample offsets off by {pos_err:.3g} > half an ulp {half_ulp:.3g}")
    counts = "counted and taken exactly" if K_engine == K_exact == ni.samples == bi.samples else "MISCOUNTED"
    result = (
        f"K={K_engine} samples {counts}; alpha {float(naive[0, 0, 3]):.5f} vs float64 same grid "
        f"{float(grid[0, 0, 3]):.5f} (max abs {eg.max_abs:.2g}); s_k off by <= {pos_err:.2g} voxel (half-ulp "
        f"bound {half_ulp:.2g}), {repeats} coincident s_k"
    )
    if failures:
        result = "; ".join(failures) + " -- " + result
    return StressResult(
        name,
        "exact sample count (no int32/float overflow), BVH == naive, naive within 1e-3 of float64 "
        "same grid, s_k within half a float32 ulp (no drift)",
        result,
        not failures,
        details,
    )


# Step 1e-3 along a 1x1x2000 column (2e6 samples on one ray) and a 1x1x17000 one (1.7e7 > 2^24 samples).
fast_and_slow(_tiny_step_case, ("step 1e-3 voxel (2e6 samples)", 2000), ("step 1e-3 voxel (past 2^24 samples)", 17000))
