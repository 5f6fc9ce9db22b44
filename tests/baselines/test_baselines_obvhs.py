"""obvhs baseline: the Rust binary's formats and presets, the import into the engine's Tree, and its checks."""

from __future__ import annotations

import struct

import numpy as np
import pytest

from baselines import obvhs

engine = pytest.importorskip("engine")

BRICK = 8


def brick_set(count: int, seed: int, brick_dims=(9, 5, 7), dims=(70, 33, 50)):
    """An engine BrickSet of ``count`` distinct bricks of a grid, chosen with a fixed seed."""
    rng = np.random.default_rng(seed)
    total = int(np.prod(brick_dims))
    ids = np.sort(rng.choice(total, size=count, replace=False)).astype(np.int32)
    return engine.BrickSet(ids, brick_dims, BRICK, dims)


@pytest.fixture(scope="module")
def binary():
    return obvhs.ensure_binary()


def test_binary_builds_and_lists_the_presets(binary):
    assert binary.is_file()
    report = obvhs._run_binary(["presets"])
    assert tuple(report) == obvhs.PRESETS
    assert report["fastest"]["max_prims_per_leaf"] == 1
    assert report["medium"]["max_prims_per_leaf"] == 8


# ids are prefixed: a bare "slow" id would read as the `slow` marker keyword
@pytest.mark.parametrize("preset", obvhs.PRESETS, ids=lambda p: f"preset-{p}")
@pytest.mark.parametrize("count", [0, 1, 2, 3, 7, 9, 31, 33, 65, 315])
def test_every_preset_gives_a_valid_tree(binary, preset, count):
    bricks = brick_set(count, seed=count)
    result = obvhs.build(bricks, preset)
    stats = result.tree.validate()
    assert stats.bricks == count
    assert stats.nodes == result.report["nodes"] == result.tree.node_count
    assert result.report["prims"] == count
    if count:
        assert np.array_equal(np.sort(result.tree.arrays["prims"]), np.arange(count))
        assert stats.nodes <= 2 * count - 1
    else:
        assert stats.nodes == 0
    assert result.timings_ms["builder"] >= 0
    assert set(result.timings_ms) == {"builder", "write_boxes", "process", "read_tree", "convert", "import"}


@pytest.mark.parametrize("count", [1, 2, 17, 64])
def test_one_brick_per_leaf_when_forced(binary, count):
    bricks = brick_set(count, seed=1)
    result = obvhs.build(bricks, "medium", max_prims_per_leaf=1)
    stats = result.tree.validate()
    assert stats.leaves == count and stats.nodes == 2 * count - 1
    right = result.tree.arrays["right"]
    assert np.all(right[right < 0] == -1)


def test_leaf_boxes_are_the_union_of_their_bricks(binary):
    bricks = brick_set(120, seed=4)
    lo, hi = bricks.boxes()
    t = obvhs.build(bricks, "slow").tree.arrays
    for node in np.nonzero(t["right"] < 0)[0]:
        members = t["prims"][t["left"][node] : t["left"][node] - t["right"][node]]
        assert np.array_equal(t["lo"][node], lo[members].min(axis=0))
        assert np.array_equal(t["hi"][node], hi[members].max(axis=0))


def test_repeats_report_every_run_and_their_median(binary):
    bricks = brick_set(200, seed=2)
    result = obvhs.build(bricks, "fast", repeats=5)
    runs = result.report["build_ms_runs"]
    assert len(runs) == 5
    assert result.timings_ms["builder"] == pytest.approx(float(np.median(runs)))


def test_tree_file_round_trip(tmp_path):
    nodes = np.zeros(3, dtype=obvhs._NODE_DTYPE)
    nodes["min"] = [[0, 0, 0], [0, 0, 0], [8, 0, 0]]
    nodes["max"] = [[16, 8, 8], [8, 8, 8], [16, 8, 8]]
    nodes["prim_count"] = [0, 1, 1]
    nodes["first_index"] = [1, 0, 1]
    path = tmp_path / "tree.bin"
    path.write_bytes(b"BVHT" + struct.pack("<III", 1, 3, 2) + nodes.tobytes() + np.array([1, 0], "<u4").tobytes())
    read = obvhs.read_tree(path)
    arrays = obvhs.to_tree_arrays(read)
    assert arrays["left"].tolist() == [1, 0, 1]
    assert arrays["right"].tolist() == [2, -1, -1]
    assert arrays["prims"].tolist() == [1, 0]
    path.write_bytes(b"BVHT" + struct.pack("<III", 2, 0, 0))
    with pytest.raises(ValueError, match="version"):
        obvhs.read_tree(path)
    path.write_bytes(b"BVHT" + struct.pack("<III", 1, 3, 2))
    with pytest.raises(ValueError, match="bytes"):
        obvhs.read_tree(path)


def test_binary_rejects_bad_input(binary, tmp_path):
    boxes = tmp_path / "boxes.bin"
    obvhs.write_boxes(boxes, np.array([[1, 1, 1]]), np.array([[0, 2, 2]]))
    with pytest.raises(RuntimeError, match="lo > hi"):
        obvhs._run_binary(["build", "--boxes", str(boxes), "--preset", "fast"])
    boxes.write_bytes(b"XXXX" + struct.pack("<II", 1, 0))
    with pytest.raises(RuntimeError, match="magic"):
        obvhs._run_binary(["build", "--boxes", str(boxes), "--preset", "fast"])
    obvhs.write_boxes(boxes, np.zeros((1, 3)), np.ones((1, 3)))
    with pytest.raises(RuntimeError, match="unknown preset"):
        obvhs._run_binary(["build", "--boxes", str(boxes), "--preset", "quick"])
    with pytest.raises(ValueError, match="unknown obvhs preset"):
        obvhs.build(brick_set(1, seed=0), "quick")


def corrupt(arrays: dict, name: str, index: int, value) -> dict:
    """A copy of tree arrays with ``arrays[name][index] = value``."""
    fields = {k: np.array(v, copy=True) for k, v in arrays.items() if k in ("lo", "hi", "left", "right", "prims")}
    fields[name][index] = value
    return fields


def test_malformed_trees_are_rejected_before_render(binary):
    bricks = brick_set(40, seed=9)
    good = obvhs.build(bricks, "medium", max_prims_per_leaf=1).tree.arrays
    lo, left, right, prims = good["lo"], good["left"], good["right"], good["prims"]
    inner = np.nonzero(right >= 0)[0]
    leaves = np.nonzero(right < 0)[0]
    deepest_inner = int(inner[-1])
    child = int(left[0])
    cases = [
        ("child out of range", corrupt(good, "left", 0, left.size + 5), "out of range"),
        ("box does not contain its child", corrupt(good, "lo", 0, lo[0] + 1), "does not contain"),
        ("leaf box does not contain its brick", corrupt(good, "hi", int(leaves[0]), lo[leaves[0]]), "does not contain"),
        (
            "brick listed twice, another missing",
            corrupt(good, "prims", int(left[leaves[1]]), prims[left[leaves[0]]]),
            "missing|more than once",
        ),
        ("brick index outside the set", corrupt(good, "prims", 0, bricks.count), "outside"),
        ("shared child", corrupt(good, "right", deepest_inner, int(left[deepest_inner])), "more than once"),
        ("cycle back to the root's child", corrupt(good, "left", deepest_inner, child), "more than once|cycle"),
    ]
    for _what, arrays, message in cases:
        with pytest.raises(ValueError, match=message):
            engine.Tree.from_arrays(**arrays, bricks=bricks)
    with pytest.raises(ValueError, match="empty tree"):
        engine.Tree.from_arrays(
            np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), np.zeros(0), np.zeros(0), bricks=bricks
        )


def test_sibling_overlap_measure():
    # root with two overlapping leaves (bricks (0,0,0) and (1,0,0), the second leaf's box widened to x = 4),
    # and one with a separable pair
    bricks = engine.BrickSet([0, 1], (2, 1, 1), BRICK, (16, 8, 8))
    lo = np.array([[0, 0, 0], [0, 0, 0], [4, 0, 0]], np.float32)
    hi = np.array([[16, 8, 8], [8, 8, 8], [16, 8, 8]], np.float32)
    left, right, prims = np.array([1, 0, 1]), np.array([2, -1, -1]), np.array([0, 1])
    got = engine.Tree.from_arrays(lo, hi, left, right, prims, bricks=bricks).stats
    assert got.overlapping_siblings == 1 and got.overlapping_fraction == 1.0
    assert got.overlap_volume_fraction == pytest.approx(4 / 8)
    lo2 = lo.copy()
    lo2[2, 0] = 8
    assert engine.Tree.from_arrays(lo2, hi, left, right, prims, bricks=bricks).stats.overlapping_siblings == 0


def slab_hits(origin, direction, tmax, lo, hi):
    """obvhs's any-hit rule in float64: a box counts when its entry t < tmax and its exit t >= max(entry, 0)."""
    o = origin[:, None, :].astype(np.float64)
    d = direction[:, None, :].astype(np.float64)
    t1 = (lo[None].astype(np.float64) - o) / d
    t2 = (hi[None].astype(np.float64) - o) / d
    near = np.minimum(t1, t2).max(axis=2)
    far = np.maximum(t1, t2).min(axis=2)
    return np.count_nonzero((far >= near) & (far >= 0) & (near < tmax[:, None]), axis=1)


@pytest.mark.parametrize("preset", ["fastest", "medium", "slow"], ids=lambda p: f"preset-{p}")
def test_any_hit_traversal_counts_every_box_on_the_ray(binary, preset):
    rng = np.random.default_rng(5)
    bricks = brick_set(150, seed=6)
    lo, hi = bricks.boxes()
    count = 2000
    origin = rng.uniform(-5, 75, (count, 3)).astype(np.float32)
    direction = rng.normal(size=(count, 3))
    direction[np.abs(direction) < 0.05] = 0.05
    direction = (direction / np.linalg.norm(direction, axis=1, keepdims=True)).astype(np.float32)
    tmax = rng.uniform(1, 120, count).astype(np.float32)
    result = obvhs.traverse_any_hit(lo, hi, origin, direction, tmax, preset=preset, repeats=2, threads=3)
    assert result.report["rays"] == count and result.report["threads"] == 3
    assert result.traverse_ms >= 0 and len(result.report["traverse_ms_runs"]) == 2
    want = slab_hits(origin, direction, tmax, lo, hi)
    assert want.sum() > 0
    assert np.array_equal(result.hits, want)
    assert result.report["hits"] == int(want.sum())


def test_missing_cargo_is_a_clear_error(monkeypatch, tmp_path):
    monkeypatch.setattr(obvhs.shutil, "which", lambda name: None)
    monkeypatch.setattr(obvhs.Path, "home", staticmethod(lambda: tmp_path))
    with pytest.raises(RuntimeError, match="needs cargo"):
        obvhs.ensure_binary(rebuild=True)


def test_prebuilt_binary_from_the_environment(monkeypatch, tmp_path, binary):
    monkeypatch.setenv("BVHBENCH_OBVHS_BINARY", str(binary))
    assert obvhs.ensure_binary() == binary
    monkeypatch.setenv("BVHBENCH_OBVHS_BINARY", str(tmp_path / "absent"))
    with pytest.raises(RuntimeError, match="not a file"):
        obvhs.ensure_binary()
