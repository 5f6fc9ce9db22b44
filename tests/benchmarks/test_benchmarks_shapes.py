"""The exact-box leaf floor of the shapes benchmark (benchmarks.shapes): hand-made rays with
known runs, and the bound it claims, held against the leaves that real trees enter."""

import numpy as np
import pytest

import engine
from benchmarks.shapes import exact_leaf_floor
from engine.scenes import blobs, threshold_tf


def _rays(entries, dirs, samples):
    """A ray_setup-like dict of rays given as lists."""
    return {
        "entry": np.array(entries, dtype=np.float32),
        "dir": np.array(dirs, dtype=np.float32),
        "samples": np.array(samples, dtype=np.int64),
    }


def test_floor_counts_runs_of_non_empty_bricks_along_each_ray():
    mask = np.zeros((4, 4, 4), dtype=bool)  # (z, y, x), bricks of 4 voxels
    mask[0, 1, 1] = mask[2, 1, 1] = mask[3, 1, 1] = True
    rays = _rays(
        [[6.2, 6.2, 0.1], [0.1, 6.2, 2.2], [10.2, 10.2, 0.1]],
        [[0, 0, 1], [1, 0, 0], [0, 0, 1]],
        [31, 31, 31],
    )
    all_taken = np.array([31, 31, 31])
    # z ray through column (1, 1): bricks z=0 and z=2..3 are two runs; x ray through row
    # (y=1, z=0): one brick; the third ray meets only empty bricks
    assert exact_leaf_floor(mask, 4, rays, all_taken, 0.5) == 3
    # stopped by early termination at z = 5.1 the z ray has seen only its first run
    assert exact_leaf_floor(mask, 4, rays, np.array([11, 31, 31]), 0.5) == 2
    assert exact_leaf_floor(mask, 4, rays, np.zeros(3, dtype=np.int64), 0.5) == 0


def test_floor_of_no_rays_and_of_an_empty_mask_is_zero():
    empty = _rays(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0))
    assert exact_leaf_floor(np.ones((2, 2, 2), bool), 4, empty, np.zeros(0, np.int64), 0.5) == 0
    rays = _rays([[1.0, 1.0, 0.0]], [[0, 0, 1]], [15])
    assert exact_leaf_floor(np.zeros((2, 2, 2), bool), 4, rays, np.array([15]), 0.5) == 0


@pytest.mark.parametrize("rot", [(20.0, 30.0, 0.0), (63.0, 17.0, 41.0)])
def test_no_tree_enters_fewer_leaves_than_the_floor(rot):
    vol = engine.Volume(blobs(shape=(61, 47, 53), count=9, seed=5), brick_size=4)
    tf = threshold_tf(60)
    cam = engine.OrthoCamera.fit(vol, 37, 41, rot)
    _, naive = engine.render(vol, tf, cam, None, path="naive", pixel_stats=True)
    mask = vol.classify(tf, "range").mask()
    floor = exact_leaf_floor(mask, vol.brick_size, engine.ray_setup(vol, cam), naive.pixel_stats["samples"], 0.5)
    assert floor > 0
    for leaves in ("brick", "merged"):
        tree, _ = engine.build_lbvh(vol, tf, leaves=leaves)
        _, info = engine.render(vol, tf, cam, tree, path="bvh")
        assert info.leaves >= floor, leaves
