"""The engine's common tree as plain numpy arrays, and how much sibling boxes overlap.

Layout (the one ``engine.Tree.from_arrays`` takes): M nodes, node 0 is the root, boxes in
voxel space.

- ``lo``, ``hi``: (M, 3) float32 node boxes;
- internal node i: ``left[i]``, ``right[i]`` are its child node indices;
- leaf node i: ``right[i] < 0`` and it holds bricks ``prims[left[i] : left[i] - right[i]]``;
- ``prims``: (P,) int32 indices into the BrickSet's coords.

An empty brick set is the tree with zero nodes. The engine validates imported trees
(``engine.validate_arrays``: indices in range, every node reached once, containment, every
brick exactly once, depth) and raises ValueError before anything renders them. Its stack
traversal is exact only when every internal node's two children are separated by an
axis-aligned plane (one child's hi <= the other's lo on some axis); ``sibling_overlap``
measures how far a tree is from that.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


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

    def to_engine(self, bricks, backend: str = "cpu", builder: str = "imported"):
        """Return ``engine.Tree.from_arrays(...)`` over the BrickSet ``bricks`` (validated; ValueError if malformed)."""
        import engine

        return engine.Tree.from_arrays(
            self.lo, self.hi, self.left, self.right, self.prims, bricks=bricks, backend=backend, builder=builder
        )


def _box_volume(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    return np.prod(np.maximum(hi.astype(np.float64) - lo.astype(np.float64), 0.0), axis=-1)


def sibling_overlap(tree: TreeArrays) -> dict:
    """Return how often and how much the two children of internal nodes overlap.

    ``overlapping_siblings``: internal nodes whose children no axis-aligned plane separates;
    ``overlapping_fraction``: that count over all internal nodes; ``overlap_volume_fraction``:
    the mean, over those nodes, of the children's intersection volume divided by the
    smaller child's volume (0 when none overlap).
    """
    right = np.asarray(tree.right)
    inner = np.nonzero(right >= 0)[0]
    if inner.size == 0:
        return {"overlapping_siblings": 0, "overlapping_fraction": 0.0, "overlap_volume_fraction": 0.0}
    lo, hi = np.asarray(tree.lo), np.asarray(tree.hi)
    a, b = np.asarray(tree.left)[inner], right[inner]
    separable = np.any((hi[a] <= lo[b]) | (hi[b] <= lo[a]), axis=1)
    overlapping = ~separable
    volume = 0.0
    if np.any(overlapping):
        ia, ib = a[overlapping], b[overlapping]
        inter = _box_volume(np.maximum(lo[ia], lo[ib]), np.minimum(hi[ia], hi[ib]))
        smaller = np.minimum(_box_volume(lo[ia], hi[ia]), _box_volume(lo[ib], hi[ib]))
        volume = float(np.mean(np.where(smaller > 0, inter / np.where(smaller > 0, smaller, 1.0), 0.0)))
    return {
        "overlapping_siblings": int(np.count_nonzero(overlapping)),
        "overlapping_fraction": float(np.count_nonzero(overlapping) / inner.size),
        "overlap_volume_fraction": volume,
    }
