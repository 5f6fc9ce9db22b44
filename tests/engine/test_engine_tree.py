"""Common Tree: validate() on built trees, import of host arrays, rejection of malformed trees."""

import numpy as np
import pytest

import engine
from engine.scenes import blobs, threshold_tf
from tests.helpers.images import assert_images_equal
from tests.helpers.scenes import build_brick_lbvh, face_plane_camera


@pytest.fixture
def built():
    v = engine.Volume(blobs((40, 33, 29)))
    tree, _ = build_brick_lbvh(v, threshold_tf())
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


def test_node_depths_and_overlap_join_the_stats(built):
    _, tree = built
    s = tree.stats
    a = tree.arrays
    inner = np.flatnonzero(a["right"] >= 0)
    depth = s.node_depths
    assert depth.shape == (tree.node_count,) and depth[0] == 0 and not depth.flags.writeable
    assert np.all(depth[a["left"][inner]] == depth[inner] + 1) and np.all(depth[a["right"][inner]] == depth[inner] + 1)
    leaves = np.flatnonzero(a["right"] < 0)
    assert depth[leaves].max() == s.max_depth and np.bincount(depth[leaves]).tolist() == s.depth_histogram
    assert s.overlapping_fraction == 0.0 and s.overlap_volume_fraction == 0.0
    row = s.as_dict()
    assert "node_depths" not in row and {"overlapping_fraction", "overlap_volume_fraction"} <= set(row)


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
    assert s.leaves == 2 and not s.separable and s.overlapping_siblings == 1 and not s.disjoint_leaves
    v = engine.Volume(np.zeros((8, 8, 24), np.uint8))
    with pytest.raises(ValueError, match="overlap"):
        engine.render(v, threshold_tf(), engine.OrthoCamera.fit(v, 8, 8), t)


def overlapping_tree(bricks, seed):
    """A valid tree whose siblings overlap: random pairing of single-brick leaves."""
    rng = np.random.default_rng(seed)
    lo_b, hi_b = bricks.boxes()
    nodes = [(lo_b[i], hi_b[i], i, -1) for i in range(bricks.count)]
    ids = list(range(bricks.count))
    out_lo, out_hi, out_l, out_r = [], [], [], []
    for lo, hi, first, count in nodes:
        out_lo.append(lo), out_hi.append(hi), out_l.append(first), out_r.append(count)
    while len(ids) > 1:
        rng.shuffle(ids)
        a, b = ids.pop(), ids.pop()
        out_lo.append(np.minimum(out_lo[a], out_lo[b]))
        out_hi.append(np.maximum(out_hi[a], out_hi[b]))
        out_l.append(a), out_r.append(b)
        ids.append(len(out_l) - 1)
    root = ids[0]
    order = [root] + [i for i in range(len(out_l)) if i != root]
    remap = {old: new for new, old in enumerate(order)}
    lo = np.array([out_lo[i] for i in order])
    hi = np.array([out_hi[i] for i in order])
    left = np.array([remap[out_l[i]] if out_r[i] >= 0 else out_l[i] for i in order])
    right = np.array([remap[out_r[i]] if out_r[i] >= 0 else out_r[i] for i in order])
    return engine.Tree.from_arrays(lo, hi, left, right, np.arange(bricks.count), bricks=bricks)


def test_ordered_traversal_for_overlapping_siblings(backend):
    v = engine.Volume(blobs((30, 26, 35), count=5), backend=backend)
    tf = threshold_tf()
    bricks = v.classify(tf)
    tree = overlapping_tree(bricks, seed=3)
    s = tree.validate()
    assert not s.separable and s.disjoint_leaves
    cams = [engine.PerspectiveCamera.fit(v, 40, 32, rot) for rot in ((0, 0, 0), (25, 35, 5), (0, 90, 0))]
    for rot, cam in enumerate(cams + [face_plane_camera(v, 2, 1.0), face_plane_camera(v, 0, -1.0)]):
        naive, _ = engine.render(v, tf, cam)
        img, info = engine.render(v, tf, cam, tree)
        assert info.path == "bvh-ordered"
        assert_images_equal(img, naive, f"{backend}-ordered-{rot}")
