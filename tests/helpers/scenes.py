"""The engine tests' shared scenes: named volumes with their transfer functions and spacing, the camera set
whose rays run inside voxel and brick face planes, degenerate volumes, brute-force brick value ranges, and
the paper's one-brick-per-leaf LBVH. The volumes and tables themselves come from engine.scenes."""

from __future__ import annotations

import numpy as np

import engine
from engine import scenes
from engine.scenes import band_tf, blob_volume, blobs, noise_cubes, ramp_tf, shell, threshold_tf

VOLUMES = {
    "blobs-u8": (lambda: blobs((45, 39, 50)), threshold_tf(), (1.0, 1.0, 1.0)),
    "shell-u16": (lambda: shell((40, 37, 42)), band_tf(150 * 257, 30 * 257, (0, 65535)), (1.0, 1.0, 1.0)),
    "cubes-f32": (lambda: noise_cubes((33, 24, 17)), threshold_tf(100), (1.0, 1.0, 1.0)),
    "blobs-aniso": (lambda: blobs((30, 41, 35), seed=5), threshold_tf(40), (0.7, 1.3, 2.0)),
}

# Tree shapes of build_lbvh: (leaves, width, min_fill) -> the path name the forced render reports.
SHAPES = {
    "binary": (dict(leaves="brick"), "bvh"),
    "merged": (dict(leaves="merged"), "bvh"),
    "wide4": (dict(leaves="brick", width=4), "bvh-wide4"),
    "wide8": (dict(leaves="brick", width=8), "bvh-wide8"),
    "merged-wide4": (dict(leaves="merged", width=4), "bvh-wide4"),
    "merged-wide8": (dict(leaves="merged", width=8), "bvh-wide8"),
    "merged0.3-wide8": (dict(leaves="merged", width=8, min_fill=0.3), "bvh-wide8"),
    "merged0.5": (dict(leaves="merged", min_fill=0.5), "bvh"),
    "cost": (dict(leaves="cost"), "bvh"),
    "cost-wide4": (dict(leaves="cost", width=4), "bvh-wide4"),
}

# Cost-leaf weights that the cross-backend and order tests give every backend: the backends' own weights differ by
# design (a CPU fit, a CUDA fit; engine.default_cost_weights) and may merge a small scene into one leaf. All three
# terms non-zero; on every volume above and the shape tests' sparse scene they give a tree of several leaves
# (blobs-u8 19 nodes, shell-u16 5, cubes-f32 3, blobs-aniso 11; 2026-12-20).
TEST_COST_WEIGHTS = engine.CostWeights(leaf=0.5, node=1.0, skip=3.0)


def with_test_cost_weights(opts: dict) -> dict:
    """Shape options `opts` with TEST_COST_WEIGHTS where they ask for cost leaves."""
    return {**opts, "cost_weights": TEST_COST_WEIGHTS} if opts.get("leaves") == "cost" else dict(opts)


def face_plane_camera(volume, axis, sign, pixel=1.0):
    """engine.scenes.face_plane_camera of `volume` with two pixels of margin: with pixel 1 every ray runs
    inside voxel and brick face planes, some on the volume's faces."""
    return scenes.face_plane_camera(volume.dims, axis, sign, pixel, volume.origin, volume.spacing, margin=2)


def cameras(volume):
    """Six views of `volume`: three whose rays run in face planes (z+, x-, y at half-voxel pixels), rotated
    orthographic and perspective views and a perspective view along an axis."""
    cams = {
        "z+": face_plane_camera(volume, 2, 1.0),
        "x-": face_plane_camera(volume, 0, -1.0),
        "y+half": face_plane_camera(volume, 1, 1.0, pixel=0.5),
        "ortho-rot": engine.OrthoCamera.fit(volume, 64, 48, (30, 40, 10)),
        "persp-rot": engine.PerspectiveCamera.fit(volume, 56, 64, (-25, 130, 70)),
        "persp-axis": engine.PerspectiveCamera.fit(volume, 48, 48, (0, 90, 0)),
    }
    return cams


def degenerate_volume(shape, kind, seed=7):
    """uint8 volume of `shape` (nz, ny, nx): 'empty' (no brick non-empty), 'dense' (all), or
    'sparse' (a few hard-edged specks on and off brick borders)."""
    rng = np.random.default_rng(seed)
    data = rng.integers(0, 20, shape).astype(np.uint8)
    if kind == "sparse":
        for _ in range(4):
            z, y, x = (int(rng.integers(0, s)) for s in shape)
            data[z : z + 3, y : y + 2, x : x + 4] = 230
    return data


def reference_ranges(arr, b):
    """(bnz, bny, bnx, 2) min/max over brick + apron, by brute force."""
    nz, ny, nx = arr.shape
    bz, by, bx = (-(-nz // b), -(-ny // b), -(-nx // b))
    out = np.zeros((bz, by, bx, 2), np.float32)
    for k in range(bz):
        for j in range(by):
            for i in range(bx):
                blk = arr[
                    max(k * b - 1, 0) : min(k * b + b + 1, nz),
                    max(j * b - 1, 0) : min(j * b + b + 1, ny),
                    max(i * b - 1, 0) : min(i * b + b + 1, nx),
                ]
                out[k, j, i] = blk.min(), blk.max()
    return out


def build_brick_lbvh(volume, tf, **kw):
    """engine.build_lbvh with the paper's one brick per leaf, for tests of the Karras tree itself
    (build_lbvh's default shape merges exact boxes)."""
    kw.setdefault("leaves", "brick")
    return engine.build_lbvh(volume, tf, **kw)


# Small blob volumes of each voxel type under a ramp TF: (volume factory, TF), for the float64 comparisons.
VOXEL_TYPE_SCENES = {
    "u8": (lambda: blob_volume((21, 18, 24), seed=1, count=5), ramp_tf(30)),
    "u16": (lambda: blob_volume((17, 22, 19), seed=2, count=4, dtype=np.uint16), ramp_tf(30 * 257, (0, 65535))),
    "f32": (lambda: blob_volume((19, 16, 20), seed=3, count=4, dtype=np.float32), ramp_tf(20)),
}
