"""Tree validation: the checks every tree passes before the engine renders with it (structure,
containment, brick coverage, depth against the traversal stack, wide records against their binary
tree) and the statistics they find (TreeStats: sizes, depth, SAH cost, sibling separability and
overlap), apart from the tree types of engine/tree.py that call them."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from .vocabulary import TRAVERSAL_STACK_SIZE as STACK_SIZE

if TYPE_CHECKING:  # for annotations only: engine/tree.py, which defines them, imports this module
    from .tree import BrickSet, WideTree


def frozen_copy(value, dtype) -> np.ndarray:
    """A C-contiguous read-only copy: later edits of the caller's array cannot reach the engine."""
    out = np.array(value, dtype=dtype, order="C", copy=True)
    out.setflags(write=False)
    return out


@dataclass
class TreeStats:
    """What `Tree.validate` found: sizes, depth, SAH cost, sibling separability and overlap, the
    depth of every node, and for wide trees the wide nodes' own counts."""

    nodes: int
    leaves: int
    internal: int
    bricks: int
    max_depth: int
    depth_histogram: list = field(default_factory=list)  # leaves per depth (root depth 0)
    sah_cost: float = 0.0
    separable: bool = True
    overlapping_siblings: int = 0  # internal nodes whose two children no axis-aligned plane separates
    overlapping_fraction: float = 0.0  # overlapping_siblings over all internal nodes
    overlap_volume_fraction: float = 0.0  # mean over those of intersection / smaller child's volume
    disjoint_leaves: bool = True  # no two leaf boxes share a brick cell (needed by the ordered traversal)
    width: int = 2  # children per traversed node
    wide_nodes: int = 0  # wide nodes (width 4/8)
    wide_leaves: int = 0  # leaf slots of the wide nodes
    wide_max_depth: int = 0  # deepest wide node (root 0)
    wide_sah_cost: float = 0.0  # sah_cost's measure over the wide nodes and their leaf slots
    mean_children: float = 0.0  # children per traversed internal node
    merged_leaves: int = 0  # traversed leaves that hold more than one brick
    sparse_leaves: int = 0  # traversed leaves whose box also holds empty bricks (skipped by occupancy)
    # (M,) int32 depth of every binary node (root 0), read-only; not a result-row field.
    node_depths: np.ndarray = field(
        default_factory=lambda: frozen_copy(np.zeros(0), np.int32), repr=False, compare=False
    )

    def as_dict(self) -> dict:
        """Plain dict of the scalar fields and the depth histogram, for result rows."""
        return {k: v for k, v in self.__dict__.items() if k != "node_depths"}


def _box_bricks(lo, hi, brick_size: int) -> np.ndarray:
    """Bricks of the brick grid that voxel boxes (n, 3) touch: the box volume in bricks."""
    b_lo = np.floor(lo.astype(np.float64) / brick_size)
    b_hi = np.ceil(hi.astype(np.float64) / brick_size)
    return np.prod(np.maximum(b_hi - b_lo, 0.0), axis=-1).astype(np.int64)


def _box_volume(lo, hi):
    return np.prod(np.maximum(hi.astype(np.float64) - lo.astype(np.float64), 0.0), axis=-1)


def _overlap_volume_fraction(a_lo, a_hi, b_lo, b_hi) -> float:
    """Mean over sibling pairs of their intersection volume over the smaller child's volume (0 if none)."""
    if a_lo.shape[0] == 0:
        return 0.0
    inter = _box_volume(np.maximum(a_lo, b_lo), np.minimum(a_hi, b_hi))
    smaller = np.minimum(_box_volume(a_lo, a_hi), _box_volume(b_lo, b_hi))
    return float(np.mean(np.where(smaller > 0, inter / np.where(smaller > 0, smaller, 1.0), 0.0)))


def _surface(lo, hi):
    e = np.maximum(hi.astype(np.float64) - lo, 0.0)
    return 2.0 * (e[..., 0] * e[..., 1] + e[..., 1] * e[..., 2] + e[..., 2] * e[..., 0])


def validate_arrays(a: dict, bricks: BrickSet) -> TreeStats:
    """Validates tree arrays against a BrickSet; raises ValueError naming the first problem."""
    lo, hi, left, right, prims = a["lo"], a["hi"], a["left"], a["right"], a["prims"]
    m = left.size
    if not (lo.shape == hi.shape == (m, 3) and right.size == m):
        raise ValueError(
            f"tree arrays disagree in length: lo {lo.shape}, hi {hi.shape}, left {left.shape}, right {right.shape}"
        )
    if m == 0:
        if bricks.count:
            raise ValueError(f"empty tree but {bricks.count} non-empty bricks")
        return TreeStats(0, 0, 0, 0, 0, [], 0.0, True, 0)
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        raise ValueError("tree has non-finite box coordinates")
    if np.any(lo > hi):
        raise ValueError(f"node {int(np.nonzero(np.any(lo > hi, axis=1))[0][0])} has lo > hi")
    leaf = right < 0
    internal = ~leaf
    for name, child in (("left", left), ("right", right)):
        bad = internal & ((child <= 0) | (child >= m))
        if np.any(bad):
            i = int(np.nonzero(bad)[0][0])
            raise ValueError(f"node {i}: {name} child index {int(child[i])} out of range [1, {m})")
    # Reachability: breadth-first from the root; every node must be reached exactly once.
    seen = np.zeros(m, dtype=np.int32)
    depth = np.zeros(m, dtype=np.int32)
    frontier = np.array([0])
    seen[0] = 1
    level = 0
    while frontier.size:
        if level > m:
            raise ValueError("tree has a cycle")
        inner = frontier[internal[frontier]]
        children = np.concatenate([left[inner], right[inner]])
        np.add.at(seen, children, 1)
        if np.any(seen[children] > 1):
            raise ValueError(
                f"node {int(children[seen[children] > 1][0])} is reached more than once (shared child or cycle)"
            )
        level += 1
        depth[children] = level
        frontier = children
    if np.any(seen == 0):
        raise ValueError(f"{int(np.count_nonzero(seen == 0))} nodes are not reachable from the root")
    inner = np.nonzero(internal)[0]
    for name, child in (("left", left[inner]), ("right", right[inner])):
        bad = np.any(lo[child] < lo[inner], axis=1) | np.any(hi[child] > hi[inner], axis=1)
        if np.any(bad):
            i = int(inner[np.nonzero(bad)[0][0]])
            raise ValueError(f"node {i} does not contain its {name} child {int(child[np.nonzero(bad)[0][0]])}")
    # Leaves -> bricks: every brick exactly once, inside its leaf box.
    leaves = np.nonzero(leaf)[0]
    first, count = left[leaves].astype(np.int64), -right[leaves].astype(np.int64)
    if np.any(first < 0) or np.any(first + count > prims.size):
        raise ValueError(f"a leaf's prim range lies outside prims[0:{prims.size}]")
    owner = np.repeat(leaves, count)
    starts = np.cumsum(count) - count
    idx = np.arange(int(count.sum()), dtype=np.int64) + np.repeat(first - starts, count)
    listed = prims[idx]
    if np.any(listed < 0) or np.any(listed >= bricks.count):
        raise ValueError(f"a leaf lists a brick index outside [0, {bricks.count})")
    hits = np.bincount(listed, minlength=bricks.count)
    if np.any(hits == 0):
        raise ValueError(f"brick {int(np.nonzero(hits == 0)[0][0])} is missing from the tree")
    if np.any(hits > 1):
        raise ValueError(f"brick {int(np.nonzero(hits > 1)[0][0])} is listed more than once")
    blo, bhi = bricks.boxes()
    if np.any(blo[listed] < lo[owner]) or np.any(bhi[listed] > hi[owner]):
        raise ValueError("a leaf box does not contain one of its bricks")
    max_depth = int(depth[leaves].max())
    if max_depth >= STACK_SIZE:
        raise ValueError(f"tree depth {max_depth} exceeds the traversal stack ({STACK_SIZE})")
    a_lo, a_hi, b_lo, b_hi = lo[left[inner]], hi[left[inner]], lo[right[inner]], hi[right[inner]]
    separated = np.any((a_hi <= b_lo) | (b_hi <= a_lo), axis=1)
    separable = bool(np.all(separated))
    overlapping = ~separated
    root_area = _surface(lo[0], hi[0])
    sah = 0.0
    if root_area > 0:
        sah = float(
            (_surface(lo[inner], hi[inner]).sum() + (_surface(lo[leaves], hi[leaves]) * count).sum()) / root_area
        )
    return TreeStats(
        nodes=int(m),
        leaves=int(leaves.size),
        internal=int(inner.size),
        bricks=bricks.count,
        max_depth=max_depth,
        depth_histogram=np.bincount(depth[leaves]).tolist(),
        sah_cost=sah,
        separable=separable,
        overlapping_siblings=int(np.count_nonzero(overlapping)),
        overlapping_fraction=float(np.count_nonzero(overlapping) / inner.size) if inner.size else 0.0,
        overlap_volume_fraction=_overlap_volume_fraction(
            a_lo[overlapping], a_hi[overlapping], b_lo[overlapping], b_hi[overlapping]
        ),
        # Separated siblings everywhere make all leaves disjoint (each pair has a separated
        # common ancestor), so the cell check is needed for overlapping trees only.
        disjoint_leaves=True if separable else _leaves_disjoint(lo[leaves], hi[leaves], bricks),
        mean_children=2.0 if inner.size else 0.0,
        merged_leaves=int(np.count_nonzero(count > 1)),
        sparse_leaves=int(np.count_nonzero(_box_bricks(lo[leaves], hi[leaves], bricks.brick_size) > count)),
        node_depths=frozen_copy(depth, np.int32),
    )


def validate_wide(wide: WideTree, prims: np.ndarray, bricks: BrickSet, binary: TreeStats) -> TreeStats:
    """Validates the wide nodes of a tree against its BrickSet (structure, child boxes, leaf
    ranges, per-octant orders that are front to back for every ray of the octant, depth under
    the stack); returns `binary` with the wide counts filled in. Raises ValueError."""
    w, rec, leaves = wide.width, wide.records, np.asarray(wide.leaves, dtype=np.int64)
    m = rec.size
    if m == 0:
        if bricks.count:
            raise ValueError(f"empty wide tree but {bricks.count} non-empty bricks")
        return binary
    count = rec["count"].astype(np.int64)
    mask = rec["internal_mask"].astype(np.int64)
    if np.any(count < 1) or np.any(count > w):
        raise ValueError(
            f"wide node {int(np.nonzero((count < 1) | (count > w))[0][0])} has a child count outside [1, {w}]"
        )
    slot = np.arange(w)
    used = slot[None, :] < count[:, None]
    internal = ((mask[:, None] >> slot[None, :]) & 1).astype(bool)
    if np.any(internal & ~used):
        raise ValueError("a wide node marks an unused slot as internal")
    # Children: internal slot s of node i is node first_child + rank(s); each non-root node once.
    rank = np.cumsum(internal, axis=1) - internal
    child = np.where(internal, rec["first_child"][:, None].astype(np.int64) + rank, -1)
    kids = child[internal]
    if kids.size and (kids.min() < 1 or kids.max() >= m):
        raise ValueError(f"a wide child index lies outside [1, {m})")
    hits = np.bincount(kids, minlength=m)
    if hits[0] != 0 or np.any(hits[1:] != 1):
        raise ValueError("wide nodes are not each reached exactly once from the root")
    depth = np.zeros(m, dtype=np.int64)
    parent_of = np.full(m, -1, dtype=np.int64)
    parent_of[kids] = np.nonzero(internal)[0]
    for _ in range(STACK_SIZE + 1):  # wide indices grow level by level, but check by iteration
        new = np.where(parent_of >= 0, depth[np.maximum(parent_of, 0)] + 1, 0)
        if np.array_equal(new, depth):
            break
        depth = new
    else:
        raise ValueError("wide tree has a cycle")
    if depth.max() >= STACK_SIZE:
        raise ValueError(f"wide tree depth {int(depth.max())} exceeds the traversal stack ({STACK_SIZE})")
    lo, hi = rec["lo"].astype(np.int64), rec["hi"].astype(np.int64)  # (m, 3, w) bricks
    if np.any((lo >= hi) & used[:, None, :]):
        raise ValueError("a wide child box is empty")
    # Internal slot boxes contain every slot box of the child node.
    pi, ps = np.nonzero(internal)
    c = child[pi, ps]
    cu = used[c]
    if np.any((lo[c] < lo[pi, :, ps][:, :, None]) & cu[:, None, :]) or np.any(
        (hi[c] > hi[pi, :, ps][:, :, None]) & cu[:, None, :]
    ):
        raise ValueError("a wide child box does not contain its own children")
    # Leaf slots: prim ranges cover every brick exactly once, inside the slot box.
    leaf = used & ~internal
    first, n = leaves[..., 0][leaf], leaves[..., 1][leaf]
    if np.any(n < 1) or np.any(first < 0) or np.any(first + n > prims.size):
        raise ValueError("a wide leaf slot's prim range lies outside prims")
    idx = np.repeat(first - (np.cumsum(n) - n), n) + np.arange(int(n.sum()))
    listed = prims[idx]
    if np.any(np.bincount(listed, minlength=bricks.count) != 1):
        raise ValueError("wide leaf slots do not list every brick exactly once")
    c_lo = np.repeat(lo.transpose(0, 2, 1)[leaf], n, axis=0)
    c_hi = np.repeat(hi.transpose(0, 2, 1)[leaf], n, axis=0)
    brick_c = bricks.coords[listed].astype(np.int64)
    if np.any(brick_c < c_lo) or np.any(brick_c + 1 > c_hi):
        raise ValueError("a wide leaf slot's box does not contain one of its bricks")
    # Sparse mask: exactly the leaf slots whose box holds empty bricks besides their own.
    sparse = ((rec["sparse_mask"].astype(np.int64)[:, None] >> slot[None, :]) & 1).astype(bool)
    box_bricks = np.zeros((m, w), dtype=np.int64)
    box_bricks[leaf] = np.prod(hi.transpose(0, 2, 1)[leaf] - lo.transpose(0, 2, 1)[leaf], axis=1)
    holds_empty = np.zeros((m, w), dtype=bool)
    holds_empty[leaf] = box_bricks[leaf] > n
    if np.any(sparse != holds_empty):
        i = int(np.nonzero(np.any(sparse != holds_empty, axis=1))[0][0])
        raise ValueError(f"wide node {i}: sparse_mask does not mark exactly the leaf slots holding empty bricks")
    # Orders: a permutation of the used slots per octant, and every earlier child lies on the
    # near side of a plane that separates it from every later one, for the octant's signs.
    order = wide.order()
    pos_used = used[:, None, :]  # (m, 1, w): position p < count
    onehot = (order[..., :, None] == slot[None, None, None, :]) & pos_used[..., None]
    if np.any(onehot.sum(axis=2) != used[:, None, :]):
        i, o = (int(v[0]) for v in np.nonzero(np.any(onehot.sum(axis=2) != used[:, None, :], axis=2)))
        raise ValueError(
            f"wide node {i}: octant {o} order {order[i, o, : int(count[i])].tolist()} is not a permutation"
        )
    neg = ((np.arange(8)[:, None] >> np.arange(3)[None, :]) & 1).astype(bool)  # (8, 3)
    for p in range(w):
        for q in range(p + 1, w):
            valid = (count > q)[:, None]  # (m, 1)
            a = np.take_along_axis(order, np.full((m, 8, 1), p), axis=2)[..., 0]  # (m, 8)
            bq = np.take_along_axis(order, np.full((m, 8, 1), q), axis=2)[..., 0]
            rows = np.arange(m)[:, None]
            a_lo, a_hi = lo[rows, :, a], hi[rows, :, a]  # (m, 8, 3)
            b_lo, b_hi = lo[rows, :, bq], hi[rows, :, bq]
            ok = np.any(((a_hi <= b_lo) & ~neg[None]) | ((b_hi <= a_lo) & neg[None]), axis=2)
            if np.any(~ok & valid):
                i, o = (int(v[0]) for v in np.nonzero(~ok & valid))
                raise ValueError(
                    f"wide node {i}: octant {o} visits slot {int(a[i, o])} before {int(bq[i, o])} "
                    "without a separating plane in that order"
                )
    binary.width = w
    binary.wide_nodes = int(m)
    binary.wide_leaves = int(leaf.sum())
    binary.wide_max_depth = int(depth.max())
    binary.wide_sah_cost = _wide_sah(lo, hi, used, leaf, leaves[..., 1])
    binary.mean_children = float(count.mean())
    binary.merged_leaves = int(np.count_nonzero(n > 1))
    binary.sparse_leaves = int(np.count_nonzero(holds_empty))
    return binary


def _wide_sah(lo, hi, used, leaf, counts) -> float:
    """SAH cost of a wide tree, the measure of validate's sah_cost: the surface area of every wide node's box
    plus each leaf slot's area times its bricks, over the root's area (lo, hi: (m, 3, w) slot boxes)."""
    big = np.iinfo(np.int64).max
    node_lo = np.where(used[:, None, :], lo, big).min(axis=2).astype(np.float64)
    node_hi = np.where(used[:, None, :], hi, -big).max(axis=2).astype(np.float64)
    root_area = _surface(node_lo[0], node_hi[0])
    if root_area <= 0:
        return 0.0
    slot_lo, slot_hi = lo.transpose(0, 2, 1)[leaf].astype(np.float64), hi.transpose(0, 2, 1)[leaf].astype(np.float64)
    leaf_cost = (_surface(slot_lo, slot_hi) * counts[leaf]).sum()
    return float((_surface(node_lo, node_hi).sum() + leaf_cost) / root_area)


def _leaves_disjoint(lo, hi, bricks: BrickSet) -> bool:
    """True if no brick-grid cell lies in two leaf boxes (each box widened to whole cells)."""
    b = bricks.brick_size
    c0 = np.floor(lo / b).astype(np.int64)
    c1 = np.maximum(np.ceil(hi / b).astype(np.int64), c0 + 1)
    extent = c1 - c0
    if np.all(extent == 1):
        keys = (c0[:, 2] * (bricks.brick_dims[1] + 1) + c0[:, 1]) * (bricks.brick_dims[0] + 1) + c0[:, 0]
        return bool(np.unique(keys).size == keys.size)
    grid = np.zeros(tuple(int(v) + 1 for v in np.max(c1, axis=0)[::-1]), dtype=np.int32)
    for (x0, y0, z0), (x1, y1, z1) in zip(c0, c1):
        grid[z0:z1, y0:y1, x0:x1] += 1
    return bool(grid.max() <= 1)
