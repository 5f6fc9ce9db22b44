"""Adversarial stress suite of the engine's renderers and its stability table.

Every case builds a scene that is hard for ray/box arithmetic or for float32 precision (rays in
brick face planes and through corners, grazing rays, far origins, extreme spacing, tiny steps,
degenerate dimensions, ...) and checks, on the CPU backend:

1. no crash: the engine either renders or raises a clear error (ValueError naming the problem);
2. accelerated == naive bit for bit: the LBVH in modes ``vote`` and ``range`` (brick size 8
   unless the case says otherwise; early termination off, and at 0.99 where the case says so);
3. naive close to float64, two ways: (a) the naive image (step 0.5, early termination off)
   against ``harness.reference_renderer`` on the engine's own sample grid (``rule="engine"``),
   which differs only by the engine's float32 rounding: max abs <= ``TOL_GRID`` = 1e-4 unless
   the case states otherwise; (b) the naive image at step ``CONVERGED_STEP`` = 1/16 against
   the fine reference (midpoint rule, step ``STRESS_REF_STEP`` = 1/32): max abs <= ``TOL_REF``
   = 0.02 for smooth scenes, ``TOL_REF_HARD`` = 0.06 for scenes with hard edges (the engine's
   left-point sum is first order: its error reaches about dt * tau_max there).

A case is a function returning a ``StressResult`` (case, expectation, result, passed,
details); ``run_suite`` runs them and ``write_stability_table`` writes the table (case,
expectation, result, passed) as JSON and Markdown for the report. ``python -m
harness.stress_suite --json PATH`` runs the suite in its own process.

The sample-position cases mirror the engine's formula (engine/include/bvh/ray.h
``sample_offset``, marcher.h ``march_range``) in numpy float32: s_k = float(double(k) *
double(dt)), p = e + s_k * d, each product and sum rounded to float32 (the engine is built
with floating-point contraction off, so there is no FMA).
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import textwrap
from dataclasses import dataclass, field
from pathlib import Path
from collections.abc import Callable

import numpy as np

import engine
from engine.scenes import blob_volume, face_plane_camera, ramp_tf
from harness.image_metrics import image_error
from harness.reference_renderer import render_reference, voxel_segments

TOL_GRID = 1e-4
TOL_REF = 0.02  # naive at CONVERGED_STEP against the fine reference, smooth scenes
TOL_REF_HARD = 0.06  # hard edges (volume faces, one-entry tables): first order, about dt * tau_max
CONVERGED_STEP = 1.0 / 16.0
STRESS_REF_STEP = 1.0 / 32.0  # midpoint rule: its own error is far below TOL_REF
LENGTH_BRACKET = 2.0**-21  # relative: 8 float32 ulps of a ray length
POSITION_TARGET = 1e-4  # voxels: wanted accuracy of a sample position after 10^6 samples


@dataclass
class StressResult:
    """Outcome of one stress case: what was expected, what happened, and the measurements."""

    case: str
    expectation: str
    result: str
    passed: bool
    details: dict = field(default_factory=dict)

    def row(self) -> dict:
        """The stability-table row (case, expectation, result, passed)."""
        return {"case": self.case, "expectation": self.expectation, "result": self.result, "passed": self.passed}


@dataclass(frozen=True)
class Case:
    """A registered stress case; ``slow`` ones are left out of the default run."""

    name: str
    run: Callable[[], StressResult]
    slow: bool = False


CASES: dict[str, Case] = {}


def case(name: str, slow: bool = False):
    """Decorator: registers a zero-argument function returning a StressResult under ``name``."""

    def wrap(fn):
        if name in CASES:
            raise ValueError(f"stress case {name!r} is registered twice")
        CASES[name] = Case(name, fn, slow)
        return fn

    return wrap


def case_names(include_slow: bool = False) -> list[str]:
    """Names of the registered cases, in registration order."""
    return [c.name for c in CASES.values() if include_slow or not c.slow]


def run_case(name: str) -> StressResult:
    """Runs one case; an unexpected exception becomes a failed result that names it."""
    if name not in CASES:
        raise ValueError(f"unknown stress case {name!r}; known: {', '.join(CASES)}")
    try:
        return CASES[name].run()
    except Exception as err:  # a crash is a result of the suite, recorded, not raised
        return StressResult(
            name,
            "defined result or clear error",
            f"crashed: {type(err).__name__}: {err}",
            False,
            {"exception": repr(err)},
        )


def run_suite(include_slow: bool = False, names=None) -> list[StressResult]:
    """Runs the named cases (default: every registered one, slow ones only if asked)."""
    return [run_case(n) for n in (names or case_names(include_slow))]


def stability_table(results) -> list[dict]:
    """Rows (case, expectation, result, passed) of results."""
    return [r.row() for r in results]


def write_stability_table(results, json_path, md_path=None) -> None:
    """Writes the stability table (and every case's details) as JSON, and as Markdown if asked."""
    json_path = Path(json_path)
    json_path.parent.mkdir(parents=True, exist_ok=True)
    payload = {"rows": stability_table(results), "details": {r.case: r.details for r in results}}
    json_path.write_text(json.dumps(_jsonable(payload), indent=1, allow_nan=True) + "\n")
    if md_path is not None:
        Path(md_path).write_text(stability_markdown(results))


def stability_markdown(results) -> str:
    """The stability table as a Markdown table."""
    lines = ["| case | expectation | result | passed |", "|---|---|---|---|"]
    for r in results:
        cells = [r.case, r.expectation, r.result, "yes" if r.passed else "**no**"]
        lines.append("| " + " | ".join(c.replace("|", "\\|").replace("\n", " ") for c in cells) + " |")
    return "\n".join(lines) + "\n"


def _jsonable(value):
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.floating, float)):
        v = float(value)
        return v if math.isfinite(v) else str(v)
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    return value


# ---------------------------------------------------------------------------------------------
# Scenes and the common check
# ---------------------------------------------------------------------------------------------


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
    if failures:
        result = f"{len(failures)} failure(s): " + "; ".join(failures[:3])
    else:
        result = (
            f"equal to naive on {len(cameras)} view(s) x {len(brick_sizes)} brick size(s) x {len(modes)} mode(s); "
            f"vs float64 same grid {grid_worst:.2g}, vs fine reference {ref_worst:.2g} (max abs)"
        )
    return StressResult(name, expectation, result, not failures, details)


EQUAL = (
    "BVH == naive bit for bit; naive within {tg:g} of float64 on the same grid, and at step 1/16 within {tr:g} "
    "of the fine reference (max abs)"
)


def _expect(extra="", tg=TOL_GRID, tr=TOL_REF):
    text = EQUAL.format(tg=tg, tr=tr)
    return f"{extra}; {text}" if extra else text


# ---------------------------------------------------------------------------------------------
# Ray geometry cases
# ---------------------------------------------------------------------------------------------


@case("axis-aligned rays (+0.0 and -0.0 components)")
def axis_aligned_signed_zero() -> StressResult:
    """Ortho views along +-x, +-y, +-z whose zero direction components are +0.0 (x+, y-, z+) or
    -0.0 (x-, y+, z-), so every axis meets both signs; pixel centres on voxel face planes."""
    arr = blob_volume((21, 18, 20), seed=1, count=5, radius=3.5)
    tf = ramp_tf(30)
    cams = {}
    for axis in range(3):
        for sign in (1.0, -1.0):
            zs = sign * (-1.0) ** axis
            cams[f"{'xyz'[axis]}{'+' if sign > 0 else '-'}/zero{'+' if zs > 0 else '-'}"] = face_plane_camera(
                arr.shape[::-1], axis, sign, zero_sign=zs
            )

    def zeros(details):
        vol = engine.Volume(arr)
        out = []
        for n, cam in cams.items():
            rays = engine.ray_setup(vol, cam)
            hit = rays["length"] > 0
            axis = "xyz".index(n[0])
            others = [a for a in range(3) if a != axis]
            if not np.all(rays["dir"][..., others][hit] == 0):
                out.append(f"{n}: zero direction components not exactly 0 in voxel space")
        return out

    return check_scene(
        "axis-aligned rays (+0.0 and -0.0 components)",
        _expect("rays exactly along an axis with both signs of zero"),
        arr,
        tf,
        cams,
        extra=zeros,
        erts=(None, 0.99),
    )


@case("rays inside brick face planes")
def brick_face_planes() -> StressResult:
    """Every ray runs inside voxel face planes; those at multiples of the brick size inside brick
    face planes, and at crossings of two of them along brick edges; brick sizes 4, 8, 16, 32."""
    arr = blob_volume((34, 33, 35), seed=2, count=6, radius=3.0)
    tf = ramp_tf(30)
    cams = {
        "z+": face_plane_camera(arr.shape[::-1], 2, 1.0),
        "x-": face_plane_camera(arr.shape[::-1], 0, -1.0),
        "y+half": face_plane_camera(arr.shape[::-1], 1, 1.0, pixel=0.5),
    }
    return check_scene(
        "rays inside brick face planes",
        _expect("rays in brick face planes and along brick edges"),
        arr,
        tf,
        cams,
        brick_sizes=engine.BRICK_SIZES,
        erts=(None, 0.99),
    )


def _diagonal_camera(centre, direction, up, pixel, size):
    """Orthographic camera whose central pixel (odd size) ray passes through ``centre``."""
    d = np.asarray(direction, dtype=np.float64)
    d /= np.linalg.norm(d)
    return engine.OrthoCamera(np.asarray(centre, dtype=np.float64) - 40.0 * d, d, up, size, size, pixel)


@case("rays through brick edges and corners")
def brick_edges_corners() -> StressResult:
    """Diagonal rays through the brick corners (8k, 8k, 8k), rays in the plane z = 8 through
    brick edges, and perspective eyes placed exactly on a brick corner, edge and face."""
    arr = blob_volume((32, 32, 32), seed=3, count=8, radius=3.0)
    tf = ramp_tf(25)
    cams = {
        "diag-corners": _diagonal_camera((16, 16, 16), (1, 1, 1), (0, 0, 1), 8 / math.sqrt(2) / 4, 33),
        "diag-corners-neg": _diagonal_camera((16, 16, 16), (-1, -1, -1), (0, 1, 0), 8 / math.sqrt(2) / 2, 17),
        "edges-z8": _diagonal_camera((16, 16, 8), (1, 1, 0), (0, 0, 1), 8 / math.sqrt(2) / 4, 33),
        "eye-on-corner": engine.PerspectiveCamera((8, 8, 8), (1, 1.3, 0.7), (0, 0, 1), 31, 31, fovy=120),
        "eye-on-edge": engine.PerspectiveCamera((16, 8, 11.5), (-0.3, 1, 0.2), (0, 0, 1), 31, 31, fovy=100),
        "eye-on-face": engine.PerspectiveCamera((16, 13.25, 17.5), (1, 0, 0), (0, 0, 1), 31, 31, fovy=90),
    }
    return check_scene(
        "rays through brick edges and corners",
        _expect("rays through brick corners and along edges"),
        arr,
        tf,
        cams,
        brick_sizes=(4, 8),
    )


@case("grazing rays")
def grazing_rays() -> StressResult:
    """Rays almost parallel to brick and volume faces: direction components 1e-7, 1e-19 and
    1e-25 (the engine flushes components under 1e-20 to 0), skimming y = 8 and the face y = 0."""
    arr = blob_volume((24, 24, 40), seed=4, count=6, radius=3.0)
    arr[:, 7:9, :] = np.maximum(arr[:, 7:9, :], 120)
    tf = ramp_tf(30)
    cams = {}
    for tilt in (1e-7, 1e-19, 1e-25):
        cams[f"skim-y8-{tilt:g}"] = engine.OrthoCamera((-3, 8, 12), (1, tilt, 0.3 * tilt), (0, 1, 0), 9, 9, 1.0)
        cams[f"skim-face-y0-{tilt:g}"] = engine.OrthoCamera((-3, 4, 12), (1, -tilt, 0), (0, 1, 0), 9, 9, 1.0)
    cams["shallow-0.01"] = engine.OrthoCamera((-3, 12, 12), (1, 0.01, 0.002), (0, 1, 0), 24, 24, 1.0)
    cams["grazing-box-edge"] = engine.OrthoCamera((20, -3, 24), (1e-6, 1, -1e-6), (0, 0, 1), 41, 7, 1.0)
    return check_scene("grazing rays", _expect("rays within 1e-25..1e-2 of face planes"), arr, tf, cams)


@case("camera inside the volume")
def camera_inside() -> StressResult:
    """Perspective eyes inside the volume (in an empty brick) and an ortho image plane that cuts it."""
    arr = blob_volume((40, 36, 38), seed=5, count=6, radius=4.0)
    tf = ramp_tf(30)
    vol = engine.Volume(arr)
    bricks = vol.classify(tf, "range").mask()
    empty = np.argwhere(~bricks)
    if empty.size == 0:
        raise RuntimeError("scene has no empty brick to place the camera in")
    bz, by, bx = empty[len(empty) // 2]
    eye = np.array((bx * 8 + 4.3, by * 8 + 3.7, bz * 8 + 4.1))
    k, j, i = np.unravel_index(np.argmax(arr), arr.shape)
    look = np.array((i + 0.5, j + 0.5, k + 0.5)) - eye
    cams = {
        "persp-empty-brick": engine.PerspectiveCamera(eye, look, (0, 1, 0), 33, 29, fovy=90),
        "persp-wide": engine.PerspectiveCamera((19, 18, 20), (-1, 0.2, 0.1), (0, 1, 0), 32, 32, fovy=150),
        "ortho-plane-inside": engine.OrthoCamera((19, 18, 20), (0.2, 0.3, 1), (0, 1, 0), 40, 40, 1.1),
    }

    def eye_empty(details):
        details["eye_brick"] = [int(bx), int(by), int(bz)]
        return []

    return check_scene(
        "camera inside the volume",
        _expect("eye inside an empty brick; ortho plane inside"),
        arr,
        tf,
        cams,
        extra=eye_empty,
        erts=(None, 0.99),
    )


@case("camera inside a non-empty brick")
def camera_inside_nonempty() -> StressResult:
    """Perspective eye at the brightest voxel (inside a non-empty brick), several directions."""
    arr = blob_volume((40, 40, 40), seed=6, count=8, radius=5.0)
    tf = ramp_tf(30)
    k, j, i = np.unravel_index(np.argmax(arr), arr.shape)
    eye = (i + 0.3, j + 0.6, k + 0.2)
    cams = {
        f"dir{n}": engine.PerspectiveCamera(eye, d, (0, 1, 0) if abs(d[1]) < 0.9 else (1, 0, 0), 30, 30, fovy=100)
        for n, d in enumerate([(0.3, -0.5, 0.8), (-1, 0, 0), (0, 1, 0), (0.5, 0.5, -0.7)])
    }
    vol = engine.Volume(arr)
    brick = (i // 8, j // 8, k // 8)
    nonempty = bool(vol.classify(tf, "range").mask()[brick[2], brick[1], brick[0]])

    def check(details):
        details["eye_brick_nonempty"] = nonempty
        return [] if nonempty else ["eye brick is empty: the case does not test what it says"]

    return check_scene(
        "camera inside a non-empty brick", _expect("eye inside a non-empty brick"), arr, tf, cams, extra=check
    )


@case("rays that miss")
def rays_that_miss() -> StressResult:
    """Views that look away, pass beside the box, or run parallel just outside a face (by 1e-9
    voxel); rays exactly on the outer faces y = 0 and y = ny do hit (the box is closed)."""
    arr = blob_volume((20, 20, 20), seed=7, count=4, radius=3.0)
    arr[:, 0, :] = 200
    arr[:, -1, :] = 200
    tf = ramp_tf(30)
    vol = engine.Volume(arr)
    misses = {
        "looking-away": engine.OrthoCamera((10, 10, -50), (0, 0, -1), (0, 1, 0), 16, 16, 1.0),
        "beside": engine.OrthoCamera((40, 10, -5), (0, 0, 1), (0, 1, 0), 16, 16, 1.0),
        "persp-away": engine.PerspectiveCamera((10, 10, 30), (0, 0.1, 1), (0, 1, 0), 16, 16, fovy=60),
        "parallel-outside-y": engine.OrthoCamera((10, -1e-9, -5), (0, 0, 1), (0, 1, 0), 15, 1, 1.0),
        "parallel-outside-y-hi": engine.OrthoCamera((10, 20 + 1e-9, -5), (0, 0, 1), (0, 1, 0), 15, 1, 1.0),
    }
    on_face = {
        "on-face-y0": engine.OrthoCamera((10, 0.0, -5), (0, 0, 1), (0, 1, 0), 15, 1, 1.0),
        "on-face-yn": engine.OrthoCamera((10, 20.0, -5), (0, 0, 1), (0, 1, 0), 15, 1, 1.0),
    }

    def counts(details):
        out = []
        tree, _ = engine.build_lbvh(vol, tf, cache=False)
        for n, cam in misses.items():
            for accel in (None, tree):
                img, info = engine.render(vol, tf, cam, accel, pixel_stats=True)
                if img.any() or info.samples or info.rays_hit:
                    out.append(f"{n}: a missing view took {info.samples} samples")
        for n, cam in on_face.items():
            _, info = engine.render(vol, tf, cam)
            if info.rays_hit != 15:
                out.append(f"{n}: {info.rays_hit}/15 rays on the closed face hit")
        details["miss_views"] = list(misses)
        return out

    res = check_scene(
        "rays that miss",
        _expect("no samples and a zero image for misses; face rays hit"),
        arr,
        tf,
        misses,
        expect_hit=False,
        extra=counts,
    )
    face = check_scene("rays on the outer faces", "", arr, tf, on_face)
    res.details["on_face"] = face.details
    if not face.passed:
        res.passed = False
        res.result = f"{res.result}; on-face views: {face.result}"
    return res


# ---------------------------------------------------------------------------------------------
# Placement and spacing cases
# ---------------------------------------------------------------------------------------------


@case("origin at 1e6, camera 1e6 voxels away")
def far_origin() -> StressResult:
    """Volume origin at (1e6, 1e6, 1e6) world, cameras 1e6 voxels from the volume (ortho, and
    perspective with a field of view that frames it)."""
    arr = blob_volume((24, 22, 26), seed=8, count=5, radius=3.5)
    tf = ramp_tf(30)
    origin = (1e6, 1e6, 1e6)
    centre = np.array(origin) + np.array(arr.shape[::-1]) / 2
    fwd = np.array([0.3, -0.4, 0.87])
    fwd /= np.linalg.norm(fwd)
    fovy = 2 * math.degrees(math.atan(22.0 / 1e6))
    cams = {
        "ortho-far": engine.OrthoCamera(centre - 1e6 * fwd, fwd, (0, 1, 0), 32, 32, 1.2),
        "persp-far": engine.PerspectiveCamera(centre - 1e6 * fwd, fwd, (0, 1, 0), 32, 32, fovy=fovy),
        "ortho-axis-far": engine.OrthoCamera(centre - (0, 0, 1e6), (0, 0, 1), (0, 1, 0), 32, 32, 1.0),
    }
    return check_scene(
        "origin at 1e6, camera 1e6 voxels away", _expect("large world coordinates"), arr, tf, cams, origin=origin
    )


@case("anisotropic spacing 1:100")
def anisotropic() -> StressResult:
    """Spacing (0.1, 1, 10) (ratio 1:100) and (10, 1, 0.1), rotated views framing the volume."""
    arr = blob_volume((20, 24, 28), seed=9, count=5, radius=3.0)
    tf = ramp_tf(30)
    results = []
    for spacing in ((0.1, 1.0, 10.0), (10.0, 1.0, 0.1)):
        vol = engine.Volume(arr, spacing=spacing)
        cams = {
            "ortho": engine.OrthoCamera.fit(vol, 32, 32, (25, 35, 5)),
            "persp": engine.PerspectiveCamera.fit(vol, 32, 32, (-20, 120, 40)),
            "axis-z": engine.OrthoCamera.fit(vol, 25, 25, (0, 0, 0)),
        }
        results.append(check_scene("anisotropic", "", arr, tf, cams, spacing=spacing))
    return _merge("anisotropic spacing 1:100", _expect("spacing (0.1,1,10) and (10,1,0.1)"), results)


@case("spacing 1e-3 and 1e3")
def extreme_spacing() -> StressResult:
    """Uniform spacing 1e-3 and 1e3 (with origins scaled alike): the voxel-space rays are those of
    spacing 1 up to rounding, so the images agree with spacing 1's to float32 rounding."""
    arr = blob_volume((22, 20, 24), seed=10, count=5, radius=3.0)
    tf = ramp_tf(30)
    results, images = [], {}
    for s in (1e-3, 1.0, 1e3):
        vol = engine.Volume(arr, spacing=(s, s, s), origin=(-7 * s, 3 * s, 11 * s))
        cams = {
            "ortho": engine.OrthoCamera.fit(vol, 28, 28, (15, 25, 35)),
            "persp": engine.PerspectiveCamera.fit(vol, 28, 28, (40, -30, 10)),
        }
        results.append(
            check_scene(f"spacing {s:g}", "", arr, tf, cams, spacing=(s, s, s), origin=(-7 * s, 3 * s, 11 * s))
        )
        images[s] = engine.render(vol, tf, cams["ortho"], step=0.5, ert=None)[0]
    out = _merge(
        "spacing 1e-3 and 1e3", _expect("spacing 1e-3 and 1e3; images agree with spacing 1 within 1e-4"), results
    )
    diffs = {f"{s:g}": float(np.abs(images[s] - images[1.0]).max()) for s in (1e-3, 1e3)}
    out.details["max_abs_vs_spacing_1"] = diffs
    if max(diffs.values()) > 1e-4:
        out.passed = False
        out.result += f"; differs from spacing 1 by {max(diffs.values()):.3g}"
    return out


def _merge(name, expectation, results) -> StressResult:
    failures = [f for r in results for f in r.details.get("failures", [])]
    details = {f"part{i}": r.details for i, r in enumerate(results)}
    grid = max(r.details.get("grid_max_abs", 0.0) for r in results)
    ref = max(r.details.get("reference_max_abs", 0.0) for r in results)
    if failures:
        result = f"{len(failures)} failure(s): " + "; ".join(failures[:3])
    else:
        result = f"equal to naive in {len(results)} configurations; vs float64 same grid {grid:.2g}, vs fine reference {ref:.2g}"
    return StressResult(name, expectation, result, not failures, details)


# ---------------------------------------------------------------------------------------------
# Dimensions and contents
# ---------------------------------------------------------------------------------------------


def _views(shape, size=25):
    """Three views framing a volume of ``shape``: rotated ortho, rotated perspective, ortho along x."""
    vol = engine.Volume(np.zeros(shape, np.uint8))
    return {
        "ortho": engine.OrthoCamera.fit(vol, size, size, (20, 30, 10)),
        "persp": engine.PerspectiveCamera.fit(vol, size, size, (-35, 60, 0)),
        "axis": engine.OrthoCamera.fit(vol, size, size, (0, 90, 0)),
    }


@case("dims 1x1x1")
def dims_1() -> StressResult:
    """A single voxel (one partial brick), every brick size."""
    arr = np.full((1, 1, 1), 200, np.uint8)
    return check_scene(
        "dims 1x1x1",
        _expect("one voxel, one partial brick", tr=TOL_REF_HARD),
        arr,
        ramp_tf(30),
        _views(arr.shape),
        brick_sizes=engine.BRICK_SIZES,
        tol_ref=TOL_REF_HARD,
    )


@case("dims 1x1xN")
def dims_1_1_n() -> StressResult:
    """A 1x1x37 column (nz = 37): a line of bricks, views along and across it."""
    arr = (np.abs(np.sin(np.arange(37) / 4.0)) * 230).astype(np.uint8).reshape(37, 1, 1)
    cams = _views(arr.shape)
    cams["along-z"] = engine.OrthoCamera((0.5, 0.5, -3), (0, 0, 1), (0, 1, 0), 3, 3, 0.5)
    return check_scene(
        "dims 1x1xN",
        _expect("a 1x1x37 column", tr=TOL_REF_HARD),
        arr,
        ramp_tf(30),
        cams,
        brick_sizes=(4, 8, 32),
        tol_ref=TOL_REF_HARD,
    )


@case("dims 7x9x13")
def dims_7_9_13() -> StressResult:
    """Odd dims smaller than a brick on two axes, all three dtypes."""
    results = []
    for dtype in (np.uint8, np.uint16, np.float32):
        arr = blob_volume((13, 9, 7), seed=11, count=3, radius=2.0, dtype=dtype)
        domain = (0.0, 65535.0) if dtype == np.uint16 else (0.0, 255.0)
        tf = ramp_tf(30 * (257 if dtype == np.uint16 else 1), domain=domain)
        results.append(
            check_scene(
                f"7x9x13 {np.dtype(dtype).name}",
                "",
                arr,
                tf,
                _views(arr.shape),
                brick_sizes=(4, 8),
                tol_ref=TOL_REF_HARD,
            )
        )
    return _merge("dims 7x9x13", _expect("7x9x13 in uint8, uint16, float32", tr=TOL_REF_HARD), results)


@case("dims 8k+1")
def dims_8k1() -> StressResult:
    """17x25x33 (each 8k+1): the last brick on every axis is one voxel thick; brick sizes 4..32."""
    arr = blob_volume((33, 25, 17), seed=12, count=5, radius=3.0)
    arr[-1, :, :] = 180
    arr[:, -1, :] = np.maximum(arr[:, -1, :], 150)
    return check_scene(
        "dims 8k+1",
        _expect("one-voxel bricks at the far faces"),
        arr,
        ramp_tf(30),
        _views(arr.shape),
        brick_sizes=engine.BRICK_SIZES,
    )


@case("one non-empty voxel at each corner")
def corner_voxels() -> StressResult:
    """For each of the 8 corners of a 19x21x23 volume, only that voxel is non-empty."""
    results = []
    shape = (23, 21, 19)
    for corner in range(8):
        arr = np.zeros(shape, np.uint8)
        idx = tuple(-1 if (corner >> a) & 1 else 0 for a in (2, 1, 0))  # (z, y, x): bit a is axis a
        arr[idx] = 255
        point = np.array([shape[2 - a] if (corner >> a) & 1 else 0 for a in range(3)], dtype=np.float64)
        cams = {"ortho": _views(shape, 21)["ortho"]}
        cams["at-corner"] = _diagonal_camera(
            point, np.array(shape[::-1]) / 2 - point, (0, 1, 0) if corner % 3 else (1, 0, 0), 0.25, 9
        )
        results.append(
            check_scene(
                f"corner {corner}",
                "",
                arr,
                ramp_tf(10),
                cams,
                brick_sizes=(8, 16),
                expect_hit=None,
                tol_ref=TOL_REF_HARD,
            )
        )
    out = _merge(
        "one non-empty voxel at each corner",
        _expect("eight volumes, one bright corner voxel each", tr=TOL_REF_HARD),
        results,
    )
    seen = [r.details["cameras"]["at-corner/b8"]["max_alpha"] for r in results]
    out.details["max_alpha_per_corner"] = seen
    if not all(a > 0 for a in seen):
        out.passed = False
        out.result += f"; corners not seen: {[i for i, a in enumerate(seen) if a == 0]}"
    return out


@case("all empty")
def all_empty() -> StressResult:
    """A zero volume under a threshold TF: no non-empty brick, an empty tree, zero images."""
    arr = np.zeros((19, 17, 18), np.uint16)
    tf = ramp_tf(1000, domain=(0, 65535))

    def tree_empty(details):
        vol = engine.Volume(arr)
        tree, info = engine.build_lbvh(vol, tf, cache=False)
        details["bricks_nonempty"] = info.bricks_nonempty
        return [] if info.bricks_nonempty == 0 and tree.node_count == 0 else ["empty volume gave a non-empty tree"]

    return check_scene(
        "all empty",
        _expect("no brick, empty tree, zero image"),
        arr,
        tf,
        _views(arr.shape),
        expect_hit=False,
        extra=tree_empty,
    )


@case("all full")
def all_full() -> StressResult:
    """Every brick non-empty (a TF with alpha > 0 everywhere): the naive path by default, and the
    BVH traversal forced (force_bvh) gives the same image."""
    arr = blob_volume((20, 24, 22), seed=13, count=4, radius=4.0)
    tf = engine.TransferFunction.from_points([(0, 0.2, 0.2, 0.2, 0.02), (255, 1, 1, 1, 0.3)], (0, 255), n=64)
    default = check_scene("all full", "", arr, tf, _views(arr.shape))
    forced = check_scene("all full forced", "", arr, tf, _views(arr.shape), force_bvh=True, brick_sizes=(4, 8))
    paths = {c.get("range_path") for c in forced.details["cameras"].values()}
    out = _merge(
        "all full", _expect("every brick non-empty; naive path by default, BVH when forced"), [default, forced]
    )
    out.details["forced_paths"] = sorted(p for p in paths if p)
    if paths != {"bvh"}:
        out.passed = False
        out.result += f"; forced render took paths {sorted(map(str, paths))}"
    return out


@case("TF non-zero in a single table entry")
def single_entry_tf() -> StressResult:
    """Tables of 16 entries with alpha > 0 in one entry only: the first, one inside, the last."""
    arr = blob_volume((24, 26, 22), seed=14, count=6, radius=4.0, dtype=np.float32, peak=255.0)
    results = []
    for j in (0, 7, 15):
        table = np.zeros((16, 4), np.float32)
        table[j] = (1.0, 0.6, 0.2, 0.7)
        tf = engine.TransferFunction(table, (0.0, 255.0))
        results.append(check_scene(f"entry {j}", "", arr, tf, _views(arr.shape), tol_ref=TOL_REF_HARD))
    return _merge(
        "TF non-zero in a single table entry",
        _expect("16-entry tables, alpha in entry 0, 7 or 15 only", tr=TOL_REF_HARD),
        results,
    )


@case("values exactly at the domain bounds")
def domain_bounds() -> StressResult:
    """Voxels exactly at the domain's lo and hi, and beyond them (clamped), with a TF that is
    non-zero only at its two end entries."""
    lo, hi = 10.0, 200.0
    arr = np.full((18, 20, 22), 100.0, np.float32)
    arr[2:6, 3:9, 4:12] = lo
    arr[9:15, 10:16, 12:20] = hi
    arr[0:2, :, :] = lo - 5
    arr[-2:, :, :] = hi + 40
    table = np.zeros((33, 4), np.float32)
    table[0] = (0.1, 0.9, 0.3, 0.4)
    table[-1] = (0.9, 0.2, 0.1, 0.6)
    tf = engine.TransferFunction(table, (lo, hi))
    return check_scene(
        "values exactly at the domain bounds",
        _expect("voxels at lo, hi and outside the domain", tr=TOL_REF_HARD),
        arr,
        tf,
        _views(arr.shape),
        tol_ref=TOL_REF_HARD,
    )


# ---------------------------------------------------------------------------------------------
# Precision: tiny steps and sample positions
# ---------------------------------------------------------------------------------------------


def engine_sample_offsets(k, dt):
    """The engine's s_k = float(double(k) * double(dt)) (ray.h sample_offset), in numpy."""
    return (np.asarray(k, dtype=np.int64).astype(np.float64) * np.float64(np.float32(dt))).astype(np.float32)


ANCHOR_SAMPLES = engine.vocabulary.ANCHOR_SAMPLES


def engine_sample_positions(entry, direction, k, dt):
    """The engine's sample positions (marcher.h march_range), shape (len(k), 3), as float64:
    anchor k_a = k - k mod 32, P_a = e + (k_a*dt)*d in double split into floor(P_a) and a
    float32 fraction, then fraction + float32(k - k_a)*dt*d in float32 (no FMA)."""
    e = np.asarray(entry, dtype=np.float32)
    d = np.asarray(direction, dtype=np.float32)
    k = np.asarray(k, dtype=np.int64)
    dt32 = np.float32(dt)
    ka = k & ~np.int64(ANCHOR_SAMPLES - 1)
    p_a = (
        e.astype(np.float64)[None, :]
        + (ka.astype(np.float64) * np.float64(dt32))[:, None] * d.astype(np.float64)[None, :]
    )
    base = np.floor(p_a)
    frac = (p_a - base).astype(np.float32)
    ds = (k - ka).astype(np.float32) * dt32
    rel = frac + ds[:, None] * d[None, :]
    return base + rel.astype(np.float64)


def engine_sample_count(length, dt):
    """The engine's K = number of k >= 0 with s_k < L (ray.h sample_count), for float32 L."""
    L = np.float32(length)
    if not L > 0:
        return 0
    dt32 = np.float32(dt)
    k = int(math.ceil(float(L) / float(dt32)))
    while k > 0 and engine_sample_offsets(k - 1, dt32) >= L:
        k -= 1
    while engine_sample_offsets(k, dt32) < L:
        k += 1
    return k


def float32_segments(origins, dirs, dims, spacing=(1, 1, 1), origin=(0, 0, 0)):
    """Voxel-space segments rounded to float32 as the engine stores them: entry, dir, length,
    and the exact float64 entry and direction they come from."""
    e64, d64, L64 = voxel_segments(origins, dirs, dims, spacing, origin)
    d64 = np.where(np.abs(d64) < 1e-20, 0.0, d64)
    e32 = np.clip(e64.astype(np.float32), np.float32(0), np.asarray(dims, dtype=np.float32))
    return e32, d64.astype(np.float32), L64.astype(np.float32), e64, d64


def position_errors(e32, d32, e64, d64, dt, k):
    """Max abs error (voxels) of the engine's float32 positions at samples k against exact
    positions: (vs e32 + k*dt32*d32 in exact arithmetic, vs e64 + k*dt*d64 of the float64 ray)."""
    p = engine_sample_positions(e32, d32, k, dt).astype(np.float64)
    kk = np.asarray(k, dtype=np.float64)[:, None]
    exact_inputs = e32.astype(np.float64) + kk * np.float64(np.float32(dt)) * d32.astype(np.float64)
    exact_ray = np.asarray(e64, dtype=np.float64) + kk * float(dt) * np.asarray(d64, dtype=np.float64)
    return float(np.abs(p - exact_inputs).max()), float(np.abs(p - exact_ray).max())


def sample_position_study(n, dt, rays=64, max_samples=10**6, seed=0):
    """Worst position error over ``rays`` random rays entering an n^3 volume through a face, over
    their samples k < min(K, max_samples): dict with both errors (see position_errors) and K."""
    rng = np.random.default_rng(seed)
    worst_in, worst_ray, kmax = 0.0, 0.0, 0
    dims = (n, n, n)
    for _ in range(rays):
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        target = rng.uniform(0.25 * n, 0.75 * n, 3)
        o = target - d * (3.0 * n)
        e32, d32, L32, e64, d64 = float32_segments(o[None], d[None], dims)
        K = min(engine_sample_count(L32[0], dt), max_samples)
        if K == 0:
            continue
        k = np.arange(K, dtype=np.int64)
        a, b = position_errors(e32[0], d32[0], e64[0], d64[0], dt, k)
        worst_in, worst_ray, kmax = max(worst_in, a), max(worst_ray, b), max(kmax, K)
    return {
        "n": n,
        "dt": dt,
        "rays": rays,
        "max_k": kmax,
        "err_vs_float32_inputs": worst_in,
        "err_vs_float64_ray": worst_ray,
    }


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


@case("step 1e-3 voxel (2e6 samples)")
def tiny_step_fast() -> StressResult:
    """Step 1e-3 along a 1x1x2000 column: 2e6 samples on one ray (fast variant)."""
    return _tiny_step_case("step 1e-3 voxel (2e6 samples)", 2000)


@case("step 1e-3 voxel (past 2^24 samples)", slow=True)
def tiny_step_slow() -> StressResult:
    """Step 1e-3 along a 1x1x17000 column: 1.7e7 > 2^24 samples on one ray."""
    return _tiny_step_case("step 1e-3 voxel (past 2^24 samples)", 17000)


# ---------------------------------------------------------------------------------------------
# Errors and memory
# ---------------------------------------------------------------------------------------------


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


_MEMORY_SCRIPT = textwrap.dedent("""
    import json, sys
    import numpy as np
    import engine
    from engine.scenes import blob_volume, ramp_tf
    from harness.stress_suite import peak_rss_bytes, current_rss_bytes
    size = int(sys.argv[1])
    arr = blob_volume((32, 32, 32), seed=16, count=5, radius=4.0)
    tf = ramp_tf(30)
    vol = engine.Volume(arr)
    tree, _ = engine.build_lbvh(vol, tf, cache=False)
    cam = engine.OrthoCamera.fit(vol, size, size, (20, 30, 0))
    warm = engine.render(vol, tf, engine.OrthoCamera.fit(vol, 8, 8, (20, 30, 0)))
    before_peak, before_rss = peak_rss_bytes(), current_rss_bytes()
    naive, ni = engine.render(vol, tf, cam, ert=None)
    after_naive = peak_rss_bytes()
    rows = np.arange(0, size, max(1, size // 64))
    pick = (rows[:, None] * size + rows[None, :]).ravel()
    naive_pick = naive.reshape(-1, 4)[pick].copy()
    naive_hit = float(naive[..., 3].max())
    del naive
    bvh, bi = engine.render(vol, tf, cam, tree, ert=None)
    equal = bool(np.array_equal(bvh.reshape(-1, 4)[pick], naive_pick))
    after = peak_rss_bytes()
    np.save(sys.argv[2], naive_pick)
    print(json.dumps({"size": size, "before_peak": before_peak, "before_rss": before_rss, "after_naive": after_naive,
                      "after": after, "naive_ms": ni.ms, "bvh_ms": bi.ms, "equal_on_subset": equal,
                      "max_alpha": naive_hit, "pick": pick.tolist()}))
""")


def peak_rss_bytes() -> int:
    """Peak resident set size of this process (VmHWM of /proc/self/status), in bytes."""
    return _proc_status("VmHWM")


def current_rss_bytes() -> int:
    """Current resident set size of this process (VmRSS), in bytes."""
    return _proc_status("VmRSS")


def _proc_status(key):
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith(key + ":"):
                return int(line.split()[1]) * 1024
    raise RuntimeError(f"{key} not in /proc/self/status")


BYTES_PER_PIXEL_BOUND = 96  # engine image + per-pixel counters + the returned copy, with slack


def _large_image_case(name, size) -> StressResult:
    import tempfile

    env = dict(os.environ)
    root = str(Path(__file__).resolve().parent.parent)
    env["PYTHONPATH"] = root + os.pathsep + env.get("PYTHONPATH", "")
    with tempfile.TemporaryDirectory() as tmp:
        out_path = os.path.join(tmp, "pick.npy")
        proc = subprocess.run(
            [sys.executable, "-c", _MEMORY_SCRIPT, str(size), out_path],
            capture_output=True,
            text=True,
            env=env,
            timeout=1800,
        )
        if proc.returncode != 0:
            return StressResult(name, "memory bounded", f"subprocess failed: {proc.stderr.strip()[-400:]}", False, {})
        info = json.loads(proc.stdout.strip().splitlines()[-1])
        naive_pick = np.load(out_path)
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


@case("1024x1024 image (memory)")
def image_1024() -> StressResult:
    """A 1024x1024 render in a fresh process: peak RSS growth per pixel (fast variant)."""
    return _large_image_case("1024x1024 image (memory)", 1024)


@case("4096x4096 image (memory)", slow=True)
def image_4096() -> StressResult:
    """A 4096x4096 render in a fresh process: peak RSS growth per pixel."""
    return _large_image_case("4096x4096 image (memory)", 4096)


def main(argv=None) -> int:
    """``python -m harness.stress_suite``: runs the suite, prints the table, writes JSON/Markdown."""
    import argparse

    parser = argparse.ArgumentParser(prog="python -m harness.stress_suite", description=main.__doc__)
    parser.add_argument("--slow", action="store_true", help="also run the slow cases")
    parser.add_argument("--case", action="append", help="run only this case (repeatable)")
    parser.add_argument("--json", type=Path, help="write the table and details here")
    parser.add_argument("--md", type=Path, help="write the Markdown table here")
    args = parser.parse_args(argv)
    results = run_suite(include_slow=args.slow, names=args.case)
    if args.json:
        write_stability_table(results, args.json, args.md)
    elif args.md:
        args.md.parent.mkdir(parents=True, exist_ok=True)
        args.md.write_text(stability_markdown(results))
    print(stability_markdown(results))
    return 0 if all(r.passed for r in results) else 1


if __name__ == "__main__":
    sys.exit(main())
