"""Engine arguments and limits (issue 29, classes 3 and 4): bad camera and volume values are a
ValueError naming the field when they are given (not an AttributeError or a failure later), a
wide tree the record cannot address is refused at build with the reason, and host copies of wide
records are read-only like the other host arrays."""

from __future__ import annotations

import numpy as np
import pytest

import engine
from engine import vocabulary
from engine.scenes import threshold_tf
from tests.helpers.images import assert_images_equal


@pytest.mark.parametrize("forward", [[0, 0, -1e-300], [1e-300, 1e-300, -1e-300], [0, 0, -1e300]])
def test_tiny_and_huge_forward_vectors_are_normalised(scene, forward):
    volume, tf, cam = scene
    ortho = engine.OrthoCamera(cam.eye, forward, [0, 1, 0], 8, 8, cam.pixel_size)
    assert np.isclose(np.linalg.norm(ortho.forward), 1.0)
    engine.render(volume, tf, ortho)


def test_zero_forward_vector_is_refused():
    with pytest.raises(ValueError, match="forward direction must be non-zero"):
        engine.OrthoCamera([0, 0, 0], [0, 0, 0], [0, 1, 0], 8, 8, 1.0)


@pytest.mark.parametrize("field", ["eye", "forward", "right", "up"])
@pytest.mark.parametrize("value", [["a", "b", "c"], [1, 2], None, [np.nan, 0, 0]])
def test_assigning_a_bad_camera_vector_is_a_value_error(scene, field, value):
    _, _, cam = scene
    for camera in (engine.OrthoCamera.fit(scene[0], 8, 8), engine.PerspectiveCamera.fit(scene[0], 8, 8)):
        with pytest.raises(ValueError, match=f"camera {field}"):
            setattr(camera, field, value)


@pytest.mark.parametrize("value", [0, -1.0, float("nan"), "big", None])
def test_assigning_a_bad_pixel_size_is_a_value_error(scene, value):
    cam = engine.OrthoCamera.fit(scene[0], 8, 8)
    with pytest.raises(ValueError, match="camera pixel_size"):
        cam.pixel_size = value


@pytest.mark.parametrize("spacing, origin", [(1e-30, 1e30), (1e-20, 1e3), (1e-3, [0, 0, 1e7])])
def test_spacing_too_small_for_the_origin_is_refused_at_volume(spacing, origin):
    with pytest.raises(ValueError, match="below \\|origin\\|"):
        engine.Volume(np.zeros((4, 4, 4), np.uint8), spacing=spacing, origin=origin)


def test_spacing_fine_for_its_origin_frames_a_camera():
    volume = engine.Volume(np.zeros((4, 4, 4), np.uint8), spacing=1e-20, origin=1e-12)
    assert engine.OrthoCamera.fit(volume, 8, 8).pixel_size > 0


def test_wide_tree_beyond_uint16_brick_coordinates_is_refused_at_build():
    """65,536 bricks along x: the wide build says why it refuses; a binary tree renders it as naive does."""
    bricks = vocabulary.MAX_WIDE_BRICKS_PER_AXIS + 1
    data = np.zeros((4, 4, 4 * bricks), np.uint8)
    for start in range(0, data.shape[2], 9000):
        data[:, :, start : start + 2048] = 200  # slabs every 9000 voxels, wider than a pixel
    volume, tf = engine.Volume(data, brick_size=4), threshold_tf()
    for width in (4, 8):
        with pytest.raises(ValueError, match="uint16 brick coordinates: at most 65535 bricks per axis"):
            engine.build_lbvh(volume, tf, width=width, cache=False)
    tree, _ = engine.build_lbvh(volume, tf, cache=False)
    cam = engine.OrthoCamera([2.0 * bricks, 2, 100], [0, 0, -1], [0, 1, 0], 512, 1, 8.0 * bricks / 512)
    naive, _ = engine.render(volume, tf, cam, path="naive")
    image, info = engine.render(volume, tf, cam, tree, path="bvh")
    assert info.path == "bvh" and naive[..., 3].any()
    assert_images_equal(image, naive, "wide_limit_binary")


def test_wide_tree_records_are_read_only(scene):
    volume, tf, _ = scene
    tree, _ = engine.build_lbvh(volume, tf, cache=False, width=8)
    for array in (tree.wide.records, tree.wide.leaves):
        with pytest.raises(ValueError, match="read-only"):
            array[...] = 0
