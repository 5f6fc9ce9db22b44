"""Renderers: BVH (every tree shape) and brick-sequence images equal naive marching bit for bit
(modes vote and range, early termination on and off), on axis-aligned views whose rays run
inside brick face planes and on rotated views."""

import numpy as np
import pytest

import engine
from engine.scenes import blobs, dense_tf, threshold_tf
from tests.helpers.images import assert_images_equal
from tests.helpers.scenes import SHAPES, VOLUMES, cameras, face_plane_camera, with_test_cost_weights


@pytest.mark.parametrize("classification", engine.CLASSIFICATIONS)
@pytest.mark.parametrize("name", list(VOLUMES))
@pytest.mark.parametrize("mode", ["vote", "range"])
def test_bvh_equals_naive(backend, name, mode, classification):
    make, tf, spacing = VOLUMES[name]
    volume = engine.Volume(make(), spacing=spacing, backend=backend)
    trees = {}
    for shape, (opts, path) in SHAPES.items():
        tree, info = engine.build_lbvh(volume, tf, mode=mode, **opts)
        assert 0 < info.bricks_nonempty < info.bricks_total
        tree.validate()
        trees[shape] = (tree, path)
    for cam_name, cam in cameras(volume).items():
        for ert in (0.95, None):
            naive, ni = engine.render(volume, tf, cam, None, step=0.5, ert=ert, classification=classification)
            assert naive[..., 3].max() > 0.05, "view must see the volume"
            for shape, (tree, path) in trees.items():
                img, bi = engine.render(
                    volume, tf, cam, tree, step=0.5, ert=ert, path="bvh", classification=classification
                )
                assert bi.path == path
                assert_images_equal(img, naive, f"{backend}-{name}-{mode}-{shape}-{cam_name}-ert{ert}-{classification}")
                if "0.3" not in shape and "cost" not in shape:
                    assert bi.samples <= ni.samples


def test_inside_face_planes_hits_brick_borders(backend):
    """The z+ camera's rays include x and y on brick faces (multiples of 8) and the volume faces."""
    make, tf, spacing = VOLUMES["cubes-f32"]
    volume = engine.Volume(make(), backend=backend)
    rays = engine.ray_setup(volume, face_plane_camera(volume, 2, 1.0))
    hit = rays["length"] > 0
    xs = rays["entry"][..., 0][hit]
    ys = rays["entry"][..., 1][hit]
    assert np.any(xs == 8) and np.any(xs == 16) and np.any(xs == 0) and np.any(xs == volume.dims[0])
    assert np.any(ys == 8) and np.any(ys == volume.dims[1])
    assert np.all(rays["dir"][..., :2][hit] == 0)


@pytest.mark.parametrize("classification", engine.CLASSIFICATIONS)
@pytest.mark.parametrize("step", [1.0, 0.25, 0.3])
def test_steps_and_camera_inside_volume(backend, step, classification):
    arr = blobs((40, 40, 40), count=8, radius=5)
    volume = engine.Volume(arr, backend=backend)
    tf = threshold_tf(30)
    tree, _ = engine.build_lbvh(volume, tf, mode="range")
    k, j, i = np.unravel_index(np.argmax(arr), arr.shape)
    inside = engine.PerspectiveCamera((i + 0.3, j + 0.6, k + 0.2), (0.3, -0.5, 0.8), (0, 1, 0), 40, 36, fovy=90)
    wide, _ = engine.build_lbvh(volume, tf, mode="range", leaves="merged", width=8)
    for cam in (inside, engine.OrthoCamera.fit(volume, 40, 40, (12, 0, 77))):
        naive, _ = engine.render(volume, tf, cam, None, step=step, classification=classification)
        for t in (tree, wide):
            img, _ = engine.render(volume, tf, cam, t, step=step, path="bvh", classification=classification)
            assert_images_equal(img, naive, f"{backend}-inside-step{step}-{t.builder}-{classification}")


@pytest.mark.parametrize("classification", engine.CLASSIFICATIONS)
def test_brick_sequence_equals_naive(backend, classification):
    make, tf, spacing = VOLUMES["blobs-u8"]
    volume = engine.Volume(make(), backend=backend)
    bricks = volume.classify(tf, "range")
    cam = engine.PerspectiveCamera.fit(volume, 40, 30, (35, -50, 20))
    rays = engine.ray_setup(volume, cam)
    lo, hi = bricks.boxes()
    e = rays["entry"].reshape(-1, 1, 3).astype(np.float64)
    d = rays["dir"].reshape(-1, 1, 3).astype(np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        t0 = (lo[None] - e) / d
        t1 = (hi[None] - e) / d
    tn = np.nanmax(np.minimum(t0, t1), axis=2)
    tf_ = np.nanmin(np.maximum(t0, t1), axis=2)
    length = rays["length"].reshape(-1, 1)
    hit = (tn <= tf_) & (tf_ >= 0) & (tn <= length) & (length > 0)
    lists = [np.nonzero(hit[r])[0][np.argsort(tn[r][hit[r]], kind="stable")] for r in range(hit.shape[0])]
    offsets = np.concatenate([[0], np.cumsum([len(x) for x in lists])])
    seq = engine.BrickSequence(offsets, np.concatenate(lists), bricks)
    naive, _ = engine.render(volume, tf, cam, classification=classification)
    img, info = engine.render(volume, tf, cam, seq, classification=classification)
    assert info.path == "sequence" and 0 < info.leaves <= offsets[-1]
    assert_images_equal(img, naive, f"{backend}-sequence-{classification}")


def test_paper_mode_misses_samples_that_interpolate_across_a_brick_face(backend):
    """The published per-voxel vote looks at a brick's own voxels only: a plane of bright voxels at x = 8 (the
    first voxel column of the second brick) makes samples in [7.5, 8), inside the first brick, visible by
    interpolation, and rays along that plane that never enter the second brick lose them. range and vote
    classify with the apron and keep them."""
    array = np.zeros((16, 16, 16), np.uint8)
    array[:, :, 8] = 230
    volume = engine.Volume(array, backend=backend)
    tf = threshold_tf()
    cam = engine.OrthoCamera.fit(volume, 64, 64, (0, 0, 0))
    naive, _ = engine.render(volume, tf, cam)
    differing = {}
    for mode in ("paper", "range", "vote"):
        tree, _ = engine.build_lbvh(volume, tf, mode=mode)
        img, _ = engine.render(volume, tf, cam, tree, path="bvh")
        differing[mode] = int(np.any(img != naive, axis=-1).sum())
    assert differing["paper"] > 0 and differing["range"] == differing["vote"] == 0


def test_rays_that_miss_cost_nothing(backend):
    volume = engine.Volume(blobs((20, 20, 20)), backend=backend)
    tf = threshold_tf()
    away = engine.OrthoCamera((10, 10, -50), (0, 0, -1), (0, 1, 0), 16, 16, 1.0)
    img, info = engine.render(volume, tf, away, pixel_stats=True)
    assert info.samples == 0 and info.rays_hit == 0 and not img.any()
    wide = engine.OrthoCamera((10, 10, -50), (0, 0, 1), (0, 1, 0), 64, 64, 1.0)
    _, info = engine.render(volume, tf, wide, pixel_stats=True)
    assert info.pixel_stats["samples"][0, 0] == 0 and info.rays_hit == 20 * 20


def test_dense_scene_path_follows_the_cost_model(backend):
    """No empty space: the path follows the cost model's two predictions (on the GPU weights the
    tree loses; on the CPU's its leaf marching can win); forcing the tree gives the same image."""
    volume = engine.Volume(blobs((24, 24, 24)), backend=backend)
    tf = dense_tf()
    tree, info = engine.build_lbvh(volume, tf)
    assert info.bricks_nonempty == info.bricks_total
    cam = engine.OrthoCamera.fit(volume, 32, 32, (10, 20, 30))
    naive, ni = engine.render(volume, tf, cam)
    img, di = engine.render(volume, tf, cam, tree)
    forced, fi = engine.render(volume, tf, cam, tree, force_bvh=True)
    assert di.choice == "auto" and di.cost_naive > 0 and di.cost_bvh > 0
    assert di.path == ("naive" if di.cost_bvh > di.cost_naive else "bvh")
    assert fi.path == "bvh" and fi.choice == "forced"
    assert_images_equal(img, naive, f"{backend}-dense-default")
    assert_images_equal(forced, naive, f"{backend}-dense-forced")


def test_sparse_scene_takes_the_tree_by_cost(backend):
    """Mostly empty space: the probe predicts the tree cheaper, the render uses it, same image."""
    arr = blobs((64, 64, 64), count=3, radius=3.0)
    volume = engine.Volume(arr, backend=backend)
    tf = threshold_tf(120)
    tree, info = engine.build_lbvh(volume, tf, leaves="merged", width=8)
    assert info.bricks_nonempty < info.bricks_total // 4
    cam = engine.OrthoCamera.fit(volume, 96, 96, (15, 25, 0))
    naive, _ = engine.render(volume, tf, cam)
    img, ai = engine.render(volume, tf, cam, tree)
    assert ai.choice == "auto" and ai.path == "bvh-wide8" and 0 < ai.cost_bvh < ai.cost_naive
    assert 16 <= ai.probe_rays <= 96 * 96 // 64 + 32
    assert_images_equal(img, naive, f"{backend}-sparse-auto")
    _, ni = engine.render(volume, tf, cam, tree, path="naive")
    assert ni.path == "naive" and ni.choice == "forced" and ni.fetches == 0


@pytest.mark.parametrize("case", ["empty", "one-voxel", "corner"])
def test_edge_volumes(backend, case):
    arr = np.zeros((17, 9, 8), np.uint8)
    if case == "one-voxel":
        arr[8, 4, 3] = 255
    elif case == "corner":
        arr[-1, -1, -1] = 255
    volume = engine.Volume(arr, backend=backend)
    tf = threshold_tf(10)
    tree, info = engine.build_lbvh(volume, tf)
    for cam in (
        engine.OrthoCamera.fit(volume, 24, 24, (0, 0, 0)),
        engine.PerspectiveCamera.fit(volume, 24, 24, (30, 60, 0)),
    ):
        naive, _ = engine.render(volume, tf, cam)
        img, _ = engine.render(volume, tf, cam, tree)
        assert_images_equal(img, naive, f"{backend}-edge-{case}")
        if case == "empty":
            assert not img.any()


def test_render_argument_errors():
    volume = engine.Volume(blobs((10, 10, 10)))
    tf = threshold_tf()
    cam = engine.OrthoCamera.fit(volume, 8, 8)
    with pytest.raises(ValueError, match="step"):
        engine.render(volume, tf, cam, step=0)
    with pytest.raises(ValueError, match="2\\^31"):
        engine.render(volume, tf, cam, step=1e-9)
    with pytest.raises(ValueError, match="ert"):
        engine.render(volume, tf, cam, ert=1.5)
    with pytest.raises(TypeError, match="accel"):
        engine.render(volume, tf, cam, accel="bvh")
    with pytest.raises(ValueError, match="path"):
        engine.render(volume, tf, cam, path="fastest")
    other = engine.Volume(blobs((30, 10, 10)))
    tree, _ = engine.build_lbvh(other, tf)
    with pytest.raises(ValueError, match="brick grid"):
        engine.render(volume, tf, cam, tree)
    with pytest.raises(ValueError, match="image size"):
        engine.OrthoCamera.fit(volume, 0, 8)


@pytest.mark.gpu
def test_cuda_images_match_cpu():
    """Same scene on both backends: the same trees, images within 1e-5 per channel (the stated
    cross-backend tolerance) and equal counters; prints whether the images are bit-identical. Cost
    leaves are weighed by TEST_COST_WEIGHTS on both backends (their own weights differ by design:
    test_engine_shapes.py holds each default build to its backend's weights)."""
    if "cuda" not in engine.available_backends():
        pytest.skip("no CUDA backend/GPU here")
    rows = []
    for name, (make, tf, spacing) in VOLUMES.items():
        arr = make()
        vols = {b: engine.Volume(arr, spacing=spacing, backend=b) for b in ("cpu", "cuda")}
        for shape, (opts, _) in SHAPES.items():
            opts = with_test_cost_weights(opts)
            trees = {b: engine.build_lbvh(v, tf, mode="range", **opts)[0] for b, v in vols.items()}
            for key in ("left", "right", "lo", "hi", "prims"):
                assert np.array_equal(trees["cpu"].arrays[key], trees["cuda"].arrays[key]), (name, shape, key)
            occupancy = [trees[b].occupancy for b in ("cpu", "cuda")]
            assert (occupancy[0] is None and occupancy[1] is None) or np.array_equal(*occupancy), (name, shape)
            if trees["cpu"].wide is not None:
                assert np.array_equal(trees["cpu"].wide.records, trees["cuda"].wide.records), shape
                assert np.array_equal(trees["cpu"].wide.leaves, trees["cuda"].wide.leaves), shape
            for cam_name, cam in cameras(vols["cpu"]).items():
                out = {b: engine.render(vols[b], tf, cam, trees[b], step=0.5, path="bvh") for b in vols}
                imgs = {b: out[b][0] for b in vols}
                diff = float(np.abs(imgs["cpu"] - imgs["cuda"]).max())
                rows.append((name, shape, cam_name, diff, bool(np.array_equal(imgs["cpu"], imgs["cuda"]))))
                assert diff <= 1e-5, (name, shape, cam_name, diff)
                counts = {
                    b: (i.samples, i.skips, i.fetches, i.box_tests, i.leaves, i.rays_in_volume)
                    for b, (_, i) in out.items()
                }
                assert counts["cpu"] == counts["cuda"], (name, shape, cam_name, counts)
    print("\ncpu vs cuda (volume, shape, camera, max abs diff, bit-identical):", rows)
