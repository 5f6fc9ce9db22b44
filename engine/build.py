"""build_lbvh: the timed LBVH pipeline (classify, compact, morton, sort, split, refit, shape, world)."""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass, field

import numpy as np

from . import _backend
from .scene_key import SceneKey
from .tree import BrickSet, Tree
from .vocabulary import DEFAULT_MODE, LEAF_SHAPES, MAX_PLOC_RADIUS, REFIT_MODES
from .vocabulary import TREE_WIDTHS as WIDTHS
from .volume import Volume, check_mode, check_tf

# Leaves of build_lbvh's default shape: merged exact boxes. An H100 80GB on 2026-12-15 (commit
# 91ae70a; reports/gpu_notes.md, reports/bench/bench_gpu_h100_v2.json; 2160², n-body 1024³ and
# 2048³ sparse) measured the merged binary tree fastest per frame of all shapes (range rebuild +
# render 13.2 against the one-brick-per-leaf tree's 13.5 ms at 1024³, 27.0 against 28.5 at 2048³);
# the fastest shape per frame is the default. The harness's `lbvh` builder keeps the paper's one
# brick per leaf unless asked otherwise.
DEFAULT_LEAVES = "merged"

# The tree shapes the benchmarks compare, by name (shape_name of their options).
NAMED_SHAPES = {
    "binary": dict(leaves="brick"),
    "merged": dict(leaves="merged"),
    "wide4": dict(leaves="brick", width=4),
    "wide8": dict(leaves="brick", width=8),
    "merged-wide4": dict(leaves="merged", width=4),
    "merged-wide8": dict(leaves="merged", width=8),
    "merged0.75-wide8": dict(leaves="merged", width=8, min_fill=0.75),
    "merged0.5": dict(leaves="merged", min_fill=0.5),
    "merged0.5-wide8": dict(leaves="merged", width=8, min_fill=0.5),
    "merged0.25-wide8": dict(leaves="merged", width=8, min_fill=0.25),
    "cost": dict(leaves="cost"),
    "cost-wide8": dict(leaves="cost", width=8),
}


@dataclass(frozen=True)
class CostWeights:
    """Weights of cost leaves (engine/include/bvh/build/shape.h), in units of one interpolated naive sample: entering a
    leaf, fetching and testing one child box, one jump over an empty brick inside a leaf. Finite and >= 0."""

    leaf: float
    node: float
    skip: float

    def __post_init__(self):
        for name in ("leaf", "node", "skip"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
                raise ValueError(f"cost weight {name} must be a number, got {value!r}")
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"cost weight {name} must be finite and >= 0, got {value!r}")
            object.__setattr__(self, name, float(value))


def default_cost_weights(backend: str = "cpu") -> CostWeights:
    """The cost-leaf weights of `backend`'s render cost model (its binary weights in
    engine/include/bvh/render/path_cost.h): what build_lbvh(leaves="cost") weighs by when given no `cost_weights`.
    They differ between backends by design (a CPU fit, a CUDA fit), so the same scene may give other cost
    trees on each; pass one backend's weights to the other to build its tree there."""
    costs = _backend.core(backend).default_leaf_costs()
    return CostWeights(costs.leaf, costs.node, costs.skip)


@dataclass
class BuildInfo:
    """Phase timings (ms, pipeline order) and counts of one build."""

    phases: dict = field(default_factory=dict)
    cached: bool = False
    bricks_total: int = 0
    bricks_nonempty: int = 0
    key_bits: int = 30
    mode: str = DEFAULT_MODE
    refit: str = "bottom_up"
    backend: str = "cpu"
    shape: str = "binary"  # shape_name(leaves, width, min_fill)
    cost_weights: CostWeights | None = None  # cost leaves: the weights the build used (given or the backend's)

    @property
    def total_ms(self) -> float:
        """Sum of all phases (the cache check included when it ran)."""
        return float(sum(self.phases.values()))

    def __getitem__(self, phase: str) -> float:
        return self.phases[phase]


def shape_name(leaves: str = "brick", width: int = 2, min_fill: float = 1.0) -> str:
    """Short name of a tree shape: 'binary', 'merged', 'wide8', 'merged-wide4', 'merged0.5-wide8', ..."""
    parts = []
    if leaves == "merged":
        parts.append("merged" if min_fill == 1.0 else f"merged{min_fill:g}")
    elif leaves == "cost":
        parts.append("cost")
    if width != 2:
        parts.append(f"wide{width}")
    return "-".join(parts) or "binary"


def check_shape(leaves, width, min_fill) -> tuple[int, int, float]:
    """Validated (leaf code, width, min_fill) of a shape request; ValueError names the bad value."""
    if leaves not in LEAF_SHAPES:
        raise ValueError(f"unknown leaf shape {leaves!r}: expected one of {tuple(LEAF_SHAPES)}")
    if isinstance(width, bool) or width not in WIDTHS:
        raise ValueError(f"width must be one of {WIDTHS}, got {width!r}")
    min_fill = float(min_fill)
    if not 0.0 < min_fill <= 1.0:
        raise ValueError(f"min_fill must be in (0, 1], got {min_fill!r}")
    if leaves != "merged" and min_fill != 1.0:
        raise ValueError("min_fill applies to merged leaves only (leaves='merged')")
    return LEAF_SHAPES[leaves], int(width), min_fill


def build_lbvh(
    volume: Volume,
    tf,
    mode: str = DEFAULT_MODE,
    refit: str = "bottom_up",
    cache: bool = True,
    leaves: str = DEFAULT_LEAVES,
    width: int = 2,
    min_fill: float = 1.0,
    cost_weights: CostWeights | None = None,
):
    """Builds an LBVH over the bricks of `volume` that `tf` makes non-empty.

    Returns (Tree, BuildInfo). With `cache`, a classification equal to the previous build's
    (same mode, refit and shape) returns that tree: BuildInfo.cached is True and only
    `classify` and `cache_check` are timed.

    Shape (engine/include/bvh/build/shape.h): `leaves="merged"` turns every subtree whose bricks fill
    at least `min_fill` of its box (1.0: exactly) into one leaf; `width` 4 or 8 collapses the
    binary tree into wide nodes traversed with per-octant child order. `leaves="cost"` merges
    where the backend's render cost model predicts marching the subtree's box (a jump over
    each empty brick a ray crosses in it) cheaper than traversing it. Leaves that hold empty
    bricks (min_fill < 1, cost leaves) skip the samples in them by the tree's brick occupancy
    bitmap (engine/include/bvh/render/brick_occupancy.h). Any shape other than the default (binary,
    one brick per leaf) costs one more phase, `shape`. Images do not depend on the shape.

    `cost_weights` (cost leaves only; a CostWeights) replaces the backend's weights
    (default_cost_weights(volume.backend)): with the same weights both backends build the same tree.
    """
    if not isinstance(volume, Volume):
        raise TypeError(f"expected an engine.Volume, got {type(volume).__name__}")
    check_tf(tf)
    code = check_mode(mode)
    if refit not in REFIT_MODES:
        raise ValueError(f"unknown refit variant {refit!r}: expected one of {tuple(REFIT_MODES)}")
    leaf_code, width, min_fill = check_shape(leaves, width, min_fill)
    if cost_weights is not None:
        if not isinstance(cost_weights, CostWeights):
            raise TypeError(f"cost_weights must be an engine.CostWeights, got {type(cost_weights).__name__}")
        if leaves != "cost":
            raise ValueError("cost_weights apply to cost leaves only (leaves='cost')")
    module = _backend.core(volume.backend)
    costs = None if cost_weights is None else module.LeafCosts(cost_weights.leaf, cost_weights.node, cost_weights.skip)
    options = module.ShapeOptions(leaves=module.LeafShape(leaf_code), min_fill=min_fill, width=width, costs=costs)
    with volume.lock:
        out = module.build_lbvh(
            volume._core,
            tf.table,
            *tf.domain,
            mode=module.ClassifyMode(code),
            refit=module.RefitMode(REFIT_MODES[refit]),
            use_cache=bool(cache),
            shape=options,
        )
        return _built_tree(volume, tf, out, mode, refit, leaves, width, min_fill, cost_weights)


def _built_tree(volume: Volume, tf, out, mode: str, refit: str, leaves: str, width: int, min_fill: float, cost_weights):
    """build_lbvh's Tree and BuildInfo of engine result `out`, with the volume's lock held (the tree cache)."""
    shape = shape_name(leaves, width, min_fill)
    if leaves == "cost" and cost_weights is None:
        cost_weights = default_cost_weights(volume.backend)
    info = BuildInfo(
        phases=dict(out.times),
        cached=out.cached,
        bricks_total=out.bricks_total,
        bricks_nonempty=out.bricks_nonempty,
        key_bits=out.key_bits,
        mode=mode,
        refit=refit,
        backend=volume.backend,
        shape=shape,
        cost_weights=cost_weights if leaves == "cost" else None,
    )
    core = out.tree
    scene = SceneKey.of(volume, tf, mode)
    # The engine's rebuild cache (the only one) returned the core of an earlier build: return the
    # Tree made for it then, while that is alive, so that its host copies and statistics are reused.
    tree = _tree_of(core) if info.cached else None
    if tree is not None:
        if tree.scene != scene:  # an equal classification under another transfer function
            tree = tree.rebound(
                BrickSet(tree.bricks.ids, volume.brick_dims, volume.brick_size, volume.dims, mode=mode, scene=scene)
            )
        return tree, info
    bricks = BrickSet(core.brick_ids(), volume.brick_dims, volume.brick_size, volume.dims, mode=mode, scene=scene)
    tree = Tree(core, volume.backend, bricks, builder="lbvh", shape=shape)
    core.built_tree = weakref.ref(tree)
    return tree, info


def _tree_of(core) -> Tree | None:
    """The Tree build_lbvh made for engine tree `core`, if it is still alive."""
    ref = getattr(core, "built_tree", None)
    return ref() if ref is not None else None


def build_ploc(volume: Volume, tf, mode: str = DEFAULT_MODE, radius: int = 8):
    """Builds a PLOC tree (Meister and Bittner 2018; engine/include/bvh/build/ploc.h) over the bricks
    of `volume` that `tf` makes non-empty, in the LBVH's Morton order, with search `radius`
    clusters on either side. Returns (Tree, BuildInfo); phases PLOC_PHASES, no rebuild cache.
    Siblings may overlap, so engine.render takes the ordered traversal; images equal naive.
    """
    if not isinstance(volume, Volume):
        raise TypeError(f"expected an engine.Volume, got {type(volume).__name__}")
    check_tf(tf)
    code = check_mode(mode)
    if isinstance(radius, bool) or not isinstance(radius, (int, float, np.integer, np.floating)):
        raise ValueError(f"radius must be an integer in [1, {MAX_PLOC_RADIUS}], got {radius!r}")
    if not (math.isfinite(radius) and int(radius) == radius and 1 <= radius <= MAX_PLOC_RADIUS):
        raise ValueError(f"radius must be an integer in [1, {MAX_PLOC_RADIUS}], got {radius!r}")
    with volume.lock:
        out = _backend.core(volume.backend).build_ploc(
            volume._core, tf.table, tf.domain[0], tf.domain[1], code, int(radius)
        )
    name = f"ploc-r{int(radius)}"
    info = BuildInfo(
        phases=dict(out.times),
        bricks_total=out.bricks_total,
        bricks_nonempty=out.bricks_nonempty,
        key_bits=out.key_bits,
        mode=mode,
        backend=volume.backend,
        shape=name,
    )
    core = out.tree
    bricks = BrickSet(
        core.brick_ids(),
        volume.brick_dims,
        volume.brick_size,
        volume.dims,
        mode=mode,
        scene=SceneKey.of(volume, tf, mode),
    )
    return Tree(core, volume.backend, bricks, builder=name), info
