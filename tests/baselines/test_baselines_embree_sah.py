"""Embree's own SAH BVH through rtcBuildBVH (baselines.embree_sah): a valid tree in the common layout over every
brick set size, imported into the engine, rendering the same image as naive marching; timings from C++."""

from __future__ import annotations

import numpy as np
import pytest

from baselines import embree_sah, registry
from baselines.render_build import render_build
from engine.scenes import clustered_standin

engine = pytest.importorskip("engine")

BRICK = 8


def brick_set(count: int, seed: int, brick_dims=(9, 5, 7), dims=(70, 33, 50)):
    """An engine BrickSet of `count` distinct bricks of a grid, chosen with a fixed seed."""
    rng = np.random.default_rng(seed)
    ids = np.sort(rng.choice(int(np.prod(brick_dims)), size=count, replace=False)).astype(np.int32)
    return engine.BrickSet(ids, brick_dims, BRICK, dims)


@pytest.mark.parametrize("count", [1, 2, 3, 7, 33, 315])
@pytest.mark.parametrize("max_leaf", [1, 4])
def test_tree_holds_every_brick_once_and_imports_into_the_engine(count, max_leaf):
    bricks = brick_set(count, seed=count)
    lo, hi = bricks.boxes()
    result = embree_sah.build(bricks, max_leaf=max_leaf)  # imported: the engine validates containment and indices
    tree = result.tree
    t = tree.arrays
    assert sorted(t["prims"].tolist()) == list(range(count))
    leaves = t["right"] < 0
    assert (-t["right"][leaves]).max() <= max_leaf
    assert tree.node_count == 2 * leaves.sum() - 1  # a binary tree
    assert np.allclose(t["lo"][0], lo.min(axis=0)) and np.allclose(t["hi"][0], hi.max(axis=0))
    assert tree.builder == "embree-sah" and tree.validate().as_dict()["leaves"] == int(leaves.sum())
    assert result.timings_ms["builder"] > 0 and result.timings_ms["call"] >= result.timings_ms["builder"]


def test_empty_and_bad_arguments():
    empty = embree_sah.build(brick_set(0, seed=0))
    assert empty.tree.node_count == 0
    with pytest.raises(ValueError):
        embree_sah.build(brick_set(1, seed=0), max_leaf=0)
    with pytest.raises(ValueError):
        embree_sah.build(brick_set(1, seed=0), quality="ultra")


@pytest.mark.parametrize("mode", ["range", "vote"])
def test_registry_build_renders_the_naive_image(mode):
    arr, tf = clustered_standin(48, seed=3)
    volume = engine.Volume(arr, backend="cpu")
    result = registry.build("embree-sah", volume, tf, mode=mode)
    assert result.build_phases == ("classify", "builder") and result.build_ms > 0
    assert result.stats["nodes"] > 0 and result.stats["sah_cost"] > 0 and result.stats["max_depth"] >= 1
    for rotation in [(0, 0, 0), (20, 30, 0), (60, 135, 10)]:
        camera = engine.OrthoCamera.fit(volume, 40, 40, rotation)
        naive, _ = engine.render(volume, tf, camera)
        image, info = render_build(result, volume, tf, camera)
        assert np.array_equal(image, naive), (mode, rotation)
        assert info.path.startswith("bvh")
