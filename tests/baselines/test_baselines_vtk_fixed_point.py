"""VTK's fixed-point ray caster as a reference: its image lines up with naive marching (PSNR), bad input is refused
with a clear error before VTK is touched, and a machine without VTK's offscreen window gives a reason, not a crash."""

from __future__ import annotations

import sys

import numpy as np
import pytest

import engine
from baselines import vtk_fixed_point
from baselines.vtk_fixed_point import FixedPointRenderer, offscreen_unavailable_reason, render_image
from engine.scenes import blobs, ramp_tf
from harness.accuracy.image_metrics import image_error

# Oblique views of these blobs measure 32-37.5 dB against naive (every dtype, unit and anisotropic spacing; the
# differences are VTK's sample grid, table rounding and 8-bit read-back), while the same image flipped on either axis
# measures 11-16 dB: 30 dB leaves margin and still fails any mis-framed image. (Axis-aligned views of this small,
# steep scene, 2.6 voxels per pixel, measure only 21-23 dB with no sub-pixel shift that would do better: the two
# sample grids then meet every feature edge in one phase, so the tests keep to oblique views.)
MIN_PSNR_DB = 30.0
SHAPE = (40, 36, 44)
CASES = {  # dtype -> value domain of the blobs (peak 230 in uint8 units, scaled for uint16)
    "uint8": (np.uint8, (0.0, 255.0)),
    "uint16": (np.uint16, (0.0, 65535.0)),
    "float32": (np.float32, (0.0, 255.0)),
}


@pytest.fixture(scope="module")
def offscreen():
    """Skips the module's rendering tests where VTK cannot open its offscreen window, with the reason."""
    reason = offscreen_unavailable_reason()
    if reason is not None:
        pytest.skip(reason)


def scene(dtype_name: str, spacing=(1.0, 1.0, 1.0)):
    """(array, tf, engine volume, camera) of sparse blobs under a ramp transfer function."""
    dtype, domain = CASES[dtype_name]
    array = blobs(shape=SHAPE, dtype=dtype, radius=6.0)
    tf = ramp_tf(threshold=domain[0] + 0.15 * (domain[1] - domain[0]), domain=domain)
    volume = engine.Volume(array, spacing=spacing)
    return array, tf, volume, engine.OrthoCamera.fit(volume, 48, 40, rotation=(20, 30, 0))


@pytest.mark.parametrize("dtype_name", sorted(CASES))
@pytest.mark.parametrize("spacing", [(1.0, 1.0, 1.0), (1.0, 0.8, 1.5)], ids=["unit", "anisotropic"])
def test_image_lines_up_with_naive(offscreen, dtype_name, spacing):
    array, tf, volume, camera = scene(dtype_name, spacing)
    naive, _ = engine.render(volume, tf, camera, step=0.5)
    image, result = render_image(array, tf, camera, spacing=spacing, step=0.5)
    assert image.shape == naive.shape and image.dtype == np.float32
    assert result.ms > 0 and result.threads == 1
    assert naive[..., 3].max() > 0.3  # the view shows the blobs
    psnr = image_error(image, naive).psnr
    assert psnr > MIN_PSNR_DB, psnr
    assert image_error(image[::-1], naive).psnr < MIN_PSNR_DB  # rows top first, as in the engine's images
    assert image_error(image[:, ::-1], naive).psnr < MIN_PSNR_DB


def test_renderer_serves_several_views_and_threads(offscreen):
    array, tf, volume, _ = scene("uint8")
    renderer = FixedPointRenderer(array, tf, step=0.5, threads=2)
    try:
        for rotation in ((30, 45, 0), (20, 30, 0)):
            camera = engine.OrthoCamera.fit(volume, 32, 24, rotation=rotation)
            naive, _ = engine.render(volume, tf, camera, step=0.5)
            changed = renderer.render(camera, tf_changed=True)
            drawn = renderer.render(camera, read_image=True)
            assert changed.image is None and changed.ms > 0 and drawn.threads == 2
            assert image_error(drawn.image, naive).psnr > MIN_PSNR_DB
    finally:
        renderer.close()


def test_bad_input_is_refused_with_a_clear_error():
    array, tf, volume, camera = scene("uint8")
    with pytest.raises(ValueError, match="unsupported voxel dtype int64"):
        FixedPointRenderer(array.astype(np.int64), tf)
    with pytest.raises(ValueError, match="3-D"):
        FixedPointRenderer(array[0], tf)
    broken = array.astype(np.float32)
    broken[3, 4, 5] = np.nan
    with pytest.raises(ValueError, match="NaN or Inf"):
        FixedPointRenderer(broken, tf)
    with pytest.raises(TypeError, match="engine.TransferFunction"):
        FixedPointRenderer(array, tf.table)
    with pytest.raises(ValueError, match="step must be positive"):
        FixedPointRenderer(array, tf, step=0.0)
    with pytest.raises(ValueError, match="threads must be a positive integer"):
        FixedPointRenderer(array, tf, threads=0)
    with pytest.raises(ValueError, match="spacing must be 3 finite positive numbers"):
        FixedPointRenderer(array, tf, spacing=(1.0, -1.0, 1.0))


def test_perspective_camera_is_refused(offscreen):
    array, tf, volume, _ = scene("uint8")
    renderer = FixedPointRenderer(array, tf)
    try:
        with pytest.raises(TypeError, match="OrthoCamera"):
            renderer.render(engine.PerspectiveCamera.fit(volume, 16, 16))
    finally:
        renderer.close()


def test_missing_vtk_gives_a_reason_not_a_crash(tmp_path, monkeypatch):
    shadow = tmp_path / "vtkmodules"
    shadow.mkdir()
    (shadow / "__init__.py").write_text("raise ImportError('vtk hidden by the test')\n")
    monkeypatch.setenv("PYTHONPATH", str(tmp_path))
    reason = offscreen_unavailable_reason()
    assert reason is not None and "vtk hidden by the test" in reason and "\n" not in reason
    monkeypatch.setitem(sys.modules, "vtkmodules", None)  # in this process too: a clear error, no window
    with pytest.raises(vtk_fixed_point.VtkUnavailableError, match="not importable"):
        FixedPointRenderer(*scene("uint8")[:2])
