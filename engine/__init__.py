"""bvhbench engine: LBVH for sparse volumes (Zellmann, Hellmann, Lang 2019) on CUDA and on the
CPU (Thrust OpenMP) from one source, with naive, BVH and brick-sequence ray marchers whose
images are equal bit for bit (docs/ARCHITECTURE.md, the exact-equality contract).

    vol = engine.Volume(array, spacing, origin, brick_size=8, backend="cpu")
    tf = engine.TransferFunction(table, domain)
    tree, info = engine.build_lbvh(vol, tf, mode="range")
    img, rinfo = engine.render(vol, tf, engine.OrthoCamera.fit(vol, 512, 512), accel=tree)
"""

from ._backend import BACKENDS, available_backends, device_info
from .build import NAMED_SHAPES, BuildInfo, CostWeights, build_lbvh, build_ploc, default_cost_weights, shape_name
from .grid import MacrocellGrid, build_grid
from .camera import OrthoCamera, PerspectiveCamera, rotation_matrix
from .render import DEFAULT_CLASSIFICATION, RenderInfo, ray_setup, render
from .scene_key import SceneKey, SceneMismatchError
from .transfer_function import TransferFunction
from .tree import BrickSequence, BrickSet, Tree, TreeLayout
from .tree_validation import TreeStats, validate_arrays
from .volume import BRICK_SIZES, CLASSIFY_MODES, Volume
from . import vocabulary
from .vocabulary import CLASSIFICATIONS, DEFAULT_MODE, GRID_PHASES, PHASES, PLOC_PHASES

__all__ = [
    "BACKENDS",
    "available_backends",
    "device_info",
    "NAMED_SHAPES",
    "shape_name",
    "PHASES",
    "PLOC_PHASES",
    "build_ploc",
    "BuildInfo",
    "build_lbvh",
    "CostWeights",
    "default_cost_weights",
    "OrthoCamera",
    "PerspectiveCamera",
    "rotation_matrix",
    "GRID_PHASES",
    "MacrocellGrid",
    "build_grid",
    "CLASSIFICATIONS",
    "DEFAULT_CLASSIFICATION",
    "RenderInfo",
    "ray_setup",
    "render",
    "SceneKey",
    "SceneMismatchError",
    "TransferFunction",
    "BrickSequence",
    "BrickSet",
    "Tree",
    "TreeLayout",
    "TreeStats",
    "validate_arrays",
    "BRICK_SIZES",
    "CLASSIFY_MODES",
    "DEFAULT_MODE",
    "Volume",
    "vocabulary",
]
