"""Compensated transmittance (engine/include/bvh/core/compensated.h): the float32 opacity of a long ray stays
within 1e-5 relative of float64 on the same sample grid, where a plain float32 product drifts past it; and
images at step 0.05 within 1e-5 of float64, for point and pre-integrated classification alike."""

import numpy as np
import pytest

import engine
from harness.accuracy.reference_renderer import render_reference
from tests.helpers.scenes import VOXEL_TYPE_SCENES

LONG_RAY_SAMPLES = 15_000
RELATIVE_TARGET = 1e-5


def long_column(nz=1500):
    """A 1x1xnz float32 column of one value and a TF of alpha 2e-5 per voxel there: one ray of
    LONG_RAY_SAMPLES samples at step nz / LONG_RAY_SAMPLES, each of opacity about 2e-6, total about 0.03.
    Equal opacities make a plain product's rounding drift one way, the worst case for it."""
    arr = np.full((nz, 1, 1), 128.0, np.float32)
    tf = engine.TransferFunction.from_points([(0, 0.2, 0.4, 0.8, 0.0), (255, 1.0, 0.8, 0.4, 4e-5)], (0, 255), n=256)
    cam = engine.OrthoCamera((0.5, 0.5, -2.0), (0, 0, 1), (0, 1, 0), 1, 1, 1.0)
    return arr, tf, cam, nz / LONG_RAY_SAMPLES


def plain_float32_opacity(alphas):
    """1 - T of the uncompensated float32 product T <- T - T * a, sample by sample."""
    t = np.float32(1.0)
    for a in alphas.astype(np.float32):
        t = np.float32(t - np.float32(t * a))
    return 1.0 - float(t)


def test_long_ray_opacity_is_within_1e5_relative_of_float64():
    arr, tf, cam, step = long_column()
    vol = engine.Volume(arr)
    image, info = engine.render(vol, tf, cam, step=step, ert=None)
    assert abs(info.samples - LONG_RAY_SAMPLES) <= 1
    ref = render_reference(arr, tf, cam, step=step, rule="engine")
    alpha, ref_alpha = float(image[0, 0, 3]), float(ref[0, 0, 3])
    assert 0.01 < ref_alpha < 0.1
    assert abs(alpha - ref_alpha) / ref_alpha <= RELATIVE_TARGET
    np.testing.assert_allclose(image[0, 0, :3], ref[0, 0, :3], rtol=RELATIVE_TARGET, atol=1e-7)


def test_a_plain_product_would_drift_on_that_ray():
    """The same ray's per-sample opacities through an uncompensated float32 product: the scene is one on
    which the bound above is not met by chance."""
    arr, tf, cam, step = long_column()
    corrected = tf.opacity_corrected(step)
    x = 128.0 / 255.0 * (tf.size - 1)
    alpha = np.interp(x, np.arange(tf.size), corrected[:, 3].astype(np.float64))
    alphas = np.full(LONG_RAY_SAMPLES, np.float32(alpha))
    exact = 1.0 - (1.0 - float(alphas[0])) ** LONG_RAY_SAMPLES
    assert abs(plain_float32_opacity(alphas) - exact) / exact > 3 * RELATIVE_TARGET


SCENES = VOXEL_TYPE_SCENES


@pytest.mark.parametrize("name", list(SCENES))
def test_images_at_step_005_are_within_1e5_of_float64(name):
    make, tf = SCENES[name]
    arr = make()
    vol = engine.Volume(arr)
    for cam in (engine.OrthoCamera.fit(vol, 16, 14, (25, 35, 5)), engine.PerspectiveCamera.fit(vol, 14, 16)):
        image, _ = engine.render(vol, tf, cam, step=0.05, ert=None)
        ref = render_reference(arr, tf, cam, step=0.05, rule="engine")
        assert image[..., 3].max() > 0.3
        assert np.abs(image - ref).max() <= RELATIVE_TARGET
