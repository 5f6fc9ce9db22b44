"""The common check of the stress cases: render a scene naive and with the LBVH, compare bit for bit,
and against the float64 reference on the same grid and the fine reference; tolerances and shared views."""

from __future__ import annotations

import numpy as np

import engine
from harness.accuracy.image_metrics import image_error
from harness.accuracy.reference_renderer import render_reference
from harness.accuracy.stress.registry import StressResult

TOL_GRID = 1e-4
TOL_REF = 0.02  # naive at CONVERGED_STEP against the fine reference, smooth scenes
TOL_REF_HARD = 0.06  # hard edges (volume faces, one-entry tables): first order, about dt * tau_max
CONVERGED_STEP = 1.0 / 16.0
STRESS_REF_STEP = 1.0 / 32.0  # midpoint rule: its own error is far below TOL_REF
LENGTH_BRACKET = 2.0**-21  # relative: 8 float32 ulps of a ray length


def grid_error(image, array, tf, camera, spacing=(1.0, 1.0, 1.0), origin=(0.0, 0.0, 0.0), step=0.5, pixels=None):
    """Max abs (over pixels and channels) of an engine image against the float64 same-grid
    reference, each pixel compared with the closer of two references whose ray lengths are
    scaled by 1 -+ LENGTH_BRACKET (the engine stores the length in float32, so a sample within
    rounding of the exit point may be counted or not); returns (max abs, ambiguous pixels)."""
    refs = [
        render_reference(
            array,
            tf,
            camera,
            spacing,
            origin,
            step=step,
            rule="engine",
            pixels=pixels,
            length_scale=1.0 + sign * LENGTH_BRACKET,
        )
        for sign in (-1.0, 1.0)
    ]
    img = np.asarray(image, dtype=np.float64).reshape(-1, 4)
    errs = [np.abs(img - r.reshape(-1, 4)).max(axis=1) for r in refs]
    ambiguous = int(np.count_nonzero(np.any(refs[0] != refs[1], axis=-1)))
    return float(np.minimum(errs[0], errs[1]).max()) if img.size else 0.0, ambiguous


def check_scene(
    name,
    expectation,
    array,
    tf,
    cameras,
    *,
    spacing=(1.0, 1.0, 1.0),
    origin=(0.0, 0.0, 0.0),
    brick_sizes=(8,),
    modes=("vote", "range"),
    step=0.5,
    erts=(None,),
    tol_grid=TOL_GRID,
    tol_ref=TOL_REF,
    ref_step=STRESS_REF_STEP,
    force_bvh=False,
    expect_hit=True,
    extra=None,
) -> StressResult:
    """Renders ``array`` from each named camera naive and with the LBVH and checks the three rules.

    ``erts``: early-termination thresholds at which BVH == naive is checked (None: off).

    ``tol_grid``: allowed max abs of naive (step ``step``, ert off) against the float64 same-grid
    reference; ``tol_ref``: allowed max abs of naive at step ``CONVERGED_STEP`` against the fine
    reference (step ``ref_step``, midpoint); ``expect_hit``: True if every view must see non-zero
    alpha, False if every view must render empty, None for no check.
    """
    details = {
        "step": step,
        "spacing": list(spacing),
        "origin": list(origin),
        "dims": list(array.shape[::-1]),
        "tol_grid": tol_grid,
        "tol_ref": tol_ref,
        "ref_step": ref_step,
        "converged_step": CONVERGED_STEP,
        "cameras": {},
    }
    failures = []
    grid_worst, ref_worst = 0.0, 0.0
    for bs in brick_sizes:
        vol = engine.Volume(array, spacing=spacing, origin=origin, brick_size=bs)
        trees = {m: engine.build_lbvh(vol, tf, mode=m, cache=False)[0] for m in modes}
        for cam_name, cam in cameras.items():
            key = f"{cam_name}/b{bs}"
            info_cam = {}
            naive_off = None
            for ert in erts:
                naive, ni = engine.render(vol, tf, cam, None, step=step, ert=ert)
                if ert is None:
                    naive_off = naive
                info_cam[f"naive_samples_ert{ert}"] = ni.samples
                for m, tree in trees.items():
                    img, bi = engine.render(vol, tf, cam, tree, step=step, ert=ert, force_bvh=force_bvh)
                    bad = int(np.count_nonzero(np.any(img != naive, axis=-1)))
                    info_cam[f"{m}_ert{ert}_pixels_differing"] = bad
                    info_cam[f"{m}_path"] = bi.path
                    if bad:
                        failures.append(f"{key} {m} ert={ert}: {bad} pixels differ from naive")
            if naive_off is None:
                naive_off, _ = engine.render(vol, tf, cam, None, step=step, ert=None)
            if not np.all(np.isfinite(naive_off)):
                failures.append(f"{key}: non-finite pixels")
            if bs == brick_sizes[0]:
                eg, ambiguous = grid_error(naive_off, array, tf, cam, spacing, origin, step)
                fine = render_reference(array, tf, cam, spacing, origin, step=ref_step, rule="midpoint")
                converged, _ = engine.render(vol, tf, cam, None, step=CONVERGED_STEP, ert=None)
                ef = image_error(converged, fine)
                info_cam.update(
                    grid_max_abs=eg,
                    grid_ambiguous_pixels=ambiguous,
                    reference_at_step=image_error(naive_off, fine).as_dict(),
                    reference_converged=ef.as_dict(),
                    max_alpha=float(naive_off[..., 3].max()),
                )
                grid_worst, ref_worst = max(grid_worst, eg), max(ref_worst, ef.max_abs)
                if eg > tol_grid:
                    failures.append(f"{key}: naive vs float64 same-grid max abs {eg:.3g} > {tol_grid:g}")
                if ef.max_abs > tol_ref:
                    failures.append(
                        f"{key}: naive (step {CONVERGED_STEP:g}) vs fine reference max abs "
                        f"{ef.max_abs:.3g} > {tol_ref:g}"
                    )
                if expect_hit is True and not naive_off[..., 3].max() > 0:
                    failures.append(f"{key}: the view sees nothing")
                if expect_hit is False and np.any(naive_off):
                    failures.append(f"{key}: expected an empty image")
            details["cameras"][key] = info_cam
    if extra:
        failures.extend(extra(details) or [])
    details.update(grid_max_abs=grid_worst, reference_max_abs=ref_worst, failures=failures)
    passed = (
        f"equal to naive on {len(cameras)} view(s) x {len(brick_sizes)} brick size(s) x {len(modes)} mode(s); "
        f"vs float64 same grid {grid_worst:.2g}, vs fine reference {ref_worst:.2g} (max abs)"
    )
    return outcome(name, expectation, failures, passed, details)


def outcome(name, expectation, failures, passed, details) -> StressResult:
    """A case's result: its first failures counted and joined, or the text `passed` when there are none."""
    result = f"{len(failures)} failure(s): " + "; ".join(failures[:3]) if failures else passed
    return StressResult(name, expectation, result, not failures, details)


EQUAL = (
    "BVH == naive bit for bit; naive within {tg:g} of float64 on the same grid, and at step 1/16 within {tr:g} "
    "of the fine reference (max abs)"
)


def expect(extra="", tg=TOL_GRID, tr=TOL_REF):
    """The expectation text of a check_scene case (EQUAL with its tolerances), `extra` first."""
    text = EQUAL.format(tg=tg, tr=tr)
    return f"{extra}; {text}" if extra else text


def diagonal_camera(centre, direction, up, pixel, size):
    """Orthographic camera whose central pixel (odd size) ray passes through ``centre``."""
    d = np.asarray(direction, dtype=np.float64)
    d /= np.linalg.norm(d)
    return engine.OrthoCamera(np.asarray(centre, dtype=np.float64) - 40.0 * d, d, up, size, size, pixel)


def merge_results(name, expectation, results) -> StressResult:
    """One result from several check_scene results of a case: their failures joined, the worst errors kept."""
    failures = [f for r in results for f in r.details.get("failures", [])]
    details = {f"part{i}": r.details for i, r in enumerate(results)}
    grid = max(r.details.get("grid_max_abs", 0.0) for r in results)
    ref = max(r.details.get("reference_max_abs", 0.0) for r in results)
    passed = (
        f"equal to naive in {len(results)} configurations; vs float64 same grid {grid:.2g}, vs fine reference {ref:.2g}"
    )
    return outcome(name, expectation, failures, passed, details)


def framing_views(shape, size=25):
    """Three views framing a volume of ``shape``: rotated ortho, rotated perspective, ortho along x."""
    vol = engine.Volume(np.zeros(shape, np.uint8))
    return {
        "ortho": engine.OrthoCamera.fit(vol, size, size, (20, 30, 10)),
        "persp": engine.PerspectiveCamera.fit(vol, size, size, (-35, 60, 0)),
        "axis": engine.OrthoCamera.fit(vol, size, size, (0, 90, 0)),
    }
