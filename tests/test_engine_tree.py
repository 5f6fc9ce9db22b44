"""Common Tree: validate() on built trees, import of host arrays, rejection of malformed trees."""
import numpy as np
import pytest

import engine
from volumes import blobs, threshold_tf


@pytest.fixture
def built():
    v = engine.Volume(blobs((40, 33, 29)))
    tree, _ = engine.build_lbvh(v, threshold_tf())
    return v, tree


def test_validate_stats(built):
    v, tree = built
    s = tree.validate()
    n = tree.bricks.count
    assert n > 2
    assert s.nodes == 2 * n - 1 and s.leaves == n and s.internal == n - 1 and s.bricks == n
    assert sum(s.depth_histogram) == n and len(s.depth_histogram) == s.max_depth + 1
    assert s.separable and s.overlapping_siblings == 0
    assert s.sah_cost > 1.0
    world = tree.arrays["world"]
    assert np.allclose(world[:, :3], tree.arrays["lo"] * np.array(v.spacing) + np.array(v.origin))


def _copy(tree):
    return {k: np.array(tree.arrays[k]) for k in ("lo", "hi", "left", "right", "prims")}


def test_from_arrays_round_trip(built):
    v, tree = built
    a = _copy(tree)
    imported = engine.Tree.from_arrays(**a, bricks=tree.bricks)
    assert imported.validate().nodes == tree.validate().nodes
    cam = engine.OrthoCamera.fit(v, 40, 30, (10, 20, 30))
    tf = threshold_tf()
    img1, _ = engine.render(v, tf, cam, tree)
    img2, _ = engine.render(v, tf, cam, imported)
    assert np.array_equal(img1, img2)


def _internal(a):
    return int(np.nonzero(a["right"] >= 0)[0][0])


def test_child_out_of_range(built):
    a = _copy(built[1])
    a["left"][_internal(a)] = len(a["left"]) + 5
    with pytest.raises(ValueError, match="out of range"):
        engine.Tree.from_arrays(**a, bricks=built[1].bricks)


def test_box_not_containing_child(built):
    a = _copy(built[1])
    child = a["left"][0]
    a["hi"][child] = a["hi"][0] + 1
    with pytest.raises(ValueError, match="does not contain"):
        engine.Tree.from_arrays(**a, bricks=built[1].bricks)


def test_brick_missing_and_listed_twice(built):
    a = _copy(built[1])
    a["prims"][1] = a["prims"][0]
    with pytest.raises(ValueError, match="missing|more than once"):
        engine.Tree.from_arrays(**a, bricks=built[1].bricks)


def test_cycle(built):
    a = _copy(built[1])
    i = _internal(a)
    j = int(np.nonzero((a["right"] >= 0) & (np.arange(len(a["right"])) != i) & (np.arange(len(a["right"])) > 0))[0][0])
    a["left"][j] = j
    with pytest.raises(ValueError, match="reached more than once|cycle|not reachable"):
        engine.Tree.from_arrays(**a, bricks=built[1].bricks)


def test_leaf_box_must_contain_brick(built):
    a = _copy(built[1])
    leaf = int(np.nonzero(a["right"] < 0)[0][0])
    a["hi"][leaf] -= 1
    with pytest.raises(ValueError, match="does not contain"):
        engine.Tree.from_arrays(**a, bricks=built[1].bricks)


def test_empty_tree_rules():
    bricks = engine.BrickSet(np.zeros(0, np.int32), (2, 2, 2), 8, (16, 16, 16))
    t = engine.Tree.from_arrays(np.zeros((0, 3)), np.zeros((0, 3)), [], [], [], bricks=bricks)
    assert t.validate().nodes == 0
    full = engine.BrickSet(np.arange(2, dtype=np.int32), (2, 1, 1), 8, (16, 8, 8))
    with pytest.raises(ValueError, match="empty tree"):
        engine.Tree.from_arrays(np.zeros((0, 3)), np.zeros((0, 3)), [], [], [], bricks=full)


def test_multi_brick_leaf_and_overlap_flag():
    bricks = engine.BrickSet(np.array([0, 1, 2], np.int32), (3, 1, 1), 8, (24, 8, 8))
    lo = [[0, 0, 0], [0, 0, 0], [8, 0, 0]]
    hi = [[24, 8, 8], [16, 8, 8], [24, 8, 8]]
    t = engine.Tree.from_arrays(lo, hi, [1, 0, 2], [2, -2, -1], [0, 1, 2], bricks=bricks)
    s = t.validate()
    assert s.leaves == 2 and not s.separable and s.overlapping_siblings == 1
    v = engine.Volume(np.zeros((8, 8, 24), np.uint8))
    with pytest.raises(ValueError, match="overlap"):
        engine.render(v, threshold_tf(), engine.OrthoCamera.fit(v, 8, 8), t)
