"""The cpu backend's chunked build (compaction, radix sort, Karras split, refit on several OpenMP
threads, build_cpu.h) against its one-thread run: identical trees, node for node and box for box,
for 0, 1, 2 and 2^k +- 1 bricks, degenerate volumes, both refit variants and shaped trees."""

from contextlib import contextmanager

import numpy as np
import pytest

import engine
from engine import _backend
from engine.scenes import threshold_tf
from tests.helpers.scenes import build_brick_lbvh

GRID = 16  # bricks per axis of the test volume (brick size 4: 64^3 voxels, 4096 bricks)
COUNTS = [0, 1, 2, 3, 5, 7, 9, 15, 17, 31, 33, 63, 65, 127, 129, 255, 257, 1023, 1025, 2047, 2049, 4095, 4096]
SHAPES = [
    {"leaves": "brick"},
    {"leaves": "brick", "refit": "walk_to_root"},
    {"leaves": "merged"},
    {"leaves": "merged", "width": 8},
]


@contextmanager
def cpu_build(threads: int, parallel: bool):
    """cpu builds on `threads` OpenMP threads; with `parallel`, every primitive runs chunked (from 1 item on)."""
    core = _backend.core("cpu")
    before_threads = core.thread_count()
    before_items = core.set_parallel_min_items(1 if parallel else 1 << 40)
    _backend.set_thread_count("cpu", threads)
    try:
        yield
    finally:
        core.set_parallel_min_items(before_items)
        _backend.set_thread_count("cpu", before_threads)


def volume_with_bricks(count: int, seed: int) -> np.ndarray:
    """A GRID^3-brick uint8 volume in which exactly `count` bricks (chosen with `seed`) hold a bright voxel."""
    rng = np.random.default_rng(seed)
    arr = np.zeros((4 * GRID,) * 3, np.uint8)
    for b in rng.choice(GRID**3, size=count, replace=False):
        z, y, x = np.unravel_index(b, (GRID,) * 3)
        arr[4 * z + rng.integers(1, 3), 4 * y + rng.integers(1, 3), 4 * x + rng.integers(1, 3)] = (
            255  # inside one brick
        )
    return arr


def tree_arrays(arr: np.ndarray, threads: int, parallel: bool, **shape) -> tuple[int, dict]:
    """Non-empty brick count and host arrays of the LBVH of `arr` (brick size 4) built as cpu_build says."""
    vol = engine.Volume(arr, brick_size=4, backend="cpu")
    with cpu_build(threads, parallel):
        tree, info = build_brick_lbvh(vol, threshold_tf(), cache=False, **shape)
    return info.bricks_nonempty, {k: np.array(v) for k, v in tree.arrays.items()}


def assert_same_tree(a: dict, b: dict, label) -> None:
    assert a.keys() == b.keys(), label
    for k in a:
        assert a[k].dtype == b[k].dtype and np.array_equal(a[k], b[k]), (label, k)


@pytest.mark.parametrize("count", COUNTS)
def test_chunked_equals_sequential(count):
    arr = volume_with_bricks(count, seed=count)
    n, sequential = tree_arrays(arr, 1, False)
    assert n == count
    for threads in (2, 3, 7):
        _, chunked = tree_arrays(arr, threads, True)
        assert_same_tree(sequential, chunked, (count, threads))


@pytest.mark.parametrize("shape", SHAPES, ids=lambda s: "-".join(f"{k}={v}" for k, v in s.items()) or "binary")
@pytest.mark.parametrize("count", [2, 33, 1025])
def test_chunked_equals_sequential_shapes(count, shape):
    arr = volume_with_bricks(count, seed=1000 + count)
    _, sequential = tree_arrays(arr, 1, False, **shape)
    _, chunked = tree_arrays(arr, 4, True, **shape)
    assert_same_tree(sequential, chunked, (count, shape))


DEGENERATE = {
    "row": (4, 4, 4 * 300),  # one row of 300 bricks: consecutive Morton codes along x
    "column": (4 * 257, 4, 4),  # 257 bricks along z, the codes' highest bits only
    "plane": (4, 4 * 40, 4 * 33),  # one brick thick
}


@pytest.mark.parametrize("name", sorted(DEGENERATE))
def test_chunked_equals_sequential_degenerate(name):
    arr = np.full(DEGENERATE[name], 255, np.uint8)
    n, sequential = tree_arrays(arr, 1, False)
    assert n == int(np.prod(np.array(DEGENERATE[name]) // 4))
    for threads in (2, 5):
        _, chunked = tree_arrays(arr, threads, True)
        assert_same_tree(sequential, chunked, (name, threads))


def test_chunked_links_equal_karras_split():
    """The chunked split's links are KarrasSplit's (the per-node reference of karras.h)."""
    arr = volume_with_bricks(1025, seed=7)
    vol = engine.Volume(arr, brick_size=4, backend="cpu")
    with cpu_build(3, True):
        tree, info = build_brick_lbvh(vol, threshold_tf(), cache=False)
    n, a = info.bricks_nonempty, tree.arrays
    core = _backend.core("cpu")
    keys = core.morton_codes(np.ascontiguousarray(tree.bricks.coords[a["prims"][:n]].astype(np.int32)), info.key_bits)
    left, right, parent = core.karras_links(keys, info.key_bits)
    assert np.array_equal(a["left"][: n - 1], left[: n - 1]) and np.array_equal(a["right"][: n - 1], right[: n - 1])


@pytest.mark.parametrize("count", [40, 3000])
def test_both_cpu_sorts_give_morton_order(count):
    """A 64^3-brick grid (2^18 Morton codes) with `count` bricks: 40 take the radix sort (the key
    space is too sparse for the rank sort's bitmap, build_cpu.h rank_sort_fits), 3000 the rank
    sort. Either way the leaves hold every brick once in strictly ascending Morton order, the
    links are KarrasSplit's, and chunked builds equal the sequential one."""
    rng = np.random.default_rng(count)
    grid = 64
    arr = np.zeros((4 * grid,) * 3, np.uint8)
    lit = rng.choice(grid**3, size=count, replace=False)
    z, y, x = np.unravel_index(lit, (grid,) * 3)
    arr[4 * z + 1, 4 * y + 2, 4 * x + 1] = 255
    n, sequential = tree_arrays(arr, 1, False)
    assert n == count
    for threads in (2, 3):
        _, chunked = tree_arrays(arr, threads, True)
        assert_same_tree(sequential, chunked, (count, threads))
    vol = engine.Volume(arr, brick_size=4, backend="cpu")
    tree, info = build_brick_lbvh(vol, threshold_tf(), cache=False)
    a = tree.arrays
    assert np.array_equal(np.sort(a["prims"][:n]), np.arange(n))
    core = _backend.core("cpu")
    keys = core.morton_codes(np.ascontiguousarray(tree.bricks.coords[a["prims"][:n]].astype(np.int32)), info.key_bits)
    assert np.all(np.diff(keys.astype(np.uint64)) > 0)
    left, right, _ = core.karras_links(keys, info.key_bits)
    assert np.array_equal(a["left"][: n - 1], left[: n - 1]) and np.array_equal(a["right"][: n - 1], right[: n - 1])
