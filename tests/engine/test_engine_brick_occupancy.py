"""Leaves that hold empty bricks (engine/include/bvh/render/brick_occupancy.h): they jump over the samples in
their empty bricks by the tree's occupancy bitmap, and images stay bit-identical to naive marching on
volumes built to catch a wrong jump (bricks full and empty in a checkerboard, single voxels on brick
corners that make neighbours non-empty through their apron only, sizes that are not multiples of the
brick), at brick sizes 4 to 32, steps from a quarter voxel to more than a brick, modes vote and range,
early termination on and off, rays inside brick face planes. The bitmap matches the BrickSet, survives
an upload, and `validate()` rejects a wrong one."""

import numpy as np
import pytest

import engine
from engine.scenes import threshold_tf
from engine.tree import brick_occupancy
from tests.helpers.images import assert_images_equal
from tests.helpers.scenes import cameras

TF = threshold_tf(60)
# Shapes whose leaves hold empty bricks: one leaf for (almost) everything, merged at half fill, cost leaves.
SPARSE = {
    "merged0.05": dict(leaves="merged", min_fill=0.05),
    "merged0.5-wide8": dict(leaves="merged", width=8, min_fill=0.5),
    "cost-wide4": dict(leaves="cost", width=4),
}


def checkerboard(shape, b, seed=3):
    """uint8 volume: bricks of edge b alternately filled (values 120..250 inside a one-voxel dark
    rim, so that the apron of the empty neighbours stays dark) and empty (0..20)."""
    rng = np.random.default_rng(seed)
    z, y, x = np.indices(shape)
    full = ((x // b + y // b + z // b) % 2) == 0
    inner = np.ones(shape, bool)
    for c in (x, y, z):
        inner &= (c % b != 0) & (c % b != b - 1)
    return np.where(full & inner, rng.integers(120, 250, shape), rng.integers(0, 20, shape)).astype(np.uint8)


def corner_specks(shape, b):
    """uint8 volume, zero but for single bright voxels on brick corners and edges (each makes up to
    eight bricks non-empty, most of them through their one-voxel apron only)."""
    arr = np.zeros(shape, np.uint8)
    nz, ny, nx = shape
    for z, y, x in ((b - 1, b, b - 1), (2 * b, 2 * b - 1, b), (nz - 1, 0, nx - 1), (b, ny - 1, 2 * b - 1)):
        arr[min(z, nz - 1), min(y, ny - 1), min(x, nx - 1)] = 255
    return arr


@pytest.mark.parametrize("brick_size", [4, 8, 16, 32])
@pytest.mark.parametrize("make", [checkerboard, corner_specks])
def test_sparse_leaves_equal_naive(backend, brick_size, make):
    shape = (max(37, 2 * brick_size + 5), max(45, 2 * brick_size + 13), 3 * brick_size + 5)
    volume = engine.Volume(make(shape, brick_size), brick_size=brick_size, backend=backend)
    for mode in ("vote", "range"):
        trees = {name: engine.build_lbvh(volume, TF, mode=mode, **opts)[0] for name, opts in SPARSE.items()}
        assert trees["merged0.05"].validate().sparse_leaves > 0
        for cam_name, cam in cameras(volume).items():
            for step, ert in ((0.5, 0.95), (0.25, None), (1.7, None), (2.5 * brick_size, 0.95)):
                naive, ni = engine.render(volume, TF, cam, step=step, ert=ert)
                for name, tree in trees.items():
                    img, info = engine.render(volume, TF, cam, tree, step=step, ert=ert, path="bvh")
                    label = f"{backend}-{make.__name__}-b{brick_size}-{mode}-{name}-{cam_name}-s{step}-ert{ert}"
                    assert_images_equal(img, naive, label)
                    assert info.samples <= ni.samples, label


def test_jumps_replace_samples(backend):
    """A leaf over the whole checkerboard takes no more samples than the exact tree (it skips the
    one-wider end samples that fall in empty bricks too) and jumps over the empty bricks; the
    exact tree never jumps."""
    volume = engine.Volume(checkerboard((48, 48, 48), 8), backend=backend)
    exact, _ = engine.build_lbvh(volume, TF, leaves="merged")
    loose, _ = engine.build_lbvh(volume, TF, leaves="merged", min_fill=0.05)
    assert loose.validate().leaves == 1 and exact.validate().leaves > 20
    assert exact.occupancy is None
    cam = engine.OrthoCamera.fit(volume, 40, 40, (25, 35, 5))
    _, ei = engine.render(volume, TF, cam, exact, path="bvh")
    _, li = engine.render(volume, TF, cam, loose, path="bvh")
    assert ei.skips == 0 and li.skips > 0
    assert li.samples <= ei.samples and li.leaves < ei.leaves
    assert li.per_ray()["skips"] == li.skips / li.rays_in_volume


def test_occupancy_matches_bricks_and_survives_upload(backend):
    volume = engine.Volume(corner_specks((40, 40, 40), 8), backend=backend)
    tree, _ = engine.build_lbvh(volume, TF, leaves="merged", width=8, min_fill=0.1)
    words = tree.occupancy
    assert words.dtype == np.uint32 and words.size == -(-np.prod(volume.brick_dims) // 32)
    assert np.array_equal(words, brick_occupancy(tree.bricks))
    bits = np.unpackbits(words.view(np.uint8), bitorder="little")[: np.prod(volume.brick_dims)]
    assert np.array_equal(np.nonzero(bits)[0], tree.bricks.ids)
    copy = engine.Tree(tree._upload(backend), backend, tree.bricks, builder="copy")
    assert np.array_equal(copy.occupancy, words) and copy.validate().sparse_leaves > 0
    cam = engine.OrthoCamera.fit(volume, 48, 48, (10, 70, 5))
    a, ia = engine.render(volume, TF, cam, tree, path="bvh")
    b, ib = engine.render(volume, TF, cam, copy, path="bvh")
    assert_images_equal(b, a, f"{backend}-occupancy-upload")
    assert (ia.samples, ia.skips, ia.fetches, ia.leaves) == (ib.samples, ib.skips, ib.fetches, ib.leaves)


def test_imported_tree_with_sparse_leaf_gets_occupancy(backend):
    """A tree imported with one leaf over every brick (its box holds empty bricks) is uploaded
    with the occupancy bitmap, jumps over the empty bricks, and renders as naive does."""
    volume = engine.Volume(corner_specks((32, 32, 32), 8), backend=backend)
    bricks = volume.classify(TF, "range")
    lo, hi = bricks.boxes()
    tree = engine.Tree.from_arrays(
        lo.min(axis=0, keepdims=True),
        hi.max(axis=0, keepdims=True),
        np.array([0]),
        np.array([-bricks.count]),
        np.arange(bricks.count),
        bricks,
        backend=backend,
    )
    assert tree.validate().sparse_leaves == 1
    assert np.array_equal(tree.occupancy, brick_occupancy(bricks))
    cam = engine.OrthoCamera.fit(volume, 40, 40, (20, 30, 0))
    naive, _ = engine.render(volume, TF, cam)
    img, info = engine.render(volume, TF, cam, tree, path="bvh")
    assert_images_equal(img, naive, f"{backend}-imported-sparse")
    assert info.skips > 0


def test_validate_rejects_wrong_occupancy_and_sparse_mask():
    volume = engine.Volume(checkerboard((40, 40, 40), 8))
    tree, _ = engine.build_lbvh(volume, TF, leaves="merged", width=8, min_fill=0.3)
    stats = tree.validate()
    assert stats.sparse_leaves > 0

    bad = engine.Tree(tree._upload("cpu"), "cpu", tree.bricks, builder="bad-occupancy")
    words = tree.occupancy.copy()
    words[0] ^= 1
    bad._core.set_occupancy(words)
    with pytest.raises(ValueError, match="occupancy"):
        bad.validate()

    wide = tree.wide
    records = wide.records.copy()
    i = int(np.nonzero(records["sparse_mask"])[0][0])
    records["sparse_mask"][i] = 0
    broken = engine.Tree(tree._core, "cpu", tree.bricks, builder="broken")
    broken._wide = engine.tree.WideTree(wide.width, records, wide.leaves)
    with pytest.raises(ValueError, match="sparse_mask"):
        broken.validate()
