"""Stress cases of volume dimensions and contents: degenerate and odd dimensions, corner voxels, all empty, all
full, one-entry transfer functions and values at the domain bounds."""

from __future__ import annotations


import numpy as np

import engine
from engine.scenes import blob_volume, ramp_tf
from harness.accuracy.stress.check import (
    TOL_REF_HARD,
    check_scene,
    diagonal_camera,
    expect,
    framing_views,
    merge_results,
)
from harness.accuracy.stress.registry import StressResult, case


@case("dims 1x1x1")
def dims_1() -> StressResult:
    """A single voxel (one partial brick), every brick size."""
    arr = np.full((1, 1, 1), 200, np.uint8)
    return check_scene(
        "dims 1x1x1",
        expect("one voxel, one partial brick", tr=TOL_REF_HARD),
        arr,
        ramp_tf(30),
        framing_views(arr.shape),
        brick_sizes=engine.BRICK_SIZES,
        tol_ref=TOL_REF_HARD,
    )


@case("dims 1x1xN")
def dims_1_1_n() -> StressResult:
    """A 1x1x37 column (nz = 37): a line of bricks, views along and across it."""
    arr = (np.abs(np.sin(np.arange(37) / 4.0)) * 230).astype(np.uint8).reshape(37, 1, 1)
    cams = framing_views(arr.shape)
    cams["along-z"] = engine.OrthoCamera((0.5, 0.5, -3), (0, 0, 1), (0, 1, 0), 3, 3, 0.5)
    return check_scene(
        "dims 1x1xN",
        expect("a 1x1x37 column", tr=TOL_REF_HARD),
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
                framing_views(arr.shape),
                brick_sizes=(4, 8),
                tol_ref=TOL_REF_HARD,
            )
        )
    return merge_results("dims 7x9x13", expect("7x9x13 in uint8, uint16, float32", tr=TOL_REF_HARD), results)


@case("dims 8k+1")
def dims_8k1() -> StressResult:
    """17x25x33 (each 8k+1): the last brick on every axis is one voxel thick; brick sizes 4..32."""
    arr = blob_volume((33, 25, 17), seed=12, count=5, radius=3.0)
    arr[-1, :, :] = 180
    arr[:, -1, :] = np.maximum(arr[:, -1, :], 150)
    return check_scene(
        "dims 8k+1",
        expect("one-voxel bricks at the far faces"),
        arr,
        ramp_tf(30),
        framing_views(arr.shape),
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
        cams = {"ortho": framing_views(shape, 21)["ortho"]}
        cams["at-corner"] = diagonal_camera(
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
    out = merge_results(
        "one non-empty voxel at each corner",
        expect("eight volumes, one bright corner voxel each", tr=TOL_REF_HARD),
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
        expect("no brick, empty tree, zero image"),
        arr,
        tf,
        framing_views(arr.shape),
        expect_hit=False,
        extra=tree_empty,
    )


@case("all full")
def all_full() -> StressResult:
    """Every brick non-empty (a TF with alpha > 0 everywhere): the naive path by default, and the
    BVH traversal forced (force_bvh) gives the same image."""
    arr = blob_volume((20, 24, 22), seed=13, count=4, radius=4.0)
    tf = engine.TransferFunction.from_points([(0, 0.2, 0.2, 0.2, 0.02), (255, 1, 1, 1, 0.3)], (0, 255), n=64)
    default = check_scene("all full", "", arr, tf, framing_views(arr.shape))
    forced = check_scene("all full forced", "", arr, tf, framing_views(arr.shape), force_bvh=True, brick_sizes=(4, 8))
    paths = {c.get("range_path") for c in forced.details["cameras"].values()}
    out = merge_results(
        "all full", expect("every brick non-empty; naive path by default, BVH when forced"), [default, forced]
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
        results.append(check_scene(f"entry {j}", "", arr, tf, framing_views(arr.shape), tol_ref=TOL_REF_HARD))
    return merge_results(
        "TF non-zero in a single table entry",
        expect("16-entry tables, alpha in entry 0, 7 or 15 only", tr=TOL_REF_HARD),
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
        expect("voxels at lo, hi and outside the domain", tr=TOL_REF_HARD),
        arr,
        tf,
        framing_views(arr.shape),
        tol_ref=TOL_REF_HARD,
    )
