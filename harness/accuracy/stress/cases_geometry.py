"""Stress cases of ray geometry, placement and spacing: axis-aligned rays with signed zeros, brick face planes,
edges and corners, grazing rays, cameras inside the volume, misses, far origins and extreme spacing."""

from __future__ import annotations

import math

import numpy as np

import engine
from engine.scenes import blob_volume, face_plane_camera, ramp_tf
from harness.accuracy.stress.check import (
    check_scene,
    diagonal_camera,
    expect,
    merge_results,
)
from harness.accuracy.stress.registry import StressResult, case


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
        expect("rays exactly along an axis with both signs of zero"),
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
        expect("rays in brick face planes and along brick edges"),
        arr,
        tf,
        cams,
        brick_sizes=engine.BRICK_SIZES,
        erts=(None, 0.99),
    )


@case("rays through brick edges and corners")
def brick_edges_corners() -> StressResult:
    """Diagonal rays through the brick corners (8k, 8k, 8k), rays in the plane z = 8 through
    brick edges, and perspective eyes placed exactly on a brick corner, edge and face."""
    arr = blob_volume((32, 32, 32), seed=3, count=8, radius=3.0)
    tf = ramp_tf(25)
    cams = {
        "diag-corners": diagonal_camera((16, 16, 16), (1, 1, 1), (0, 0, 1), 8 / math.sqrt(2) / 4, 33),
        "diag-corners-neg": diagonal_camera((16, 16, 16), (-1, -1, -1), (0, 1, 0), 8 / math.sqrt(2) / 2, 17),
        "edges-z8": diagonal_camera((16, 16, 8), (1, 1, 0), (0, 0, 1), 8 / math.sqrt(2) / 4, 33),
        "eye-on-corner": engine.PerspectiveCamera((8, 8, 8), (1, 1.3, 0.7), (0, 0, 1), 31, 31, fovy=120),
        "eye-on-edge": engine.PerspectiveCamera((16, 8, 11.5), (-0.3, 1, 0.2), (0, 0, 1), 31, 31, fovy=100),
        "eye-on-face": engine.PerspectiveCamera((16, 13.25, 17.5), (1, 0, 0), (0, 0, 1), 31, 31, fovy=90),
    }
    return check_scene(
        "rays through brick edges and corners",
        expect("rays through brick corners and along edges"),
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
    return check_scene("grazing rays", expect("rays within 1e-25..1e-2 of face planes"), arr, tf, cams)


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
        expect("eye inside an empty brick; ortho plane inside"),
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
        "camera inside a non-empty brick", expect("eye inside a non-empty brick"), arr, tf, cams, extra=check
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
        expect("no samples and a zero image for misses; face rays hit"),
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
        "origin at 1e6, camera 1e6 voxels away", expect("large world coordinates"), arr, tf, cams, origin=origin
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
    return merge_results("anisotropic spacing 1:100", expect("spacing (0.1,1,10) and (10,1,0.1)"), results)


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
    out = merge_results(
        "spacing 1e-3 and 1e3", expect("spacing 1e-3 and 1e3; images agree with spacing 1 within 1e-4"), results
    )
    diffs = {f"{s:g}": float(np.abs(images[s] - images[1.0]).max()) for s in (1e-3, 1e3)}
    out.details["max_abs_vs_spacing_1"] = diffs
    if max(diffs.values()) > 1e-4:
        out.passed = False
        out.result += f"; differs from spacing 1 by {max(diffs.values()):.3g}"
    return out
