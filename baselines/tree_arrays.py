"""The engine's common tree as plain numpy arrays, with a structural check and tree statistics.

Layout (the one ``engine.Tree.from_arrays`` takes): M nodes, node 0 is the root, boxes in
voxel space.

- ``lo``, ``hi``: (M, 3) float32 node boxes;
- internal node i: ``left[i]``, ``right[i]`` are its child node indices;
- leaf node i: ``right[i] < 0`` and it holds bricks ``prims[left[i] : left[i] - right[i]]``;
- ``prims``: (P,) int32 indices into the BrickSet's coords.

An empty brick set is the tree with zero nodes. ``check_tree`` rejects malformed input (index
out of range, a node reached twice or a cycle, a box that does not contain its children or
its bricks, a brick missing or listed twice) with ``ValueError`` before anything renders it,
and returns the statistics, including how often sibling boxes overlap: the engine's
near-child-first stack traversal is exact when every internal node's two children are
separated by an axis-aligned plane (one child's hi <= the other's lo on some axis).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# SAH constants of ``sah_cost``: one traversal step per internal node, one brick test per brick.
SAH_TRAVERSAL_COST = 1.0
SAH_BRICK_COST = 1.0


@dataclass(frozen=True)
class TreeArrays:
    """A tree in the engine's common array layout (see the module docstring)."""

    lo: np.ndarray
    hi: np.ndarray
    left: np.ndarray
    right: np.ndarray
    prims: np.ndarray

    @property
    def node_count(self) -> int:
        """Number of nodes M."""
        return int(self.left.shape[0])

    @staticmethod
    def empty() -> "TreeArrays":
        """The tree of an empty brick set (zero nodes)."""
        return TreeArrays(
            lo=np.zeros((0, 3), np.float32),
            hi=np.zeros((0, 3), np.float32),
            left=np.zeros(0, np.int32),
            right=np.zeros(0, np.int32),
            prims=np.zeros(0, np.int32),
        )

    def to_engine(self, bricks, backend: str = "cpu"):
        """Return ``engine.Tree.from_arrays(...)`` of these arrays over the engine BrickSet ``bricks``."""
        import engine

        return engine.Tree.from_arrays(
            self.lo, self.hi, self.left, self.right, self.prims, bricks=bricks, backend=backend
        )


def _half_area(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    ext = np.maximum(hi.astype(np.float64) - lo.astype(np.float64), 0.0)
    return ext[..., 0] * ext[..., 1] + ext[..., 1] * ext[..., 2] + ext[..., 2] * ext[..., 0]


def _box_volume(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    return np.prod(np.maximum(hi.astype(np.float64) - lo.astype(np.float64), 0.0), axis=-1)


def check_tree(tree: TreeArrays, brick_lo: np.ndarray, brick_hi: np.ndarray) -> dict:
    """Validate ``tree`` over bricks with boxes [brick_lo, brick_hi]; return its statistics.

    Raises ValueError naming the first problem found. Statistics: nodes, leaves, depth (max,
    root = 0), depth_histogram (leaves per depth), bricks_per_leaf (max), sah_cost (relative
    to the root's surface area, constants above), overlapping_siblings (internal nodes whose
    children no axis-aligned plane separates), overlapping_fraction (of internal nodes) and
    overlap_volume_fraction (mean, over overlapping nodes, of the children's intersection
    volume over the smaller child's volume).
    """
    lo = np.asarray(tree.lo)
    hi = np.asarray(tree.hi)
    left = np.asarray(tree.left).astype(np.int64)
    right = np.asarray(tree.right).astype(np.int64)
    prims = np.asarray(tree.prims).astype(np.int64)
    brick_lo = np.asarray(brick_lo, dtype=np.float32).reshape(-1, 3)
    brick_hi = np.asarray(brick_hi, dtype=np.float32).reshape(-1, 3)
    m = left.shape[0]
    n = brick_lo.shape[0]
    if lo.shape != (m, 3) or hi.shape != (m, 3) or right.shape != (m,):
        raise ValueError(f"node arrays disagree: lo {lo.shape}, hi {hi.shape}, left {left.shape}, right {right.shape}")
    if m == 0:
        if n or prims.size:
            raise ValueError(f"a tree without nodes cannot hold {n} bricks")
        return _stats(0, 0, 0, np.zeros(0, np.int64), 0, 0.0, 0, 0.0)
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        raise ValueError("a node box is not finite")
    if np.any(lo > hi):
        raise ValueError(f"node {int(np.nonzero(np.any(lo > hi, axis=1))[0][0])} has lo > hi")
    leaf = right < 0
    count = np.where(leaf, -right, 0)
    inner = np.nonzero(~leaf)[0]
    leaves = np.nonzero(leaf)[0]
    for name, idx in (("left", left[inner]), ("right", right[inner])):
        bad = (idx < 0) | (idx >= m)
        if np.any(bad):
            node = int(inner[np.nonzero(bad)[0][0]])
            raise ValueError(f"internal node {node}: {name} child {int(idx[np.nonzero(bad)[0][0]])} out of range [0, {m})")
    bad = (left[leaves] < 0) | (left[leaves] + count[leaves] > prims.shape[0])
    if np.any(bad):
        node = int(leaves[np.nonzero(bad)[0][0]])
        raise ValueError(f"leaf {node}: brick range [{left[node]}, {left[node] + count[node]}) outside prims[0:{prims.shape[0]}]")
    if prims.size and (prims.min() < 0 or prims.max() >= n):
        raise ValueError(f"a prims entry is outside the {n} bricks")

    # Walk down from the root level by level; every node must be reached exactly once.
    seen = np.zeros(m, dtype=bool)
    depth = np.full(m, -1, dtype=np.int64)
    frontier = np.array([0], dtype=np.int64)
    level = 0
    seen[0] = True
    depth[0] = 0
    while frontier.size:
        internal = frontier[~leaf[frontier]]
        children = np.concatenate([left[internal], right[internal]])
        if children.size:
            if np.any(seen[children]) or np.unique(children).size != children.size:
                raise ValueError("a node is reached twice from the root (shared child or cycle)")
            seen[children] = True
            depth[children] = level + 1
        frontier = children
        level += 1
    if not np.all(seen):
        raise ValueError(f"{int(np.count_nonzero(~seen))} nodes are not reachable from the root")

    for name, child in (("left", left[inner]), ("right", right[inner])):
        outside = np.any(lo[child] < lo[inner], axis=1) | np.any(hi[child] > hi[inner], axis=1)
        if np.any(outside):
            node = int(inner[np.nonzero(outside)[0][0]])
            raise ValueError(f"internal node {node} does not contain its {name} child {int(child[np.nonzero(outside)[0][0]])}")

    leaf_count = count[leaves]
    owner = np.repeat(leaves, leaf_count)
    first_slot = np.cumsum(leaf_count) - leaf_count
    slots = np.arange(owner.size) - np.repeat(first_slot, leaf_count) + np.repeat(left[leaves], leaf_count)
    listed = prims[slots]
    times = np.bincount(listed, minlength=n)
    if np.any(times == 0):
        raise ValueError(f"brick {int(np.nonzero(times == 0)[0][0])} is in no leaf")
    if np.any(times > 1):
        raise ValueError(f"brick {int(np.nonzero(times > 1)[0][0])} is listed {int(times.max())} times")
    outside = np.any(brick_lo[listed] < lo[owner], axis=1) | np.any(brick_hi[listed] > hi[owner], axis=1)
    if np.any(outside):
        k = int(np.nonzero(outside)[0][0])
        raise ValueError(f"leaf {int(owner[k])} does not contain its brick {int(listed[k])}")

    a, b = left[inner], right[inner]
    separable = np.any((hi[a] <= lo[b]) | (hi[b] <= lo[a]), axis=1)
    overlapping = int(np.count_nonzero(~separable))
    if overlapping:
        ov = ~separable
        ia, ib = a[ov], b[ov]
        inter = _box_volume(np.maximum(lo[ia], lo[ib]), np.minimum(hi[ia], hi[ib]))
        smaller = np.minimum(_box_volume(lo[ia], hi[ia]), _box_volume(lo[ib], hi[ib]))
        overlap_volume = float(np.mean(np.where(smaller > 0, inter / np.where(smaller > 0, smaller, 1.0), 0.0)))
    else:
        overlap_volume = 0.0

    root_area = _half_area(lo[0], hi[0])
    areas = _half_area(lo, hi)
    if root_area > 0:
        sah = float(
            (SAH_TRAVERSAL_COST * areas[inner].sum() + SAH_BRICK_COST * (areas[leaves] * count[leaves]).sum())
            / root_area
        )
    else:
        sah = 0.0
    return _stats(
        m,
        int(leaves.size),
        int(depth.max()),
        np.bincount(depth[leaves]),
        int(count[leaves].max()),
        sah,
        overlapping,
        overlap_volume,
        inner_count=int(inner.size),
    )


def _stats(nodes, leaves, max_depth, histogram, per_leaf, sah, overlapping, overlap_volume, inner_count=0) -> dict:
    return {
        "nodes": nodes,
        "leaves": leaves,
        "depth": max_depth,
        "depth_histogram": [int(v) for v in histogram],
        "bricks_per_leaf": per_leaf,
        "sah_cost": sah,
        "overlapping_siblings": overlapping,
        "overlapping_fraction": (overlapping / inner_count) if inner_count else 0.0,
        "overlap_volume_fraction": overlap_volume,
        "separable": overlapping == 0,
    }
