"""Builder registry: every space-skipping structure behind one call, ``build(name, volume, tf)``.

Registered builders:

- ``naive``: no accelerator (the engine's naive marcher, the reference for equality);
- ``lbvh``: the engine's LBVH (Zellmann, Hellmann, Lang 2019) on the volume's backend;
  options ``refit`` ("bottom_up" | "walk_to_root"), ``cache`` (default False, so that
  every call really builds) and the tree shape ``leaves`` ("brick" | "merged" | "cost"),
  ``width`` (2, 4, 8) and ``min_fill`` (engine.build_lbvh); suites give each shape its own label;
- ``embree``: Embree's ray-tracing scene over the brick boxes (``baselines.embree``); its accelerator
  is an ``EmbreeBrickScene`` that turns a camera's rays into per-ray brick lists by recasting rays
  from Python (a recasting loop: it measures embreex's ray queries, not the quality of a tree);
- ``embree-sah``: Embree's own SAH BVH built through its builder API (``rtcBuildBVH``, native helper
  ``baselines.embree_sah``), imported into an engine Tree and rendered by the engine's traversal, so
  its build time, SAH cost, depth and node visits compare with every other tree; options
  ``max_leaf`` (default 1) and ``quality`` ("medium" binned SAH, or "low");
- ``grid-dda``: the brick grid itself as a value-range macrocell grid (engine.build_grid with
  max_radius 1), marched by the engine's exact 3-D DDA; its build is the classification plus
  one byte per brick;
- ``grid-distance``: the same grid with a Chebyshev distance field capped at option
  ``max_radius`` (default 8), so that the DDA jumps up to max_radius - 1 empty bricks at once;
- ``ploc-r8``, ``ploc-r16``: the engine's PLOC builder (Meister and Bittner 2018) with search
  radius 8 or 16, over the same Morton-sorted bricks as the LBVH, on the volume's backend;
  its siblings may overlap, so the engine renders it with the ordered traversal;
- ``obvhs-fastest``, ``obvhs-fast``, ``obvhs-medium``, ``obvhs-slow``: obvhs 0.4.0's PLOC
  Bvh2 with that preset (``baselines.obvhs``), imported into an engine Tree. Option
  ``max_prims_per_leaf`` (default 1: one brick per leaf). PLOC trees have overlapping
  siblings, which the engine renders with its ordered traversal, but that traversal needs
  disjoint leaves; the presets' own leaf collapse (up to 8 bricks per leaf, pass
  ``max_prims_per_leaf=None``) makes leaf boxes that can overlap other leaves, and the engine
  refuses to render such a tree (no front-to-back order exists). Single-brick leaves are
  always disjoint.

Every builder returns a ``BuildResult``. ``timings_ms`` holds each phase; ``build_ms`` is the
construction proper, the sum of the phases named in ``build_phases``: all LBVH phases;
all grid and PLOC phases; classify + commit for Embree (mesh setup, embreex's copy of the triangles, is listed apart);
classify + the builder call for obvhs (file I/O, the process start and the import are listed
apart) and for embree-sah (rtcBuildBVH alone; device start-up and the import are listed apart). ``stats`` has the
engine's tree statistics where a tree exists (``engine.TreeStats.as_dict``: nodes, leaves, max_depth,
depth_histogram, sah_cost, separable, overlapping_siblings, overlapping_fraction, overlap_volume_fraction, ...).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import engine
from baselines import embree_sah, obvhs
from baselines.embree import EmbreeBrickScene
from engine.vocabulary import DEFAULT_MODE

OBVHS_PRESETS = ("fastest", "fast", "medium", "slow")
PLOC_RADII = (
    8,
    16,
)  # search radii of the registered PLOC builders ploc-r8, ploc-r16 (benchmarks/gpu.py times them too)


@dataclass
class BuildResult:
    """One build: the accelerator, its phase timings (ms) and statistics."""

    builder: str
    backend: str
    mode: str | None
    accelerator: object  # engine.Tree, EmbreeBrickScene, or None for naive
    bricks: object  # engine.BrickSet the accelerator covers (None for naive)
    timings_ms: dict = field(default_factory=dict)
    build_phases: tuple = ()
    stats: dict = field(default_factory=dict)

    @property
    def build_ms(self) -> float:
        """Construction time: the sum of the phases in ``build_phases``."""
        return float(sum(self.timings_ms[p] for p in self.build_phases))


_BUILDERS: dict[str, Callable] = {}


def register(name: str):
    """Decorator: register ``fn(volume, tf, mode, **options) -> BuildResult`` under ``name``."""

    def wrap(fn):
        if name in _BUILDERS:
            raise ValueError(f"builder {name!r} is registered twice")
        _BUILDERS[name] = fn
        return fn

    return wrap


def builder_names() -> list[str]:
    """Names of the registered builders, in registration order."""
    return list(_BUILDERS)


def build(name: str, volume, tf, mode: str = DEFAULT_MODE, **options) -> BuildResult:
    """Build accelerator ``name`` for ``volume`` under transfer function ``tf`` and classification ``mode``."""
    if name not in _BUILDERS:
        raise ValueError(f"unknown builder {name!r}; registered: {', '.join(_BUILDERS)}")
    return _BUILDERS[name](volume, tf, mode, **options)


@register("naive")
def _build_naive(volume, tf, mode, **options) -> BuildResult:
    if options:
        raise TypeError(f"naive takes no options, got {sorted(options)}")
    return BuildResult(builder="naive", backend=volume.backend, mode=None, accelerator=None, bricks=None)


def _engine_result(name: str, volume, mode, accelerator, info, stats: dict) -> BuildResult:
    """BuildResult of an engine build (engine.BuildInfo): every phase counts as construction."""
    return BuildResult(
        builder=name,
        backend=volume.backend,
        mode=mode,
        accelerator=accelerator,
        bricks=accelerator.bricks,
        timings_ms=dict(info.phases),
        build_phases=tuple(info.phases),
        stats=stats,
    )


@register("lbvh")
def _build_lbvh(
    volume,
    tf,
    mode,
    refit: str = "bottom_up",
    cache: bool = False,
    leaves: str = "brick",
    width: int = 2,
    min_fill: float = 1.0,
) -> BuildResult:
    tree, info = engine.build_lbvh(
        volume, tf, mode=mode, refit=refit, cache=cache, leaves=leaves, width=width, min_fill=min_fill
    )
    stats = {**tree.stats.as_dict(), "refit": refit, "cached": info.cached, "tree_shape": info.shape}
    return _engine_result("lbvh", volume, mode, tree, info, stats)


def _classified_result(name: str, volume, mode, bricks, accelerator, timings_ms: dict, phase: str, stats: dict):
    """BuildResult of a build outside the engine over the engine's classification `bricks`: its
    construction is the classification and the builder's `phase`."""
    return BuildResult(
        builder=name,
        backend=volume.backend,
        mode=mode,
        accelerator=accelerator,
        bricks=bricks,
        timings_ms={"classify": float(bricks.classify_ms), **timings_ms},
        build_phases=("classify", phase),
        stats=stats,
    )


@register("embree")
def _build_embree(volume, tf, mode, robust: bool = True) -> BuildResult:
    bricks = volume.classify(tf, mode=mode)
    scene = EmbreeBrickScene.from_brick_set(bricks, volume.dims, robust=robust)
    return _classified_result("embree", volume, mode, bricks, scene, scene.timings_ms, "commit", scene.stats())


@register("embree-sah")
def _build_embree_sah(volume, tf, mode, max_leaf: int = 1, quality: str = "medium") -> BuildResult:
    bricks = volume.classify(tf, mode=mode)
    result = embree_sah.build(bricks, max_leaf=max_leaf, quality=quality, backend=volume.backend)
    stats = {**result.tree.stats.as_dict(), "max_leaf": max_leaf, "quality": quality}
    return _classified_result("embree-sah", volume, mode, bricks, result.tree, result.timings_ms, "builder", stats)


def _build_grid(name: str, volume, tf, mode, max_radius: int) -> BuildResult:
    grid, info = engine.build_grid(volume, tf, mode=mode, max_radius=max_radius)
    return _engine_result(name, volume, mode, grid, info, grid.stats())


@register("grid-dda")
def _build_grid_dda(volume, tf, mode) -> BuildResult:
    return _build_grid("grid-dda", volume, tf, mode, 1)


@register("grid-distance")
def _build_grid_distance(volume, tf, mode, max_radius: int = 8) -> BuildResult:
    return _build_grid("grid-distance", volume, tf, mode, max_radius)


def _build_ploc(radius: int):
    def builder(volume, tf, mode) -> BuildResult:
        tree, info = engine.build_ploc(volume, tf, mode=mode, radius=radius)
        return _engine_result(f"ploc-r{radius}", volume, mode, tree, info, {**tree.stats.as_dict(), "radius": radius})

    return builder


for _radius in PLOC_RADII:
    register(f"ploc-r{_radius}")(_build_ploc(_radius))


def _build_obvhs(preset: str):
    def builder(volume, tf, mode, max_prims_per_leaf: int | None = 1, repeats: int = 1) -> BuildResult:
        bricks = volume.classify(tf, mode=mode)
        result = obvhs.build(
            bricks, preset, max_prims_per_leaf=max_prims_per_leaf, repeats=repeats, backend=volume.backend
        )
        stats = result.tree.stats.as_dict()
        stats["preset_params"] = result.report.get("params", {})
        stats["build_threads"] = result.report.get("build_threads")
        stats["max_prims_per_leaf"] = result.report["params"]["max_prims_per_leaf"]
        name = f"obvhs-{preset}"
        return _classified_result(name, volume, mode, bricks, result.tree, result.timings_ms, "builder", stats)

    return builder


for _preset in OBVHS_PRESETS:
    register(f"obvhs-{_preset}")(_build_obvhs(_preset))
