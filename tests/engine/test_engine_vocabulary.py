"""The engine's vocabulary (engine.vocabulary) is the compiled module's: Python's names are the
extension's values, every built backend exports the same ones, and the limits are the ones C++
enforces."""

from __future__ import annotations

import numpy as np
import pytest

import engine
from engine import _backend, vocabulary
from engine.scenes import blobs, threshold_tf


def test_python_names_are_the_extensions():
    core = _backend.core("cpu")
    assert engine.PHASES == tuple(core.LBVH_PHASES) and engine.PLOC_PHASES == tuple(core.PLOC_PHASES)
    assert engine.GRID_PHASES == tuple(core.GRID_PHASES) and engine.BRICK_SIZES == tuple(core.BRICK_SIZES)
    assert engine.CLASSIFY_MODES == {m.name: int(m) for m in core.ClassifyMode}
    assert engine.tree_validation.STACK_SIZE == core.TRAVERSAL_STACK_SIZE
    assert engine.camera.ORTHOGRAPHIC == core.CAMERA_ORTHOGRAPHIC != engine.camera.PERSPECTIVE
    assert {np.dtype(d).name for d in engine.volume.VOXEL_DTYPES} == {"uint8", "uint16", "float32"}


def test_every_backend_exports_the_same_vocabulary(backend):
    names = (
        "LBVH_PHASES",
        "PLOC_PHASES",
        "GRID_PHASES",
        "BRICK_SIZES",
        "TREE_WIDTHS",
        "TRAVERSAL_STACK_SIZE",
        "ANCHOR_SAMPLES",
        "MAX_GRID_RADIUS",
        "CAMERA_ORTHOGRAPHIC",
        "CAMERA_PERSPECTIVE",
        "MAX_IMAGE_SIDE",
    )
    cpu, other = _backend.core("cpu"), _backend.core(backend)
    assert all(getattr(cpu, n) == getattr(other, n) for n in names)
    for enum in ("VoxelType", "ClassifyMode", "ClassifyPath", "RefitMode", "LeafShape", "RenderPath"):
        assert [(m.name, int(m)) for m in getattr(cpu, enum)] == [(m.name, int(m)) for m in getattr(other, enum)]


def test_the_limits_are_the_ones_cpp_enforces():
    volume = engine.Volume(blobs((24, 20, 28)))
    tf = threshold_tf()
    core = _backend.core("cpu")
    for width in vocabulary.TREE_WIDTHS:
        core.build_lbvh(
            volume._core, tf.table, *tf.domain, mode=core.ClassifyMode.range, shape=core.ShapeOptions(width=width)
        )
    for width in (3, 16):
        with pytest.raises(ValueError, match="width"):
            core.ShapeOptions(width=width)
    core.build_grid(volume._core, tf.table, tf.domain[0], tf.domain[1], 2, vocabulary.MAX_GRID_RADIUS)
    with pytest.raises(ValueError, match="max_radius"):
        core.build_grid(volume._core, tf.table, tf.domain[0], tf.domain[1], 2, vocabulary.MAX_GRID_RADIUS + 1)
    _, info = engine.build_lbvh(volume, tf, mode="vote", cache=False)
    assert tuple(info.phases) == vocabulary.PHASES and info.mode == "vote"
