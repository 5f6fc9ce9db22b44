"""The bindings return typed result objects whose arrays are views that keep their result alive."""

import gc

import numpy as np

import engine
from engine import _backend
from engine.scenes import threshold_tf


def _scene():
    rng = np.random.default_rng(3)
    arr = (rng.random((24, 24, 24)) * 255).astype(np.uint8)
    return engine.Volume(arr, brick_size=4), threshold_tf(200)


def test_build_results_are_typed():
    vol, tf = _scene()
    core = _backend.core(vol.backend)
    out = core.build_lbvh(vol._core, tf.table, *tf.domain, mode=core.ClassifyMode.range, use_cache=True)
    assert type(out).__name__ == "TreeBuildResult"
    assert [name for name, _ in out.times] == list(engine.vocabulary.PHASES)
    assert out.bricks_total == vol.brick_count and 0 < out.bricks_nonempty <= out.bricks_total
    assert not out.cached and out.key_bits == 30 and out.tree.brick_count == out.bricks_nonempty
    again = core.build_lbvh(vol._core, tf.table, *tf.domain, mode=core.ClassifyMode.range, use_cache=True)
    assert again.cached and again.tree is out.tree  # the rebuild cache's tree, the same Python object
    grid = core.build_grid(vol._core, tf.table, tf.domain[0], tf.domain[1], 2, 1)
    assert type(grid).__name__ == "GridBuildResult" and grid.bricks_nonempty == out.bricks_nonempty
    assert [name for name, _ in grid.times] == list(engine.vocabulary.GRID_PHASES)


def test_render_result_arrays_outlive_the_result():
    vol, tf = _scene()
    cam = engine.PerspectiveCamera.fit(vol, 20, 12)
    core = _backend.core(vol.backend)
    want, _ = engine.render(vol, tf, cam)
    camera, naive = core.Camera(**cam.params()), core.RenderPath.naive
    out = core.render(vol._core, tf.table, *tf.domain, camera=camera, path=naive, step=0.5, ert=2.0, pixel_stats=True)
    assert type(out).__name__ == "RenderResult" and int(out.path) == int(engine.vocabulary.RenderPath.naive)
    image, stats = out.image, out.pixel_stats
    assert image.shape == (12, 20, 4) and image.dtype == np.float32
    assert set(stats) == {"samples", "fetches", "box_tests", "leaves"} and stats["samples"].shape == (12, 20)
    assert out.samples == int(stats["samples"].sum())
    del out
    gc.collect()
    assert np.array_equal(image, want)  # the view keeps the result's storage alive
    plain = core.render(vol._core, tf.table, *tf.domain, camera=camera, path=naive, step=0.5, ert=2.0)
    assert plain.pixel_stats is None
    rays = engine.ray_setup(vol, cam)
    assert rays["entry"].shape == (12, 20, 3) and rays["samples"].shape == (12, 20)


def test_rebuild_cache_hit_after_its_tree_was_dropped():
    """The engine's rebuild cache is the only one: a hit whose Python Tree is gone wraps the
    kept engine tree anew (same arrays); while that Tree lives, hits return it."""
    vol, tf = _scene()
    tree, info = engine.build_lbvh(vol, tf)
    assert not info.cached
    arrays = {k: v.copy() for k, v in tree.arrays.items()}
    del tree
    gc.collect()
    again, info = engine.build_lbvh(vol, tf)
    assert info.cached and set(again.arrays) == set(arrays)
    assert all(np.array_equal(again.arrays[k], arrays[k]) for k in arrays)
    third, info = engine.build_lbvh(vol, tf)
    assert info.cached and third is again
    vol.clear_cache()
    assert not engine.build_lbvh(vol, tf)[1].cached
