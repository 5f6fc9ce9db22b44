"""PLOC trees (engine.build_ploc): valid common Trees over the LBVH's bricks, deterministic,
with a SAH cost no higher than the LBVH's here, rendered by the ordered traversal with images
equal to naive marching bit for bit (every camera of the render tests, modes vote and range,
early termination on and off), and on degenerate brick sets."""

import hashlib

import numpy as np
import pytest

import engine
from engine.scenes import blobs, dense_tf, threshold_tf
from tests.helpers.images import assert_images_equal
from tests.helpers.scenes import degenerate_volume
from tests.helpers.scenes import VOLUMES, cameras

RADII = (1, 8, 16)


@pytest.mark.parametrize("name", list(VOLUMES))
@pytest.mark.parametrize("mode", ["vote", "range"])
def test_ploc_equals_naive(backend, name, mode):
    make, tf, spacing = VOLUMES[name]
    volume = engine.Volume(make(), spacing=spacing, backend=backend)
    lbvh, _ = engine.build_lbvh(volume, tf, mode=mode)
    trees = []
    for radius in RADII:
        tree, info = engine.build_ploc(volume, tf, mode=mode, radius=radius)
        assert tuple(info.phases) == engine.PLOC_PHASES and tree.builder == f"ploc-r{radius}"
        assert tree.bricks == lbvh.bricks and tree.node_count == 2 * tree.bricks.count - 1
        stats = tree.validate()
        assert stats.disjoint_leaves and stats.leaves == tree.bricks.count
        trees.append(tree)
    assert trees[1].validate().sah_cost <= lbvh.validate().sah_cost
    for cam_name, cam in cameras(volume).items():
        for ert in (0.95, None):
            naive, ni = engine.render(volume, tf, cam, None, ert=ert)
            for tree in trees:
                img, info = engine.render(volume, tf, cam, tree, ert=ert)
                assert info.path == ("bvh" if tree.validate().separable else "bvh-ordered")
                assert_images_equal(img, naive, f"{backend}-{name}-{mode}-{tree.builder}-{cam_name}-ert{ert}")
                assert info.samples <= ni.samples


def test_ploc_is_deterministic_and_backend_independent(backend):
    make, tf, spacing = VOLUMES["blobs-u8"]
    volume = engine.Volume(make(), spacing=spacing, backend=backend)
    a, _ = engine.build_ploc(volume, tf, radius=8)
    b, _ = engine.build_ploc(volume, tf, radius=8)
    cpu, _ = engine.build_ploc(engine.Volume(make(), spacing=spacing, backend="cpu"), tf, radius=8)
    for key in ("lo", "hi", "left", "right", "prims"):
        assert np.array_equal(a.arrays[key], b.arrays[key]) and np.array_equal(a.arrays[key], cpu.arrays[key]), key


@pytest.mark.parametrize(
    "shape", [(8, 8, 8), (8, 8, 16), (8 * 7 - 1, 8 * 3, 8 * 9 - 3)], ids=lambda s: "x".join(map(str, s))
)
@pytest.mark.parametrize("kind", ["empty", "sparse", "dense"])
def test_ploc_degenerate_brick_sets(backend, shape, kind):
    volume = engine.Volume(degenerate_volume(shape, kind), backend=backend)
    tf = dense_tf() if kind == "dense" else threshold_tf(100)
    tree, info = engine.build_ploc(volume, tf, radius=8)
    assert tree.node_count == max(2 * info.bricks_nonempty - 1, 0)
    tree.validate()
    for cam_name, cam in cameras(volume).items():
        naive, _ = engine.render(volume, tf, cam, None, ert=None)
        img, _ = engine.render(volume, tf, cam, tree, ert=None)
        assert_images_equal(img, naive, f"{backend}-ploc-{shape}-{kind}-{cam_name}")


def test_ploc_radius_is_checked():
    make, tf, spacing = VOLUMES["cubes-f32"]
    volume = engine.Volume(make())
    for bad in (0, -3, 2.5, True):
        with pytest.raises(ValueError, match="radius"):
            engine.build_ploc(volume, tf, radius=bad)


def _scatter(shape, p, seed):
    """Isolated bright voxels at random (fixed seed): many small, scattered non-empty bricks."""
    rng = np.random.default_rng(seed)
    return np.where(rng.random(shape) < p, 255, 0).astype(np.uint8)


# Scenes of a few hundred to a few thousand bricks (several clustering tiles, dense ties), and
# the SHA-256 prefix of their PLOC trees for radii 1, 8 and 16, as built before the CUDA
# clustering loop was restructured (commit 7439dc3): any change to the tree's node indices,
# boxes or prims changes them.
PINNED_SCENES = {
    "blobs-u8": (lambda: VOLUMES["blobs-u8"][0](), lambda: VOLUMES["blobs-u8"][1]),
    "blobs-wide": (lambda: blobs(shape=(136, 150, 160), count=40, seed=5, radius=9.0), lambda: threshold_tf(60)),
    "scatter": (lambda: _scatter((128, 136, 120), 0.0004, 11), lambda: threshold_tf(100)),
    "scatter-big": (lambda: _scatter((200, 200, 200), 0.001, 12), lambda: threshold_tf(100)),
    "dense-ties": (lambda: np.full((96, 104, 88), 200, np.uint8), lambda: threshold_tf(100)),
}
PINNED_TREES = {
    ("blobs-u8", 1): "8e81856bc645d2ba",  # 67 bricks
    ("blobs-u8", 8): "af06a6afb4109397",  # 67 bricks
    ("blobs-u8", 16): "67dfd47304f27ba1",  # 67 bricks
    ("blobs-wide", 1): "77774408ba834293",  # 2318 bricks
    ("blobs-wide", 8): "bfc3b1d4b2b872b6",  # 2318 bricks
    ("blobs-wide", 16): "3e4b58c23b23048e",  # 2318 bricks
    ("scatter", 1): "bb7cfddf663a55c1",  # 1313 bricks
    ("scatter", 8): "9bcbe4b3c1ba7a4f",  # 1313 bricks
    ("scatter", 16): "4213e56fc8108d60",  # 1313 bricks
    ("scatter-big", 1): "a5112cc916ae7a23",  # 9719 bricks
    ("scatter-big", 8): "c465f711612a291d",  # 9719 bricks
    ("scatter-big", 16): "9a6c45ba1855da59",  # 9719 bricks
    ("dense-ties", 1): "a9c7e06af9cb1c30",  # 1716 bricks
    ("dense-ties", 8): "8e7e75cf413b7c06",  # 1716 bricks
    ("dense-ties", 16): "673fec20f7ed7706",  # 1716 bricks
}


def _tree_digest(tree):
    h = hashlib.sha256()
    for key in ("lo", "hi", "left", "right", "prims"):
        a = np.ascontiguousarray(tree.arrays[key])
        h.update(key.encode() + str(a.dtype).encode() + a.tobytes())
    return h.hexdigest()[:16]


@pytest.mark.parametrize("name", list(PINNED_SCENES))
def test_ploc_trees_are_pinned(backend, name):
    make, tf = PINNED_SCENES[name]
    volume = engine.Volume(make(), backend=backend)
    for radius in RADII:
        tree, info = engine.build_ploc(volume, tf(), radius=radius)
        assert _tree_digest(tree) == PINNED_TREES[name, radius], (name, radius, info.bricks_nonempty)
