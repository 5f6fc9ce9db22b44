"""Image comparison with the naive reference and the report's render and difference PNGs."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from harness.accuracy.image_compare import compare_images, difference_rgb, save_difference_png, save_render_png


def image(seed=0, shape=(40, 30)):
    """A random premultiplied-looking RGBA float32 image."""
    return np.random.default_rng(seed).random(shape + (4,)).astype(np.float32)


def test_equal_images_and_single_ulp_differences():
    ref = image()
    assert compare_images(ref.copy(), ref).bitwise_equal
    other = ref.copy()
    other[3, 4, 2] = np.nextafter(other[3, 4, 2], np.float32(2))
    other[10, 0, 0] += 0.25
    c = compare_images(other, ref)
    assert not c.bitwise_equal and c.differing_pixels == 2 and c.pixels == 40 * 30
    assert c.max_abs_diff == pytest.approx(0.25, rel=1e-6)
    with pytest.raises(ValueError):
        compare_images(ref[:-1], ref)


def test_difference_map_marks_every_differing_pixel_even_when_downscaled(tmp_path):
    ref = image(shape=(400, 300))
    other = ref.copy()
    other[123, 45, 1] = np.nextafter(other[123, 45, 1], np.float32(2))
    d = difference_rgb(other, ref, halo_radius=0)
    assert d[123, 45].any() and d.sum(axis=-1).astype(bool).sum() == 1
    ringed = difference_rgb(other, ref, halo_radius=2)
    assert (ringed[123, 45] == d[123, 45]).all() and ringed.sum(axis=-1).astype(bool).sum() == 25
    path = save_difference_png(other, ref, tmp_path / "d.png", max_edge=64)
    png = np.asarray(Image.open(path))
    third = png[:, -png.shape[1] // 3 + 2 :]
    assert png.shape[0] <= 64 and third.any()  # the one-pixel difference survives the max-pooling


def test_render_png_is_downscaled_rgb(tmp_path):
    path = save_render_png(image(shape=(600, 300)), tmp_path / "r.png", max_edge=200)
    with Image.open(path) as im:
        assert im.size == (100, 200) and im.mode == "RGB"
