"""BrickSet (the non-empty bricks), the common Tree every traverser accepts (validated by
engine/tree_validation.py), and BrickSequence (per-ray ordered brick lists)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import _backend
from .tree_validation import TreeStats, frozen_copy, validate_arrays, validate_wide


class BrickSet:
    """Non-empty bricks of a volume: ascending linear brick ids (x fastest, read-only) and their grid.

    scene: the engine.scene_key.SceneKey of the (volume, transfer function, mode) it was
    classified for (set by Volume.classify and build_lbvh; None for a hand-made set).
    """

    def __init__(self, ids, brick_dims, brick_size, dims, classify_ms=None, mode=None, scene=None):
        self.ids = frozen_copy(ids, np.int32).reshape(-1)
        self.brick_dims = tuple(int(v) for v in brick_dims)
        self.brick_size = int(brick_size)
        self.dims = tuple(int(v) for v in dims)
        self.classify_ms = classify_ms
        self.mode = mode
        self.scene = scene
        if self.ids.size and (self.ids[0] < 0 or self.ids[-1] >= self.total or np.any(np.diff(self.ids) <= 0)):
            raise ValueError(f"brick ids must be ascending, unique and in [0, {self.total})")

    @property
    def count(self) -> int:
        """Number of non-empty bricks."""
        return int(self.ids.size)

    @property
    def total(self) -> int:
        """Number of bricks in the grid."""
        bx, by, bz = self.brick_dims
        return bx * by * bz

    @property
    def fraction(self) -> float:
        """Share of non-empty bricks (0 for an empty grid)."""
        return self.count / self.total if self.total else 0.0

    @property
    def coords(self) -> np.ndarray:
        """(n, 3) int32 brick coordinates (x, y, z)."""
        bx, by, _ = self.brick_dims
        ids = self.ids.astype(np.int64)
        return np.stack([ids % bx, (ids // bx) % by, ids // (bx * by)], axis=1).astype(np.int32)

    def boxes(self) -> tuple[np.ndarray, np.ndarray]:
        """Voxel-space boxes (lo, hi), each (n, 3) float32; partial at the far faces."""
        c = self.coords.astype(np.int64)
        lo = c * self.brick_size
        hi = np.minimum(lo + self.brick_size, np.array(self.dims))
        return lo.astype(np.float32), hi.astype(np.float32)

    def mask(self) -> np.ndarray:
        """(bnz, bny, bnx) bool grid, True for non-empty bricks."""
        bx, by, bz = self.brick_dims
        m = np.zeros(bx * by * bz, dtype=bool)
        m[self.ids] = True
        return m.reshape(bz, by, bx)

    def __eq__(self, other) -> bool:
        return (
            isinstance(other, BrickSet)
            and self.brick_dims == other.brick_dims
            and self.brick_size == other.brick_size
            and np.array_equal(self.ids, other.ids)
        )

    def __repr__(self) -> str:
        return f"BrickSet({self.count}/{self.total} non-empty, brick_size={self.brick_size})"


def wide_dtype(width: int) -> np.dtype:
    """numpy layout of one WideNode<width> record (engine/include/bvh/core/records.h)."""
    order_bytes = 1 if width == 4 else 3
    dt = np.dtype(
        [
            ("lo", "<u2", (3, width)),
            ("hi", "<u2", (3, width)),
            ("order", "u1", (8, order_bytes)),
            ("first_child", "<i4"),
            ("count", "u1"),
            ("internal_mask", "u1"),
            ("sparse_mask", "u1"),
            ("pad", "u1"),
        ]
    )
    assert dt.itemsize == (64 if width == 4 else 128)
    return dt


@dataclass(frozen=True)
class WideTree:
    """The wide nodes of a tree of width 4 or 8: records (structured, `wide_dtype`) and the
    prim range (first, count) of every leaf slot, shape (nodes, width, 2); both read-only."""

    width: int
    records: np.ndarray
    leaves: np.ndarray

    def order(self) -> np.ndarray:
        """(nodes, 8, width) int: per direction octant, the child slots front to back."""
        bits = 2 if self.width == 4 else 3
        raw = self.records["order"].astype(np.uint32)
        packed = raw[..., 0] | (raw[..., 1] << 8 | raw[..., 2] << 16 if raw.shape[-1] == 3 else 0)
        pos = np.arange(self.width, dtype=np.uint32)
        return ((packed[..., None] >> (pos * bits)) & (self.width - 1)).astype(np.int64)


@dataclass(frozen=True)
class TreeLayout:
    """A tree's layout tag (as tinybvh's BVHBase::layout): the shape its builder gave it and the
    children per traversed node. Render paths are named from it, never from the builder's name."""

    shape: str = "binary"  # an LBVH's shape_name(leaves, width, min_fill) (engine.NAMED_SHAPES); else "binary"
    width: int = 2  # children per traversed node: 2, 4 or 8

    @property
    def stack_path(self) -> str:
        """The render path name of this layout's stack traversal: bvh, bvh-wide4 or bvh-wide8."""
        return "bvh" if self.width == 2 else f"bvh-wide{self.width}"


class Tree:
    """The common BVH: node boxes in voxel space, child links, leaf -> brick ranges.

    Arrays: lo, hi (M, 3) float32; left, right (M,) int32; prims (P,) int32. Node 0 is the
    root; an internal node has right >= 0 (children left, right); a leaf has right < 0 and
    holds bricks prims[left : left - right], indices into `bricks`. `builder` names what built
    it (lbvh, ploc-r8, embree-sah, imported, ...); `layout` tells its shape and node width.
    """

    def __init__(self, core, backend, bricks: BrickSet, builder="lbvh", arrays=None, shape="binary"):
        self._core = core
        self.backend = backend
        self.bricks = bricks
        self.builder = builder
        self.shape = shape  # the layout's shape (see TreeLayout)
        self._arrays = arrays
        self._wide = None
        self._occupancy = None  # host copy of the occupancy bitmap once read (an empty array: none)
        self._stats = None
        self._cores = {backend: core}

    @classmethod
    def from_arrays(cls, lo, hi, left, right, prims, bricks: BrickSet, backend="cpu", builder="imported"):
        """Imports a tree built elsewhere; it is validated (ValueError if malformed) and uploaded."""
        arrays = {
            "lo": frozen_copy(lo, np.float32).reshape(-1, 3),
            "hi": frozen_copy(hi, np.float32).reshape(-1, 3),
            "left": frozen_copy(left, np.int32).reshape(-1),
            "right": frozen_copy(right, np.int32).reshape(-1),
            "prims": frozen_copy(prims, np.int32).reshape(-1),
        }
        tree = cls(None, backend, bricks, builder=builder, arrays=arrays)
        tree._stats = validate_arrays(arrays, bricks)
        tree._core = tree._upload(backend)
        tree._cores[backend] = tree._core
        return tree

    def _upload(self, backend):
        a = self.arrays
        core = _backend.core(backend).TreeCore.from_host(
            a["lo"], a["hi"], a["left"], a["right"], a["prims"], self.bricks.ids
        )
        wide = self.wide
        if wide is not None:
            core.set_wide(
                wide.width,
                wide.records.view(np.uint8).reshape(len(wide.records), -1),
                np.ascontiguousarray(wide.leaves, dtype=np.int32),
            )
        occupancy = self.occupancy
        if occupancy is None and self.validate().sparse_leaves:
            occupancy = brick_occupancy(self.bricks)
        if occupancy is not None:
            core.set_occupancy(occupancy)
        return core

    @property
    def occupancy(self) -> np.ndarray | None:
        """Host copy of the brick occupancy bitmap (`brick_occupancy`) by which leaves holding
        empty bricks skip their samples. Built trees whose shape lets leaves hold empty bricks
        (min_fill < 1, cost leaves) have one, uploaded trees if any leaf does; else None."""
        if self._core is None:
            return None
        if self._occupancy is None:
            self._occupancy = self._core.occupancy_to_host()
            self._occupancy.setflags(write=False)
        return self._occupancy if self._occupancy.size else None

    @property
    def layout(self) -> TreeLayout:
        """The layout tag: the shape its builder gave it and the children per traversed node."""
        return TreeLayout(self.shape, self.width)

    @property
    def width(self) -> int:
        """Children per traversed node: 2 (binary nodes), 4 or 8 (wide nodes)."""
        return int(self._core.width) if self._core is not None else 2

    @property
    def wide(self) -> WideTree | None:
        """Host copy of the wide nodes (None for binary trees)."""
        if self.width == 2:
            return None
        if self._wide is None:
            raw, leaves = self._core.wide_to_host()
            records = np.ascontiguousarray(raw).view(wide_dtype(self.width)).reshape(-1)
            leaves = np.asarray(leaves)
            for array in (raw, records, leaves):
                array.setflags(write=False)
            self._wide = WideTree(self.width, records, leaves)
        return self._wide

    @property
    def scene(self):
        """The SceneKey of the scene this tree was built for (its BrickSet's; None if unbound)."""
        return self.bricks.scene

    def rebound(self, bricks: BrickSet) -> Tree:
        """This tree (same engine objects and statistics) over an equal BrickSet bound to another scene."""
        if bricks != self.bricks:
            raise ValueError("a tree can only be rebound to an equal BrickSet")
        tree = Tree(self._core, self.backend, bricks, builder=self.builder, arrays=self._arrays, shape=self.shape)
        tree._cores, tree._stats = self._cores, self._stats
        return tree

    @property
    def arrays(self) -> dict:
        """Host copies of lo, hi, left, right, prims (and world boxes for built trees), read-only."""
        if self._arrays is None:
            host = self._core.to_host()
            names = ("lo", "hi", "left", "right", "prims", "brick_ids") + (("world",) if host.world is not None else ())
            arrays = {name: getattr(host, name) for name in names}
            for value in arrays.values():
                value.setflags(write=False)
            self._arrays = arrays
        return self._arrays

    @property
    def node_count(self) -> int:
        """Number of nodes."""
        return int(self.arrays["left"].size)

    def core_for(self, backend):
        """This tree's engine object on `backend` (uploaded on first use)."""
        if backend not in self._cores:
            self._cores[backend] = self._upload(backend)
        return self._cores[backend]

    def validate(self) -> TreeStats:
        """Checks structure, containment, brick coverage and depth; returns TreeStats."""
        if self._stats is None:
            stats = validate_arrays(self.arrays, self.bricks)
            if self.wide is not None:
                stats = validate_wide(self.wide, self.arrays["prims"], self.bricks, stats)
            occupancy = self.occupancy
            if occupancy is not None and not np.array_equal(occupancy, brick_occupancy(self.bricks)):
                raise ValueError("the tree's brick occupancy bitmap does not match its BrickSet")
            self._stats = stats
        return self._stats

    @property
    def stats(self) -> TreeStats:
        """Validation statistics (computed once)."""
        return self.validate()

    def __repr__(self) -> str:
        return f"Tree(builder={self.builder!r}, nodes={self.node_count}, bricks={self.bricks.count}, backend={self.backend!r})"


def brick_occupancy(bricks: BrickSet) -> np.ndarray:
    """The occupancy bitmap of a tree over `bricks` (engine/include/bvh/render/brick_occupancy.h): one
    bit per brick of the grid, bit id % 32 of uint32 word id // 32 set for each non-empty brick."""
    bx, by, bz = bricks.brick_dims
    total = bx * by * bz
    bits = np.zeros(((total + 31) // 32) * 32, dtype=bool)
    bits[bricks.ids] = True
    return np.packbits(bits, bitorder="little").view("<u4").copy()


class BrickSequence:
    """Per-ray ordered brick lists in CSR form: ray r visits bricks[offsets[r]:offsets[r+1]],
    indices into `bricks` (a BrickSet), front to back; rays in pixel order (row-major)."""

    def __init__(self, offsets, brick_indices, bricks: BrickSet, builder="sequence"):
        self.offsets = frozen_copy(offsets, np.int64)
        self.brick_indices = frozen_copy(brick_indices, np.int32)
        self.bricks = bricks
        self.builder = builder
        if self.offsets.ndim != 1 or self.offsets.size < 1 or self.offsets[0] != 0:
            raise ValueError("offsets must be a 1-D array starting at 0")
        if np.any(np.diff(self.offsets) < 0) or self.offsets[-1] != self.brick_indices.size:
            raise ValueError("offsets must be non-decreasing and end at len(brick_indices)")
        if self.brick_indices.size and (self.brick_indices.min() < 0 or self.brick_indices.max() >= bricks.count):
            raise ValueError(f"brick indices must lie in [0, {bricks.count})")

    @property
    def scene(self):
        """The SceneKey of the scene its bricks were classified for (None if unbound)."""
        return self.bricks.scene

    @property
    def rays(self) -> int:
        """Number of rays."""
        return self.offsets.size - 1

    def of_ray(self, ray: int) -> np.ndarray:
        """The ordered brick indices of one ray."""
        return self.brick_indices[self.offsets[ray] : self.offsets[ray + 1]]

    def counts(self) -> np.ndarray:
        """(rays,) int64 number of bricks each ray visits."""
        return np.diff(self.offsets)

    def linear_ids(self) -> np.ndarray:
        """Brick linear ids of every list entry (what the engine marches)."""
        return self.bricks.ids[self.brick_indices]
