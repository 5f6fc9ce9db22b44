"""Tree shapes (engine/include/bvh/build/shape.h): merged leaves, depth-first order and wide nodes validate,
render bit-identically to naive marching at degenerate and 2^k+-1 brick counts, need fewer node
fetches than the binary tree, and `validate()` rejects broken wide trees."""

import numpy as np
import pytest

import engine
from engine.scenes import blobs, threshold_tf
from tests.helpers.images import assert_images_equal
from tests.helpers.scenes import TEST_COST_WEIGHTS

SHAPE_OPTIONS = [
    dict(leaves="brick"),
    dict(leaves="merged"),
    dict(leaves="brick", width=4),
    dict(leaves="brick", width=8),
    dict(leaves="merged", width=4),
    dict(leaves="merged", width=8),
    dict(leaves="merged", width=8, min_fill=0.5),
    dict(leaves="cost", width=8),
    dict(leaves="cost"),
    dict(leaves="merged", min_fill=0.25),
]
TF = threshold_tf(60)


def brick_row(count: int, gap: int = 0) -> np.ndarray:
    """uint8 volume of `count` filled 8^3 bricks in a row along x, `gap` empty bricks apart."""
    nx = max(8 * (count + (count - 1) * gap), 8)
    arr = np.zeros((8, 8, nx), np.uint8)
    for b in range(count):
        x0 = 8 * b * (gap + 1)
        arr[:, :, x0 : x0 + 8] = 200
    return arr


def views(volume):
    return [
        engine.OrthoCamera.fit(volume, 40, 24, (0, 0, 0)),
        engine.OrthoCamera.fit(volume, 40, 40, (35, 20, 10)),
        engine.PerspectiveCamera.fit(volume, 32, 32, (-30, 140, 60)),
    ]


@pytest.mark.parametrize("count", [0, 1, 2, 7, 9, 15, 17])
def test_brick_counts(backend, count):
    """0, 1, 2 and 2^k+-1 filled bricks, touching (one exact box) and apart (gaps of 3 bricks,
    the middle one empty)."""
    for gap in (0, 3):
        arr = brick_row(count, gap) if count else np.zeros((8, 8, 24), np.uint8)
        volume = engine.Volume(arr, backend=backend)
        cams = views(volume)
        naive = [engine.render(volume, TF, c)[0] for c in cams]
        for opts in SHAPE_OPTIONS:
            tree, info = engine.build_lbvh(volume, TF, **opts)
            stats = tree.validate()
            assert stats.bricks == info.bricks_nonempty
            if count and gap == 0 and opts.get("leaves") in ("merged", "cost"):
                assert stats.merged_leaves == (count > 1), (count, opts)
                assert (stats.wide_leaves if stats.width > 2 else stats.leaves) == 1, (count, opts)
            for cam, ref in zip(cams, naive):
                img, ri = engine.render(volume, TF, cam, tree, path="bvh")
                assert_images_equal(img, ref, f"{backend}-row{count}-gap{gap}-{tree.builder}")


def test_merged_leaves_follow_fill(backend):
    """A full 2x2x2 block of bricks is one leaf. Two filled bricks four apart make bricks
    {0, 1, 3, 4} of a row of five non-empty (the apron reaches the neighbours): at min_fill 1
    the exact boxes {0, 1}, {3}, {4} stay apart; at min_fill 0.8 the root (4/5 full) is one leaf."""
    block = engine.Volume(np.full((16, 16, 16), 200, np.uint8), backend=backend)
    tree, _ = engine.build_lbvh(block, TF, leaves="merged")
    assert tree.validate().leaves == 1 and tree.arrays["right"][0] == -8
    row = engine.Volume(brick_row(2, gap=3), backend=backend)
    assert row.classify(TF).ids.tolist() == [0, 1, 3, 4]
    exact, _ = engine.build_lbvh(row, TF, leaves="merged")
    loose, _ = engine.build_lbvh(row, TF, leaves="merged", min_fill=0.8)
    assert exact.validate().leaves == 3 and exact.validate().merged_leaves == 1
    assert loose.validate().leaves == 1
    cam = engine.OrthoCamera.fit(row, 48, 24, (30, 45, 0))
    naive, ni = engine.render(row, TF, cam)
    for t in (exact, loose):
        img, info = engine.render(row, TF, cam, t, path="bvh")
        assert_images_equal(img, naive, f"{backend}-row-{t.builder}")
    # The loose leaf jumps over its empty brick (brick_occupancy.h) instead of sampling it.
    li, ei = engine.render(row, TF, cam, loose, path="bvh")[1], engine.render(row, TF, cam, exact, path="bvh")[1]
    assert li.skips > 0 and ei.skips == 0 and li.samples <= ei.samples


@pytest.mark.parametrize(
    "opts",
    [dict(leaves="merged"), dict(leaves="merged", min_fill=0.5), dict(leaves="cost", cost_weights=TEST_COST_WEIGHTS)],
    ids=["merged", "merged0.5", "cost"],
)
def test_binary_shapes_are_in_depth_first_order(backend, opts):
    """A shaped binary tree lists its nodes in pre-order: a stack walk from the root (left child
    first) meets node 0, 1, 2, ... in turn, and every node is met once; the leaves' prim ranges
    follow each other in the same order. Cost leaves are weighed by TEST_COST_WEIGHTS, which give
    a tree of several leaves here on every backend (a backend's own weights may merge it into one)."""
    volume, tf = sparse_scene(backend)
    tree, _ = engine.build_lbvh(volume, tf, **opts)
    left, right = tree.arrays["left"], tree.arrays["right"]
    n = len(left)
    assert n == tree.validate().nodes and n >= 3
    order, stack, next_prim = [], [0], 0
    while stack:
        x = stack.pop()
        order.append(x)
        if right[x] < 0:
            assert left[x] == next_prim
            next_prim += -right[x]
        else:
            assert left[x] == x + 1
            stack += [right[x], left[x]]
    assert order == list(range(n))
    assert next_prim == len(tree.arrays["prims"])


def test_cost_leaves_merge_where_jumps_pay(backend):
    """Cost leaves merge exact boxes always, and a box with empty bricks where jumping over them
    costs less than traversing its children: under TEST_COST_WEIGHTS the row {0, 1, 3, 4} (one
    empty brick) is one leaf; two bricks at opposite corners of a 16^3-brick volume (a ray through
    the box would jump over some 16 empty bricks, while few rays hit either child) stay two leaves.
    (A backend's own weights may decide the row otherwise: CUDA's of 2026-12-20 price a node at 0,
    and two leaves that 0.89 of the rays through their parent enter cost less than one.) Images
    never change, under the given weights or the backend's."""
    row = engine.Volume(brick_row(2, gap=3), backend=backend)
    corners = np.zeros((128, 128, 128), np.uint8)
    corners[:8, :8, :8] = corners[-8:, -8:, -8:] = 200
    corners = engine.Volume(corners, backend=backend)
    for volume, leaves in ((row, 1), (corners, 2)):
        tree, _ = engine.build_lbvh(volume, TF, leaves="cost", cost_weights=TEST_COST_WEIGHTS)
        assert tree.validate().leaves == leaves
        own, _ = engine.build_lbvh(volume, TF, leaves="cost")
        cam = engine.OrthoCamera.fit(volume, 48, 24, (30, 45, 0))
        naive, _ = engine.render(volume, TF, cam)
        for t, weights in ((tree, "test"), (own, "own")):
            assert np.array_equal(t.occupancy, engine.tree.brick_occupancy(t.bricks))
            img = engine.render(volume, TF, cam, t, path="bvh")[0]
            assert_images_equal(img, naive, f"{backend}-cost-{leaves}-{weights}")


def test_cost_leaves_default_to_the_backends_weights(backend):
    """A cost-leaf build given no weights weighs by its backend's (engine.default_cost_weights, path_cost.h):
    the same tree as one given those weights, and BuildInfo names them; other weights give another tree, and
    the rebuild cache tells weights apart. Weights are checked."""
    volume, tf = sparse_scene(backend)
    own = engine.default_cost_weights(backend)
    default, info = engine.build_lbvh(volume, tf, leaves="cost", cache=False)
    given, given_info = engine.build_lbvh(volume, tf, leaves="cost", cost_weights=own, cache=False)
    assert info.cost_weights == given_info.cost_weights == own
    for key in ("left", "right", "lo", "hi", "prims"):
        assert np.array_equal(default.arrays[key], given.arrays[key]), key
    one_leaf = engine.CostWeights(leaf=own.leaf, node=own.node, skip=0.0)  # jumps free: the whole tree is a leaf
    assert engine.build_lbvh(volume, tf, leaves="cost", cost_weights=one_leaf, cache=False)[0].validate().nodes == 1
    assert default.validate().nodes > 1  # this scene's 72 of 720 bricks: a real tree under both backends' weights
    first, _ = engine.build_lbvh(volume, tf, leaves="cost", cost_weights=TEST_COST_WEIGHTS)
    again, again_info = engine.build_lbvh(volume, tf, leaves="cost", cost_weights=TEST_COST_WEIGHTS)
    assert again_info.cached and again is first
    other, other_info = engine.build_lbvh(volume, tf, leaves="cost", cost_weights=one_leaf)
    assert not other_info.cached and other.validate().nodes == 1
    assert engine.build_lbvh(volume, tf, leaves="merged")[1].cost_weights is None
    with pytest.raises(ValueError, match="cost leaves only"):
        engine.build_lbvh(volume, tf, leaves="merged", cost_weights=own)
    with pytest.raises(TypeError, match="CostWeights"):
        engine.build_lbvh(volume, tf, leaves="cost", cost_weights=(0.0, 1.0, 1.0))
    for bad in (-1.0, float("nan"), float("inf"), True, "1"):
        with pytest.raises(ValueError, match="cost weight"):
            engine.CostWeights(leaf=bad, node=1.0, skip=1.0)


@pytest.mark.gpu
def test_cuda_cost_tree_is_the_cpu_tree_under_cudas_weights():
    """The CUDA default cost tree is the tree the CPU builds when given CUDA's weights: so a CPU machine can
    tell which cost trees a GPU will build (reports/gpu_notes.md predicts them so)."""
    if "cuda" not in engine.available_backends():
        pytest.skip("no CUDA backend/GPU here")
    cuda_weights = engine.default_cost_weights("cuda")
    assert cuda_weights != engine.default_cost_weights("cpu")  # per backend by design (path_cost.h)
    (cuda_volume, tf), (cpu_volume, _) = sparse_scene("cuda"), sparse_scene("cpu")
    for width in (2, 8):
        cuda_tree, _ = engine.build_lbvh(cuda_volume, tf, leaves="cost", width=width)
        cpu_tree, _ = engine.build_lbvh(cpu_volume, tf, leaves="cost", width=width, cost_weights=cuda_weights)
        for key in ("left", "right", "lo", "hi", "prims"):
            assert np.array_equal(cuda_tree.arrays[key], cpu_tree.arrays[key]), (width, key)
        if width > 2:
            assert np.array_equal(cuda_tree.wide.records, cpu_tree.wide.records)


def sparse_scene(backend="cpu"):
    volume = engine.Volume(blobs((64, 72, 80), count=10, radius=3.5, seed=7), backend=backend)
    return volume, threshold_tf(90)


def test_wide_trees_need_fewer_fetches(backend):
    """Deterministic counters: wide nodes fetch fewer records; merged leaves enter fewer leaves."""
    volume, tf = sparse_scene(backend)
    cam = engine.OrthoCamera.fit(volume, 64, 64, (20, 30, 0))
    per_ray = {}
    for opts in SHAPE_OPTIONS[:6]:
        tree, _ = engine.build_lbvh(volume, tf, **opts)
        _, info = engine.render(volume, tf, cam, tree, path="bvh")
        per_ray[tree.layout.shape] = info.per_ray()
    binary = per_ray["binary"]
    for name, pr in per_ray.items():
        assert pr["samples"] == binary["samples"], name  # exact merging adds no samples
        if "wide" in name:
            assert pr["fetches"] < binary["fetches"] / 2, (name, pr, binary)
        if "merged" in name:
            assert pr["leaves"] <= binary["leaves"], (name, pr, binary)


def test_shape_options_and_cache(backend):
    volume, tf = sparse_scene(backend)
    with pytest.raises(ValueError, match="width"):
        engine.build_lbvh(volume, tf, width=3)
    with pytest.raises(ValueError, match="leaf shape"):
        engine.build_lbvh(volume, tf, leaves="octree")
    with pytest.raises(ValueError, match="min_fill"):
        engine.build_lbvh(volume, tf, leaves="merged", min_fill=0)
    with pytest.raises(ValueError, match="merged leaves only"):
        engine.build_lbvh(volume, tf, leaves="brick", min_fill=0.5)
    a, ia = engine.build_lbvh(volume, tf, leaves="brick", width=8)
    b, ib = engine.build_lbvh(volume, tf, leaves="brick", width=8)
    assert not ia.cached and ib.cached and b is a and ib.shape == "wide8"
    c, ic = engine.build_lbvh(volume, tf, leaves="brick", width=4)
    assert not ic.cached and c.width == 4 and ic.phases["shape"] > 0
    d, idd = engine.build_lbvh(volume, tf, leaves="brick")
    assert d.width == 2 and idd.phases["shape"] == 0.0 and list(idd.phases) == list(engine.PHASES)
    e, ie = engine.build_lbvh(volume, tf)  # the default shape: merged exact boxes, binary
    assert not ie.cached and ie.shape == "merged" and e.width == 2 and ie.phases["shape"] > 0


def test_wide_tree_survives_upload(backend):
    """A wide tree copied to a backend through its host arrays renders the same image."""
    volume, tf = sparse_scene(backend)
    tree, _ = engine.build_lbvh(volume, tf, leaves="merged", width=8)
    copy = engine.Tree(tree._upload(backend), backend, tree.bricks, builder="copy")
    assert copy.width == 8 and np.array_equal(copy.wide.records, tree.wide.records)
    cam = engine.OrthoCamera.fit(volume, 48, 48, (10, 70, 5))
    a, ia = engine.render(volume, tf, cam, tree, path="bvh")
    b, ib = engine.render(volume, tf, cam, copy, path="bvh")
    assert_images_equal(b, a, f"{backend}-wide-upload")
    assert (ia.fetches, ia.box_tests, ia.leaves) == (ib.fetches, ib.box_tests, ib.leaves)


def broken_copy(tree, edit):
    """A Tree over the same core whose host wide copy is edited by `edit(records, leaves)`."""
    wide = tree.wide
    records, leaves = wide.records.copy(), wide.leaves.copy()
    edit(records, leaves)
    t = engine.Tree(tree._core, tree.backend, tree.bricks, builder="broken")
    t._wide = engine.tree.WideTree(wide.width, records, leaves)
    return t


def test_wide_sah_cost_counts_the_wide_nodes_entered():
    """Collapsing a binary tree into wide nodes keeps its leaves and drops internal boxes, so the wide SAH cost
    (the binary measure over wide nodes and leaf slots) is positive and below the binary tree's."""
    volume, tf = sparse_scene()
    binary = engine.build_lbvh(volume, tf, leaves="brick")[0].validate()
    wide = engine.build_lbvh(volume, tf, leaves="brick", width=8)[0].validate()
    assert binary.wide_sah_cost == 0.0 and 0.0 < wide.wide_sah_cost < binary.sah_cost
    assert wide.wide_leaves == binary.leaves and 0 < wide.wide_max_depth < binary.max_depth


def test_validate_rejects_broken_wide_trees():
    volume, tf = sparse_scene()
    tree, _ = engine.build_lbvh(volume, tf, width=8)
    stats = tree.validate()
    assert stats.width == 8 and stats.wide_nodes > 1 and 2 < stats.mean_children <= 8

    def reverse_order(records, leaves):
        i = int(np.nonzero(records["count"] >= 3)[0][0])
        k = int(records["count"][i])
        order = engine.tree.WideTree(8, records, leaves).order()[i, 0, :k][::-1]
        packed = sum(int(s) << (3 * p) for p, s in enumerate(order))
        records["order"][i, 0] = [(packed >> (8 * b)) & 0xFF for b in range(3)]

    def drop_brick(records, leaves):
        i, s = (int(v[0]) for v in np.nonzero(leaves[..., 1] > 0))
        leaves[i, s, 1] = 0

    def zero_count(records, leaves):
        records["count"][0] = 0

    def shrink_box(records, leaves):
        i = int(np.nonzero(records["internal_mask"])[0][0])
        s = int(np.nonzero([(records["internal_mask"][i] >> k) & 1 for k in range(8)])[0][0])
        records["hi"][i, 0, s] = records["lo"][i, 0, s]

    for edit, match in (
        (reverse_order, "separating plane|permutation"),
        (drop_brick, "prim range|exactly once"),
        (zero_count, "child count"),
        (shrink_box, "empty|contain"),
    ):
        with pytest.raises(ValueError, match=match):
            broken_copy(tree, edit).validate()
