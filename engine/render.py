"""render: naive marching, BVH traversal or brick-sequence marching of one image."""

from __future__ import annotations

import math
from dataclasses import dataclass


from . import _backend
from .camera import check_params
from .scene_key import check_scene
from .grid import MacrocellGrid
from .tree import BrickSequence, Tree
from .volume import Volume, check_tf

from .vocabulary import CLASSIFICATIONS, MAX_IMAGE_SAMPLES, MAX_SAMPLES_PER_RAY, MAX_SEGMENT_TABLE_ENTRIES, RenderPath

PATH_NAIVE, PATH_BVH, PATH_SEQUENCE, PATH_BVH_ORDERED, PATH_AUTO, PATH_GRID = (
    int(RenderPath.naive),
    int(RenderPath.bvh),
    int(RenderPath.sequence),
    int(RenderPath.bvh_ordered),
    int(RenderPath.automatic),
    int(RenderPath.grid),
)
PATH_CHOICES = ("auto", "bvh", "naive")
DEFAULT_CLASSIFICATION = CLASSIFICATIONS[0]  # "point": each sample through the opacity-corrected table


@dataclass
class RenderInfo:
    """Time and traversal statistics of one render (counters are the same on every backend; on
    the grid path fetches are cell reads, box_tests DDA steps and leaves the bricks marched)."""

    ms: float  # render time; with path choice "auto" the probe included
    path: str  # path that rendered: "naive", "bvh", "bvh-wide4", "bvh-wide8", "bvh-ordered", "sequence", "grid"
    samples: int  # samples taken over all rays
    leaves: int  # leaves (or sequence bricks) entered
    rays: int
    rays_hit: int  # rays that took at least one sample
    backend: str
    pixel_stats: dict | None = None
    fetches: int = 0  # node records loaded (binary: one per box test; wide: one per wide node entered)
    box_tests: int = 0  # ray/box slab tests
    rays_in_volume: int = 0  # rays whose segment enters the volume box (the per-ray denominator)
    choice: str = "forced"  # "auto": chosen by the cost model from a probe; "forced": as asked
    probe_rays: int = 0
    cost_naive: float = 0.0  # predicted cost per probe ray (naive-sample units), "auto" only
    cost_bvh: float = 0.0
    probe_ms: float = 0.0
    # "auto" only: the probe's summed counts (naive_samples, samples, skips, fetches, box_tests,
    # leaves, rays entering the volume), so that other cost weights can be judged on the same probe
    probe_counts: dict | None = None
    # jumps over empty bricks inside leaves that hold some (their samples are not taken)
    skips: int = 0
    # CPU: the samples went through a cell map (clear cells' samples counted, not interpolated)
    cell_map: bool = False
    cell_map_ms: float = 0.0  # the map's fill time (part of ms; not of probe_ms; 0 when the kept one was used)
    classification: str = DEFAULT_CLASSIFICATION  # "point" or "preintegrated" (segments between samples)
    # "preintegrated": time to build the segment table for this TF and step (0 when reused), not in ms
    preintegration_ms: float = 0.0

    def per_ray(self) -> dict:
        """Counters per ray entering the volume: fetches, box tests, leaves, samples."""
        n = self.rays_in_volume or 1
        return {
            "fetches": self.fetches / n,
            "box_tests": self.box_tests / n,
            "leaves": self.leaves / n,
            "samples": self.samples / n,
            "skips": self.skips / n,
        }


def _check_step(volume, step):
    step = float(step)
    if not (math.isfinite(step) and step > 0):
        raise ValueError(f"step must be positive and finite, got {step!r}")
    if _ray_samples(volume, step) > MAX_SAMPLES_PER_RAY:
        raise ValueError(f"step {step} gives more than 2^31 samples on a ray through {volume.dims}")
    return step


def _ray_samples(volume, step) -> float:
    """Samples on a ray along the volume box's diagonal at `step` voxels."""
    return math.sqrt(sum(d * d for d in volume.dims)) / step


def _check_image_work(volume, cam, step):
    samples = cam["width"] * cam["height"] * _ray_samples(volume, step)
    if samples > MAX_IMAGE_SAMPLES:
        raise ValueError(
            f"a {cam['width']}x{cam['height']} image at step {step} through {volume.dims} would take {samples:.3g} "
            f"samples, more than the limit of 2^40 ({MAX_IMAGE_SAMPLES:.3g}); use a larger step or a smaller image"
        )


def _check_ert(ert):
    if ert is None or ert is False or ert == 0:
        return 2.0
    ert = float(ert)
    if not 0 < ert <= 1:
        raise ValueError(f"ert (early termination opacity) must be in (0, 1] or None, got {ert!r}")
    return ert


def _check_camera(camera, volume):
    if not hasattr(camera, "params"):
        raise TypeError(f"expected an engine camera, got {type(camera).__name__}")
    return check_params(camera.params(), volume)


def render(
    volume: Volume,
    tf,
    camera,
    accel=None,
    step: float = 0.5,
    ert=0.99,
    force_bvh: bool = False,
    pixel_stats: bool = False,
    path: str = "auto",
    classification: str = DEFAULT_CLASSIFICATION,
    cell_map: bool = True,
):
    """Renders `volume` through `tf` from `camera`; returns (float32 RGBA image (H, W, 4), RenderInfo).

    accel: None (naive marching), a Tree (BVH traversal), a BrickSequence or a MacrocellGrid
    (the grid DDA; `path` "auto" and "bvh" take the grid, "naive" ignores it). A tree whose
    siblings all separate by a plane uses the stack traversal (binary or wide, as built); one
    with overlapping siblings (PLOC trees) the ordered best-first traversal, whose leaves must
    be disjoint. With a stack-traversed tree, `path` chooses: "auto" (default) traces a probe
    of about 4096 rays with the tree and renders with naive marching or the tree, whichever
    the engine's cost model predicts faster (engine/include/bvh/render/path_cost.h); "bvh" always
    traverses the tree (as does `force_bvh`); "naive" ignores it. The image is the same either
    way. `step` is in voxels; `ert` is the early-termination opacity (None: off).
    `classification`: "point" (default) classifies each sample through the opacity-corrected
    table; "preintegrated" each segment between consecutive samples through a 2-D table built by
    the engine when the TF or step changes (engine/include/bvh/render/preintegration.h; its build time
    is `RenderInfo.preintegration_ms`). Every accelerator gives naive marching's image either way. `cell_map`
    (CPU, uint8 volumes): skip the samples of cells the table certainly clears uninterpolated
    (engine/include/bvh/render/cell_occupancy.h; pre-integrated, those whose segment is clear too); False
    renders without it, for checks and timing comparisons. The image is the same either way.
    """
    if not isinstance(cell_map, bool):
        raise TypeError(f"cell_map must be True or False, got {cell_map!r}")
    if not isinstance(volume, Volume):
        raise TypeError(f"expected an engine.Volume, got {type(volume).__name__}")
    check_tf(tf)
    step = _check_step(volume, step)
    ert = _check_ert(ert)
    cam = _check_camera(camera, volume)
    _check_image_work(volume, cam, step)
    if path not in PATH_CHOICES:
        raise ValueError(f"path must be one of {PATH_CHOICES}, got {path!r}")
    if force_bvh:
        path = "bvh"
    _check_classification(classification, tf)
    module = _backend.core(volume.backend)
    tree_core, seq_offsets, seq_bricks, grid_core, code, choice = _accelerator_inputs(accel, volume, tf, cam, path)
    with volume.lock:
        out = module.render(
            volume._core,
            tf.table,
            *tf.domain,
            camera=module.Camera(**cam),
            path=module.RenderPath(code),
            step=step,
            ert=ert,
            tree=tree_core,
            seq_offsets=seq_offsets,
            seq_bricks=seq_bricks,
            grid=grid_core,
            pixel_stats=bool(pixel_stats),
            classification=module.SampleClassification[classification],
            cell_map=cell_map,
        )
    if out.queue_overflows:
        raise RuntimeError(
            f"ordered traversal queue overflowed on {out.queue_overflows} rays; the tree is too "
            "deep or overlapping for exact ordered traversal"
        )
    info = RenderInfo(
        ms=float(out.ms),
        path=_path_name(int(out.path), accel.layout if tree_core is not None else None),
        samples=int(out.samples),
        leaves=int(out.leaves),
        rays=cam["width"] * cam["height"],
        rays_hit=int(out.rays_hit),
        backend=volume.backend,
        pixel_stats=out.pixel_stats,
        fetches=int(out.fetches),
        box_tests=int(out.box_tests),
        skips=int(out.skips),
        rays_in_volume=int(out.rays_in_volume),
        choice=choice,
        probe_rays=int(out.probe_rays),
        cost_naive=float(out.cost_naive),
        cost_bvh=float(out.cost_bvh),
        probe_ms=float(out.probe_ms),
        cell_map=bool(out.cell_map),
        cell_map_ms=float(out.cell_map_ms),
        probe_counts=out.probe_counts if choice == "auto" else None,
        classification=classification,
        preintegration_ms=float(out.preintegration_ms),
    )
    return out.image, info


def _accelerator_inputs(accel, volume, tf, cam, path):
    """What the engine's render takes of `accel` (checked against the volume, TF and camera):
    (tree core, sequence offsets, sequence bricks, grid core, render path code, "auto" or "forced")."""
    tree_core, seq_offsets, seq_bricks, grid_core = None, None, None, None
    code, choice = PATH_NAIVE, "forced"
    if isinstance(accel, (Tree, BrickSequence)):
        _check_grid(volume, accel.bricks)
        check_scene(accel.scene, volume, tf, f"{type(accel).__name__} {accel.builder!r}")
    if isinstance(accel, Tree):
        stats = accel.validate()
        if not stats.separable and not stats.disjoint_leaves:
            raise ValueError(
                f"tree {accel.builder!r} has overlapping siblings ({stats.overlapping_siblings} nodes) and "
                "overlapping leaves: no front-to-back order exists"
            )
        if path != "naive":
            tree_core = accel.core_for(volume.backend)
            if not stats.separable:
                code = PATH_BVH_ORDERED
            elif path == "auto":
                code, choice = PATH_AUTO, "auto"
            else:
                code = PATH_BVH
    elif isinstance(accel, BrickSequence):
        if accel.rays != cam["width"] * cam["height"]:
            raise ValueError(f"brick sequence has {accel.rays} rays, the camera {cam['width'] * cam['height']}")
        code = PATH_SEQUENCE
        seq_offsets, seq_bricks = accel.offsets, accel.linear_ids()
    elif isinstance(accel, MacrocellGrid):
        _check_grid(volume, accel)
        if accel.dims != volume.dims:
            raise ValueError(f"grid was built for a volume of {accel.dims} voxels, this one has {volume.dims}")
        if accel.backend != volume.backend:
            raise ValueError(f"grid was built on backend {accel.backend!r}, the volume is on {volume.backend!r}")
        check_scene(accel.scene, volume, tf, f"grid {accel.builder!r}")
        if path != "naive":
            code, grid_core = PATH_GRID, accel._core
    elif accel is not None:
        raise TypeError(
            "accel must be None, an engine.Tree, an engine.BrickSequence or an engine.MacrocellGrid, "
            f"got {type(accel).__name__}"
        )
    return tree_core, seq_offsets, seq_bricks, grid_core, code, choice


def _check_classification(classification, tf):
    if classification not in CLASSIFICATIONS:
        raise ValueError(f"classification must be one of {CLASSIFICATIONS}, got {classification!r}")
    if classification != DEFAULT_CLASSIFICATION and tf.size > MAX_SEGMENT_TABLE_ENTRIES:
        raise ValueError(
            f"pre-integration takes transfer functions of at most {MAX_SEGMENT_TABLE_ENTRIES} entries, got {tf.size}"
        )


def _path_name(code: int, layout) -> str:
    """The name of render path `code` (the stack traversal's from the tree's layout tag)."""
    if code == PATH_BVH:
        return layout.stack_path
    return {PATH_NAIVE: "naive", PATH_SEQUENCE: "sequence", PATH_BVH_ORDERED: "bvh-ordered", PATH_GRID: "grid"}[code]


def _check_grid(volume, bricks):
    if bricks.brick_dims != volume.brick_dims or bricks.brick_size != volume.brick_size:
        raise ValueError(
            f"accelerator was built for brick grid {bricks.brick_dims} (size {bricks.brick_size}), "
            f"the volume has {volume.brick_dims} (size {volume.brick_size})"
        )


def ray_setup(volume: Volume, camera, step: float = 0.5) -> dict:
    """Voxel-space segment of every pixel's ray: entry (H,W,3), dir (H,W,3), length (H,W), samples (H,W)."""
    step = _check_step(volume, step)
    module = _backend.core(volume.backend)
    cam = _check_camera(camera, volume)
    with volume.lock:
        out = module.ray_setup(volume._core, module.Camera(**cam), step)
    return {"entry": out.entry, "dir": out.dir, "length": out.length, "samples": out.samples}
