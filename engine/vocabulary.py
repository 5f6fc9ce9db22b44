"""The engine's vocabulary, read from the compiled module (engine/bindings/bind_constants.cpp):
voxel types, classification modes and paths, refit modes, leaf shapes, render paths, camera
kinds, phase names and limits. Both backends compile the same definitions; the cpu module is
always built, so the names are read from it. Nothing here is written down a second time."""

from __future__ import annotations

from . import _backend

_core = _backend._import("cpu")


def _codes(enum) -> dict:
    """{name: code} of a nanobind enum, in code order."""
    return {member.name: int(member) for member in sorted(enum, key=int)}


VOXEL_TYPES = _codes(_core.VoxelType)  # {"u8": 0, "u16": 1, "f32": 2}
CLASSIFY_MODES = _codes(_core.ClassifyMode)  # {"paper": 0, "vote": 1, "range": 2}
DEFAULT_MODE = "range"  # the classification every build, suite and builder defaults to (exact, fewest bricks)
CLASSIFY_PATHS = tuple(_codes(_core.ClassifyPath))
REFIT_MODES = _codes(_core.RefitMode)
LEAF_SHAPES = _codes(_core.LeafShape)
CLASSIFICATIONS = tuple(_codes(_core.SampleClassification))  # ("point", "preintegrated"): render(classification=)
RenderPath = _core.RenderPath  # IntEnum: naive, bvh, sequence, bvh_ordered, automatic, grid
CAMERA_ORTHOGRAPHIC = int(_core.CAMERA_ORTHOGRAPHIC)
CAMERA_PERSPECTIVE = int(_core.CAMERA_PERSPECTIVE)
MAX_IMAGE_SIDE = int(_core.MAX_IMAGE_SIDE)  # pixels per image side
PHASES = tuple(_core.LBVH_PHASES)  # build_lbvh, pipeline order ("cache_check" may follow)
PLOC_PHASES = tuple(_core.PLOC_PHASES)
GRID_PHASES = tuple(_core.GRID_PHASES)
BRICK_SIZES = tuple(_core.BRICK_SIZES)
TREE_WIDTHS = tuple(_core.TREE_WIDTHS)
TRAVERSAL_STACK_SIZE = int(_core.TRAVERSAL_STACK_SIZE)  # deepest tree the traversal stack takes
ANCHOR_SAMPLES = int(_core.ANCHOR_SAMPLES)  # samples between double-precision position anchors
MAX_GRID_RADIUS = int(_core.MAX_GRID_RADIUS)  # largest distance-field radius of a cell grid
MAX_IMAGE_PIXELS = int(_core.MAX_IMAGE_PIXELS)  # pixels per image (a 4 GiB float32 RGBA image)
MAX_VOLUME_SIDE = int(_core.MAX_VOLUME_SIDE)  # voxels per volume axis
SPACING_RANGE = tuple(_core.SPACING_RANGE)  # (least, largest) voxel spacing
MAX_ABS_ORIGIN = float(_core.MAX_ABS_ORIGIN)  # largest |origin| component
MIN_SPACING_PER_ORIGIN = float(_core.MIN_SPACING_PER_ORIGIN)  # spacing >= |origin| times this, per axis
MAX_SAMPLES_PER_RAY = int(_core.MAX_SAMPLES_PER_RAY)  # samples on a ray through the volume box
MAX_IMAGE_SAMPLES = int(_core.MAX_IMAGE_SAMPLES)  # samples of one image (pixels x samples per ray)
MAX_CAMERA_DIAGONALS = float(_core.MAX_CAMERA_DIAGONALS)  # eye and ortho extent, in volume diagonals
MAX_PLOC_RADIUS = int(_core.MAX_PLOC_RADIUS)  # largest PLOC search radius
MAX_WIDE_BRICKS_PER_AXIS = int(_core.MAX_WIDE_BRICKS_PER_AXIS)  # bricks per axis a wide tree addresses
MAX_SEGMENT_TABLE_ENTRIES = int(_core.MAX_SEGMENT_TABLE_ENTRIES)  # largest TF table pre-integration takes
