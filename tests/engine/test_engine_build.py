"""build_lbvh: phases, rebuild cache, refit variants, edge cases, thread-count determinism."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import engine
from engine import _backend
from engine.scenes import blobs, dense_tf, threshold_tf
from tests.helpers.scenes import build_brick_lbvh


def test_phases_named_and_timed(backend):
    v = engine.Volume(blobs(), backend=backend)
    tree, info = build_brick_lbvh(v, threshold_tf(), cache=False)
    assert list(info.phases) == list(engine.PHASES)
    assert all(ms >= 0 for ms in info.phases.values())
    assert not info.cached and info.bricks_total == v.brick_count
    assert info.bricks_nonempty == tree.bricks.count == v.classify(threshold_tf()).count


def test_rebuild_cache(backend):
    v = engine.Volume(blobs(), backend=backend)
    tf = threshold_tf(60)
    t1, i1 = build_brick_lbvh(v, tf)
    t2, i2 = build_brick_lbvh(v, tf)
    assert i2.cached and t2 is t1 and list(i2.phases) == ["classify", "cache_check"]
    # A different table with the same non-empty bricks is a cache hit too: the same engine tree,
    # bound to the new transfer function (the old binding stays with t1).
    tf3 = engine.TransferFunction(tf.table * np.float32(0.5), tf.domain)
    t3, i3 = build_brick_lbvh(v, tf3)
    assert i3.cached and t3._core is t1._core and t3.bricks == t1.bricks
    assert t3.scene == engine.scene_key.SceneKey.of(v, tf3, "range") and t1.scene != t3.scene
    t4, i4 = build_brick_lbvh(v, threshold_tf(150))
    assert not i4.cached and t4.bricks.count < t1.bricks.count
    t5, i5 = build_brick_lbvh(v, tf, mode="vote")
    assert not i5.cached
    _, i6 = build_brick_lbvh(v, tf, cache=False)
    assert not i6.cached


def test_refit_variants_agree(backend):
    v = engine.Volume(blobs((50, 41, 37), count=9), backend=backend)
    a, _ = build_brick_lbvh(v, threshold_tf(), refit="bottom_up", cache=False)
    b, _ = build_brick_lbvh(v, threshold_tf(), refit="walk_to_root", cache=False)
    for k in ("lo", "hi", "left", "right", "prims"):
        assert np.array_equal(a.arrays[k], b.arrays[k]), k
    with pytest.raises(ValueError, match="refit"):
        build_brick_lbvh(v, threshold_tf(), refit="top_down")


def test_no_one_and_all_bricks(backend):
    arr = np.zeros((16, 16, 16), np.uint8)
    v = engine.Volume(arr, backend=backend)
    tree, info = build_brick_lbvh(v, threshold_tf())
    assert info.bricks_nonempty == 0 and tree.validate().nodes == 0
    arr[3, 3, 3] = 255
    v = engine.Volume(arr, backend=backend)
    tree, info = build_brick_lbvh(v, threshold_tf())
    assert info.bricks_nonempty == 1 and tree.validate().nodes == 1
    tree, info = build_brick_lbvh(v, dense_tf())
    assert info.bricks_nonempty == 8 and tree.validate().leaves == 8


def test_repeated_builds_identical(backend):
    v = engine.Volume(blobs((60, 50, 40), count=12), backend=backend)
    trees = [build_brick_lbvh(v, threshold_tf(), cache=False)[0] for _ in range(3)]
    for t in trees[1:]:
        for k in ("lo", "hi", "left", "right", "prims"):
            assert np.array_equal(trees[0].arrays[k], t.arrays[k])


DIGEST_SCRIPT = r"""
import hashlib, json, sys
import numpy as np
sys.path.insert(0, sys.argv[1])
import engine
from engine.scenes import blobs, threshold_tf
v = engine.Volume(blobs((48, 40, 44), count=10), spacing=(1, 1.3, 0.7))
tf = threshold_tf()
out = {}
repeats = int(sys.argv[2]) if len(sys.argv) > 2 else 1
for mode in ("range", "vote", "paper"):
    for _ in range(repeats):
        tree, _ = engine.build_lbvh(v, tf, mode=mode, cache=False)
    h = hashlib.sha256()
    for k in ("lo", "hi", "left", "right", "prims"):
        h.update(np.ascontiguousarray(tree.arrays[k]).tobytes())
    cam = engine.PerspectiveCamera.fit(v, 48, 40, (20, 30, 40))
    img, _ = engine.render(v, tf, cam, tree)
    naive, _ = engine.render(v, tf, cam)
    out[mode] = [h.hexdigest(), hashlib.sha256(img.tobytes()).hexdigest(), hashlib.sha256(naive.tobytes()).hexdigest()]
print(json.dumps(out))
"""


def test_identical_with_one_and_two_threads():
    results = []
    for threads in ("1", "2"):
        env = dict(os.environ, OMP_NUM_THREADS=threads)
        proc = subprocess.run(
            [sys.executable, "-c", DIGEST_SCRIPT, str(Path(__file__).parent)],
            env=env,
            capture_output=True,
            text=True,
            check=True,
        )
        results.append(json.loads(proc.stdout))
    assert results[0] == results[1]


def test_oversubscribed_threads_build_and_render():
    """16 OpenMP threads on any machine: Thrust's parallel sort allocates temporaries from several
    threads at once (a race in the scratch allocator crashed here); trees equal the 1-thread ones."""
    results = []
    for threads in ("1", "16"):
        env = dict(os.environ, OMP_NUM_THREADS=threads)
        proc = subprocess.run(
            [sys.executable, "-c", DIGEST_SCRIPT, str(Path(__file__).parent), "8"],
            env=env,
            capture_output=True,
            text=True,
        )
        assert proc.returncode == 0, proc.stderr[-2000:]
        results.append(json.loads(proc.stdout))
    assert results[0] == results[1]


@pytest.mark.parametrize("seed", range(6))
def test_links_equal_karras_split(backend, seed):
    """The built tree's internal links are KarrasSplit's over its sorted Morton codes (the cpu
    backend builds them with its O(n) stack pass, build_cpu.h), for sparse and scattered bricks."""
    rng = np.random.default_rng(seed)
    shape = tuple(int(s) for s in rng.integers(9, 70, 3))
    arr = (
        blobs(shape, count=int(rng.integers(1, 12)), seed=seed)
        if seed % 2
        else rng.integers(0, 256, shape, dtype=np.uint8)
    )
    tf = threshold_tf(50) if seed % 2 else threshold_tf(250)
    for b in (4, 8):
        tree, info = build_brick_lbvh(engine.Volume(arr, brick_size=b, backend=backend), tf, cache=False)
        n = info.bricks_nonempty
        if n < 2:
            continue
        a = tree.arrays
        coords = np.ascontiguousarray(tree.bricks.coords[a["prims"][:n]].astype(np.int32))
        core = _backend.core("cpu")
        keys = core.morton_codes(coords, info.key_bits)
        assert np.all(np.diff(keys.astype(np.uint64)) > 0)
        left, right, _ = core.karras_links(keys, info.key_bits)
        assert np.array_equal(a["left"][: n - 1], left[: n - 1]), (seed, b)
        assert np.array_equal(a["right"][: n - 1], right[: n - 1]), (seed, b)
