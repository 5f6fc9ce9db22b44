"""The CPU backend's cell map for naive marching (engine/include/bvh/render/cell_occupancy.h): a sample of a
cell whose largest corner the table certainly clears is counted and not interpolated.

cell_occupancy_check.cpp checks the map's bits against brute force and that every sample a clear
cell can give is cleared by the table (and that a limit two values too high is caught). The render
tests compare naive marching and tree traversal with and without the map (`cell_map=False`) on
uint8 volumes built around the threshold (values just below, at and above it, single bright voxels
on brick corners), at images large enough for the map to be made (at least 8 sample positions per
filled cell), steps from a quarter voxel to more than a brick, early termination on and off."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import engine
from engine.scenes import threshold_tf
from tests.helpers.host_check import check_counts
from tests.helpers.images import assert_images_equal

SOURCE = Path(__file__).with_name("cell_occupancy_check.cpp")


def test_cell_map_bits_and_exactness(tmp_path):
    checks, caught = check_counts(SOURCE, tmp_path, 2)
    assert checks > 1_000_000 and caught > 0


def around_threshold(shape, threshold, seed):
    """uint8 volume: a low background, patches at threshold - 1, threshold and threshold + 1, and
    single bright voxels on brick corners (brick edge 4)."""
    rng = np.random.default_rng(seed)
    arr = rng.integers(0, max(int(threshold) - 8, 1), shape).astype(np.uint8)
    z, y, x = np.indices(shape)
    t = int(round(threshold))
    for offset, (cz, cy, cx) in zip((-1, 0, 1), ((3, 4, 5), (8, 11, 6), (13, 5, 14))):
        near = (z - cz) ** 2 + (y - cy) ** 2 + (x - cx) ** 2 <= 6
        arr[near] = np.uint8(min(max(t + offset, 0), 255))
    for cz, cy, cx in ((3, 4, 7), (8, 7, 3), (shape[0] - 1, 0, shape[2] - 1)):
        arr[min(cz, shape[0] - 1), min(cy, shape[1] - 1), min(cx, shape[2] - 1)] = 255
    return arr


@pytest.mark.parametrize("threshold", [40.0, 59.5, 60.0, 119.99])
@pytest.mark.parametrize("seed", [0, 1])
def test_naive_with_cell_map_equals_tree_paths(threshold, seed):
    volume = engine.Volume(around_threshold((17, 19, 21), threshold, seed), brick_size=4, backend="cpu")
    tf = threshold_tf(threshold)
    tree, _ = engine.build_lbvh(volume, tf)
    sparse, _ = engine.build_lbvh(volume, tf, leaves="merged", min_fill=0.05)
    views = {
        "ortho": engine.OrthoCamera.fit(volume, 96, 80, (30, 40, 10)),
        "persp": engine.PerspectiveCamera.fit(volume, 88, 96, (-25, 130, 70)),
        "axis": engine.OrthoCamera.fit(volume, 96, 96, (0, 0, 0)),
    }
    for view, cam in views.items():
        for step, ert in ((0.5, 0.95), (0.25, None), (1.7, None), (10.0, 0.95)):
            ref, ri = engine.render(volume, tf, cam, step=step, ert=ert, path="naive", cell_map=False)
            naive, ni = engine.render(volume, tf, cam, step=step, ert=ert, path="naive")
            assert_images_equal(naive, ref, f"cellmap-{threshold}-{seed}-{view}-{step}-naive")
            assert ni.samples == ri.samples and ni.cell_map and not ri.cell_map
            for name, accel in (("exact", tree), ("sparse-leaves", sparse)):
                for use in (True, False):
                    img, bi = engine.render(volume, tf, cam, accel=accel, step=step, ert=ert, path="bvh", cell_map=use)
                    assert bi.cell_map == use
                    assert_images_equal(img, ref, f"cellmap-{threshold}-{seed}-{view}-{step}-{name}-{use}")


def test_cell_map_argument_is_checked():
    volume = engine.Volume(np.zeros((4, 4, 4), np.uint8), backend="cpu")
    cam = engine.OrthoCamera.fit(volume, 8, 8)
    with pytest.raises(TypeError, match="cell_map"):
        engine.render(volume, threshold_tf(60), cam, cell_map="yes")


def test_cell_map_is_left_out_where_it_cannot_pay():
    """No map for a table without clear values, nor for an image with few sample positions per voxel."""
    volume = engine.Volume(around_threshold((17, 19, 21), 60.0, 0), brick_size=4, backend="cpu")
    big = engine.OrthoCamera.fit(volume, 96, 96)
    _, info = engine.render(volume, engine.scenes.dense_tf(), big, path="naive")
    assert not info.cell_map
    _, info = engine.render(volume, threshold_tf(60.0), engine.OrthoCamera.fit(volume, 4, 4), path="naive")
    assert not info.cell_map
    _, info = engine.render(volume, threshold_tf(60.0), big, path="naive")
    assert info.cell_map


def test_maps_are_kept_for_one_transfer_function_and_step():
    """The naive brick occupancy and the cell map are kept for the last TF and step
    (state/render_maps.h): a render that changes the table, its domain, the step or the classification
    gets maps of its own (its image and counters equal a fresh volume's), one that changes none of
    them reuses the kept ones (no fill time), and clear_cache drops them."""
    arr = around_threshold((17, 19, 21), 60.0, 0)
    kept = engine.Volume(arr, brick_size=4, backend="cpu")
    cam = engine.OrthoCamera.fit(kept, 96, 80, (30, 40, 10))
    low, high = threshold_tf(40.0), threshold_tf(119.99)
    narrow = engine.TransferFunction(high.table, (0.0, 100.0))  # the same table over another domain
    sequence = [
        (low, 0.5, "point"),
        (low, 0.5, "point"),
        (high, 0.5, "point"),
        (narrow, 0.5, "point"),
        (low, 0.5, "point"),
        (low, 0.25, "point"),
        (low, 0.25, "preintegrated"),
        (low, 0.25, "point"),
    ]
    last = None
    for n, (tf, step, classification) in enumerate(sequence):
        fresh = engine.Volume(arr, brick_size=4, backend="cpu")
        for path in ("naive", "bvh"):
            tree = engine.build_lbvh(kept, tf)[0] if path == "bvh" else None
            fresh_tree = engine.build_lbvh(fresh, tf)[0] if path == "bvh" else None
            args = dict(step=step, path=path, classification=classification)
            img, info = engine.render(kept, tf, cam, accel=tree, **args)
            ref, ref_info = engine.render(fresh, tf, cam, accel=fresh_tree, **args)
            assert_images_equal(img, ref, f"kept-maps-{n}-{path}")
            assert (info.samples, info.skips, info.cell_map) == (ref_info.samples, ref_info.skips, True)
            assert (ref_info.cell_map_ms > 0.0) == (path == "naive")  # the fresh volume's first render fills
            key = (tf, step, classification)
            assert (info.cell_map_ms == 0.0) == (key == last), (n, path)
            last = key
    kept.clear_cache()
    _, info = engine.render(kept, low, cam, step=0.25, path="naive")
    assert info.cell_map_ms > 0.0
