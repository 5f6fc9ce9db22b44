"""Reliability of the engine's Python/binding boundary (issue 16): degenerate numbers are refused
before C++ sees them, accelerators are bound to their scene, their arrays are read-only, and a
shared Volume survives many threads. Inputs that used to crash run in a subprocess, so a
regression fails the test instead of killing pytest."""

from __future__ import annotations

import threading

import numpy as np
import pytest

import engine
from engine import _backend
from engine.scene_key import SceneKey, SceneMismatchError
from engine.scenes import blobs, threshold_tf
from tests.helpers.processes import run_python


# --- class 2: degenerate numbers ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    "domain",
    [
        (1e8, 1e8 + 1),
        (1.0, 1.0 + 1e-12),
        (0.0, 1e-40),
        (0.0, 1e39),
        (-1e39, 0.0),
        (5.0, 5.0),
        (2.0, 1.0),
        (0.0, float("nan")),
        (0.0, float("inf")),
    ],
)
def test_transfer_function_domain_must_survive_float32(domain):
    with pytest.raises(ValueError, match="domain"):
        engine.TransferFunction(np.full((8, 4), 0.5), domain)


def test_transfer_function_is_immutable():
    tf = threshold_tf()
    with pytest.raises(AttributeError):
        tf.domain = (0.0, 1.0)
    with pytest.raises(ValueError):
        tf.table[0, 0] = 1.0


def test_wide_float32_domain_is_accepted_and_renders(scene):
    volume, _, cam = scene
    tf = engine.TransferFunction(np.full((8, 4), 0.5), (-1e38, 1e38))
    img, _ = engine.render(volume, tf, cam)
    assert np.all(np.isfinite(img))


@pytest.mark.parametrize("lo, hi", [(1e8, 1e8), (0.0, 1e-40), (0.0, float("inf")), (float("nan"), 1.0)])
def test_binding_refuses_degenerate_domain(scene, lo, hi):
    volume, tf, cam = scene
    core = _backend.core("cpu")
    with pytest.raises(ValueError, match="domain"):
        volume._core.classify(tf.table, lo, hi, 2, False)
    with pytest.raises(ValueError, match="domain"):
        core.render(volume._core, tf.table, lo, hi, camera=core.Camera(**cam.params()), path=0, step=0.5, ert=2.0)


@pytest.mark.parametrize(
    "field, value",
    [
        ("eye", [float("nan"), 0, 0]),
        ("eye", [0, float("inf"), 0]),
        ("eye", [0, 0]),
        ("forward", [0, 0, -1, 0]),
        ("up", [0, float("nan"), 0]),
        ("right", [1, 0]),
        ("width", 2**31),
        ("height", -1),
        ("width", 1.5),
        ("pixel_size", float("nan")),
        ("pixel_size", 0.0),
        ("kind", 7),
        ("eye", [1e30, 0, 0]),
    ],
)
def test_render_refuses_bad_camera_params(scene, field, value):
    volume, tf, _ = scene

    class Tampered:
        def params(self):
            p = engine.OrthoCamera.fit(volume, 8, 8).params()
            p[field] = value
            return p

    with pytest.raises(ValueError):
        engine.render(volume, tf, Tampered())
    with pytest.raises(ValueError):
        engine.ray_setup(volume, Tampered())


@pytest.mark.parametrize(
    "field, value",
    [
        ("eye", [0, 0]),
        ("width", 2**31),
        ("height", 2**40),
        ("up", [0, 1]),
        ("tan_half_fovy", float("inf")),
        ("kind", 3),
    ],
)
def test_binding_refuses_bad_camera_record(scene, field, value):
    """The extension's Camera checks every number when it is made: a value out of range is a
    ValueError, one of the wrong type (a 2-vector) a TypeError."""
    volume, tf, _ = scene
    params = engine.PerspectiveCamera.fit(volume, 8, 8).params()
    params[field] = value
    with pytest.raises(TypeError if field in ("eye", "up") else ValueError):
        _backend.core("cpu").Camera(**params)


def test_camera_constructors_check_vectors_and_sizes(scene):
    volume = scene[0]
    with pytest.raises(ValueError, match="eye"):
        engine.OrthoCamera([0, 0], [0, 0, -1], [0, 1, 0], 8, 8, 1.0)
    with pytest.raises(ValueError, match="eye"):
        engine.PerspectiveCamera([float("nan"), 0, 0], [0, 0, -1], [0, 1, 0], 8, 8)
    with pytest.raises(ValueError, match="up"):
        engine.OrthoCamera([0, 0, 0], [0, 0, -1], [0, float("inf"), 0], 8, 8, 1.0)
    with pytest.raises(ValueError, match="forward"):
        engine.OrthoCamera([0, 0, 0], [0, -1], [0, 1, 0], 8, 8, 1.0)
    for size in ((2**31, 8), (8, 2**33), (True, 8), (float("nan"), 8), (70000, 70000)):
        with pytest.raises(ValueError, match="image"):
            engine.OrthoCamera.fit(volume, *size)
    with pytest.raises(ValueError):
        engine.OrthoCamera.fit(volume, 8, 8, rotation=(float("nan"), 0, 0))


def test_camera_mutated_after_construction_is_refused(scene):
    volume, tf, _ = scene
    cam = engine.PerspectiveCamera.fit(volume, 8, 8)
    cam.eye[0] = np.nan
    with pytest.raises(ValueError, match="eye"):
        engine.render(volume, tf, cam)


@pytest.mark.parametrize(
    "spacing, origin",
    [((1e-40, 1, 1), (0, 0, 0)), ((1, 1, 1), (1e300, 0, 0)), ((1, 1), (0, 0, 0)), ((1, 1, 1), (0, float("nan"), 0))],
)
def test_volume_geometry_bounds(spacing, origin):
    with pytest.raises(ValueError):
        engine.Volume(np.zeros((4, 4, 4), np.uint8), spacing=spacing, origin=origin)


def test_inputs_that_used_to_crash_raise_in_a_subprocess():
    """The crash and hang cases of issue 16 each raise ValueError; a SIGSEGV or hang fails here."""
    out = run_python(
        """
        import numpy as np, engine
        from engine.scenes import blobs, threshold_tf
        vol = engine.Volume(blobs((20, 18, 22)))
        tf = threshold_tf()
        cases = {
            "collapsed domain": lambda: engine.render(vol, engine.TransferFunction(np.full((8, 4), .5), (1e8, 1e8 + 1)),
                                                      engine.OrthoCamera.fit(vol, 8, 8)),
            "subnormal width": lambda: vol.classify(engine.TransferFunction(np.full((8, 4), .5), (0, 1e-40)), "paper"),
            "nan eye ortho": lambda: engine.render(vol, tf, engine.OrthoCamera([np.nan, 0, 0], [0, 0, -1], [0, 1, 0], 8, 8, 1.)),
            "nan eye persp": lambda: engine.render(vol, tf, engine.PerspectiveCamera([0, np.nan, 0], [0, 0, -1], [0, 1, 0], 8, 8)),
            "huge width": lambda: engine.render(vol, tf, engine.OrthoCamera([0, 0, 0], [0, 0, -1], [0, 1, 0], 2**31, 1, 1.)),
        }
        for name, case in cases.items():
            try:
                case()
            except ValueError:
                print("refused", name, flush=True)
            else:
                print("ACCEPTED", name, flush=True)
    """,
        timeout=60,
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.count("refused") == 5, out.stdout


# --- class 1: accelerators bound to their scene ------------------------------------------------------------


def test_tree_from_another_volume_of_the_same_grid_is_refused(scene):
    volume, tf, cam = scene
    other = engine.Volume(blobs((20, 18, 22), seed=7), brick_size=4)
    tree, _ = engine.build_lbvh(other, tf)
    with pytest.raises(SceneMismatchError, match="another Volume"):
        engine.render(volume, tf, cam, tree)


def test_tree_under_another_transfer_function_is_refused(scene):
    volume, tf, cam = scene
    tree, _ = engine.build_lbvh(volume, tf, cache=False)
    for other in (threshold_tf(150), engine.TransferFunction(tf.table, (0.0, 254.0))):
        with pytest.raises(SceneMismatchError, match="transfer function"):
            engine.render(volume, other, cam, tree)
    img, _ = engine.render(volume, tf, cam, tree)
    naive, _ = engine.render(volume, tf, cam)
    assert np.array_equal(img, naive)


def test_classified_bricks_and_imported_trees_carry_the_scene(scene):
    volume, tf, cam = scene
    bricks = volume.classify(tf, "vote")
    assert bricks.scene == SceneKey.of(volume, tf, "vote")
    built, _ = engine.build_lbvh(volume, tf, mode="vote", cache=False)
    a = built.arrays
    imported = engine.Tree.from_arrays(a["lo"], a["hi"], a["left"], a["right"], a["prims"], bricks)
    assert imported.scene == bricks.scene
    with pytest.raises(SceneMismatchError):
        engine.render(volume, threshold_tf(120), cam, imported)


def test_brick_sequence_under_another_transfer_function_is_refused(scene):
    volume, tf, cam = scene
    bricks = volume.classify(tf, "range")
    rays = cam.width * cam.height
    seq = engine.BrickSequence(np.zeros(rays + 1, np.int64), np.zeros(0, np.int32), bricks)
    with pytest.raises(SceneMismatchError):
        engine.render(volume, threshold_tf(150), cam, seq)


def test_cached_rebuild_under_an_equal_classification_renders_exactly(scene):
    volume, tf, cam = scene
    t1, _ = engine.build_lbvh(volume, tf)
    tf2 = engine.TransferFunction(tf.table * np.float32(0.5), tf.domain)
    t2, info = engine.build_lbvh(volume, tf2)
    assert info.cached
    for t, f in ((t1, tf), (t2, tf2)):
        img, _ = engine.render(volume, f, cam, t)
        assert np.array_equal(img, engine.render(volume, f, cam)[0])
    with pytest.raises(SceneMismatchError):
        engine.render(volume, tf2, cam, t1)


def test_accelerator_arrays_are_read_only(scene):
    volume, tf, cam = scene
    tree, _ = engine.build_lbvh(volume, tf, cache=False)
    for array in tree.arrays.values():
        with pytest.raises(ValueError, match="read-only"):
            array[...] = 0
    with pytest.raises(ValueError, match="read-only"):
        tree.bricks.ids[0] = 10**6
    offsets = np.zeros(cam.width * cam.height + 1, np.int64)
    seq = engine.BrickSequence(offsets, np.zeros(0, np.int32), tree.bricks)
    offsets[-1] = 10**9  # the caller's array: the sequence holds its own copy
    assert seq.offsets[-1] == 0
    with pytest.raises(ValueError, match="read-only"):
        seq.offsets[-1] = 10**9


def test_brick_set_ids_are_checked():
    with pytest.raises(ValueError, match="ascending"):
        engine.BrickSet([3, 1], (2, 2, 2), 8, (16, 16, 16))
    with pytest.raises(ValueError, match="ascending"):
        engine.BrickSet([0, 8], (2, 2, 2), 8, (16, 16, 16))


def test_mutating_a_brick_sequence_cannot_crash():
    """Writing into a sequence's arrays (once a SIGSEGV) is refused; run in a subprocess to catch a crash."""
    out = run_python("""
        import numpy as np, engine
        from engine.scenes import blobs, threshold_tf
        vol = engine.Volume(blobs((20, 18, 22)))
        tf = threshold_tf()
        cam = engine.OrthoCamera.fit(vol, 8, 8)
        bricks = vol.classify(tf)
        seq = engine.BrickSequence(np.zeros(65, np.int64), np.zeros(0, np.int32), bricks)
        for array in (seq.offsets, seq.brick_indices, bricks.ids):
            try:
                array[-1:] = 2**30
            except ValueError:
                pass
        engine.render(vol, tf, cam, seq)
        print("survived")
    """)
    assert out.returncode == 0 and "survived" in out.stdout, out.stderr


# --- class 3: threads sharing a Volume ---------------------------------------------------------------------


def test_sixteen_threads_share_one_volume():
    """16 threads build and render with their own transfer functions on one Volume: each result equals
    the serial one (run in a subprocess so an abort or SIGSEGV fails the test)."""
    out = run_python(
        """
        import threading, numpy as np, engine
        from engine.scenes import blobs, threshold_tf
        vol = engine.Volume(blobs((40, 36, 44), count=8), brick_size=8)
        cam = engine.OrthoCamera.fit(vol, 24, 20, (10, 20, 0))
        tfs = [threshold_tf(40 + 10 * i) for i in range(16)]
        expect = []
        for tf in tfs:
            tree, _ = engine.build_lbvh(vol, tf, mode="range", cache=False)
            expect.append((tree.bricks.ids.copy(), engine.render(vol, tf, cam)[0]))
        errors = []
        def work(i):
            try:
                for rep in range(4):
                    tf = tfs[(i + rep) % 16]
                    mode = ("range", "vote")[rep % 2]
                    tree, _ = engine.build_lbvh(vol, tf, mode=mode)
                    img, _ = engine.render(vol, tf, cam, tree)
                    ids, naive = expect[(i + rep) % 16]
                    if mode == "range" and not np.array_equal(tree.bricks.ids, ids):
                        errors.append(f"thread {i}: wrong tree")
                    if not np.array_equal(img, naive):
                        errors.append(f"thread {i}: image differs from naive")
            except Exception as err:
                errors.append(f"thread {i}: {err!r}")
        threads = [threading.Thread(target=work, args=(i,)) for i in range(16)]
        for t in threads: t.start()
        for t in threads: t.join()
        print("errors:", errors)
    """,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr
    assert "errors: []" in out.stdout, out.stdout


def test_threads_on_separate_volumes_run_concurrently():
    volumes = [engine.Volume(blobs((20, 18, 22), seed=s)) for s in range(4)]
    tf = threshold_tf()
    results = [None] * 4

    def work(i):
        tree, _ = engine.build_lbvh(volumes[i], tf)
        results[i] = tree.bricks.ids

    threads = [threading.Thread(target=work, args=(i,)) for i in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for i, v in enumerate(volumes):
        assert np.array_equal(results[i], v.classify(tf).ids)


# --- interruptible renders ---------------------------------------------------------------------------------


def test_banded_render_covers_every_pixel(scene):
    """A small step makes the cpu render run in several bands; every pixel is still marched exactly
    as ray_setup says (naive path, no early termination)."""
    volume, tf, _ = scene
    cam = engine.OrthoCamera.fit(volume, 90, 100, (10, 20, 0))
    cam.pixel_size /= 3  # the volume fills the image: every band has rays that hit
    step = 0.002  # about 17000 samples per ray through this volume: bands of ~3900 pixels, 3 bands
    img, info = engine.render(volume, tf, cam, step=step, ert=None, pixel_stats=True)
    expect = engine.ray_setup(volume, cam, step=step)["samples"]
    assert np.array_equal(info.pixel_stats["samples"], expect)
    assert info.samples == int(expect.sum()) and expect.all() and img[-1, :, 3].any()
