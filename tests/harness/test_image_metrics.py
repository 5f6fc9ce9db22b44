"""Image error metrics: RMSE, max abs, PSNR and the share of pixels off by more than 1/255."""

import math

import numpy as np
import pytest

from harness.accuracy.image_metrics import OFF_THRESHOLD, image_error, psnr


def test_identical_images():
    img = np.random.default_rng(0).uniform(0, 1, (5, 7, 4)).astype(np.float32)
    e = image_error(img, img.astype(np.float64))
    assert e.rmse == 0 and e.max_abs == 0 and e.psnr == math.inf and e.frac_off == 0 and e.pixels == 35


def test_known_values():
    ref = np.zeros((2, 2, 4))
    img = ref.copy()
    img[0, 0, 0] = 0.5  # one channel of one pixel
    img[1, 1, :] = 0.1  # all channels of another
    e = image_error(img, ref)
    assert e.max_abs == 0.5
    assert math.isclose(e.rmse, math.sqrt((0.25 + 4 * 0.01) / 16))
    assert math.isclose(e.psnr, -20 * math.log10(e.rmse))
    assert e.frac_off == 0.5


def test_off_threshold_is_strict_and_per_channel_max():
    ref = np.zeros((1, 3, 4))
    img = ref.copy()
    img[0, 0, 2] = OFF_THRESHOLD  # exactly 1/255: not off
    img[0, 1, 3] = np.nextafter(OFF_THRESHOLD, 1)  # just above, in alpha only
    img[0, 2, :] = OFF_THRESHOLD * 0.9
    assert image_error(img, ref).frac_off == pytest.approx(1 / 3)


def test_mask_selects_pixels():
    ref = np.zeros((2, 2, 4))
    img = ref.copy()
    img[0, 1] = 1.0
    mask = np.array([[True, False], [True, True]])
    e = image_error(img, ref, mask)
    assert e.pixels == 3 and e.max_abs == 0
    assert image_error(img, ref, np.zeros((2, 2), bool)).pixels == 0


def test_non_finite_and_shape_errors():
    ref = np.zeros((1, 1, 4))
    bad = ref.copy()
    bad[0, 0, 1] = np.nan
    e = image_error(bad, ref)
    assert e.rmse == math.inf and e.frac_off == 1.0
    with pytest.raises(ValueError, match="shape"):
        image_error(np.zeros((1, 2, 4)), ref)
    with pytest.raises(ValueError, match="4 channels"):
        image_error(np.zeros((1, 1, 3)), np.zeros((1, 1, 3)))


def test_psnr():
    assert psnr(0.0) == math.inf
    assert psnr(0.1) == pytest.approx(20.0)
    assert psnr(0.5, peak=0.5) == pytest.approx(0.0)
