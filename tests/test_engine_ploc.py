"""PLOC trees (engine.build_ploc): valid common Trees over the LBVH's bricks, deterministic,
with a SAH cost no higher than the LBVH's here, rendered by the ordered traversal with images
equal to naive marching bit for bit (every camera of the render tests, modes vote and range,
early termination on and off), and on degenerate brick sets."""
import numpy as np
import pytest

import engine
from conftest import assert_images_equal
from test_engine_grid import degenerate_volume
from test_engine_render import VOLUMES, cameras
from engine.scenes import dense_tf, threshold_tf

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
        assert tuple(info.phases) == engine.PLOC_PHASES and tree.builder == f"ploc-r{radius}-{backend}"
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


@pytest.mark.parametrize("shape", [(8, 8, 8), (8, 8, 16), (8 * 7 - 1, 8 * 3, 8 * 9 - 3)],
                         ids=lambda s: "x".join(map(str, s)))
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
