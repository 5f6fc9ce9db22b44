"""Image error metrics against a reference: RMSE, max abs, PSNR and the share of visibly wrong pixels.

All metrics are computed in float64 over the RGBA channels of images with values in [0, 1]
(peak 1 for PSNR). A pixel is "off" when the largest of its four channel differences exceeds
1/255, one step of an 8-bit display.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

OFF_THRESHOLD = 1.0 / 255.0


@dataclass(frozen=True)
class ImageError:
    """Error of an image against a reference; ``psnr`` is inf for identical images."""

    rmse: float
    max_abs: float
    psnr: float
    frac_off: float  # share of pixels whose largest channel difference exceeds 1/255
    pixels: int

    def as_dict(self) -> dict:
        """Plain dict for result rows."""
        return asdict(self)


def image_error(image, reference, mask=None) -> ImageError:
    """Metrics of ``image`` against ``reference`` (same shape, (..., 4)); ``mask`` selects pixels."""
    img = np.asarray(image, dtype=np.float64)
    ref = np.asarray(reference, dtype=np.float64)
    if img.shape != ref.shape:
        raise ValueError(f"image shape {img.shape} differs from the reference's {ref.shape}")
    if img.ndim < 1 or img.shape[-1] != 4:
        raise ValueError(f"images must have 4 channels (RGBA) in the last axis, got shape {img.shape}")
    diff = np.abs(img - ref).reshape(-1, 4)
    if mask is not None:
        diff = diff[np.asarray(mask, dtype=bool).ravel()]
    if diff.shape[0] == 0:
        return ImageError(0.0, 0.0, math.inf, 0.0, 0)
    if not np.all(np.isfinite(diff)):
        return ImageError(math.inf, math.inf, 0.0, 1.0, int(diff.shape[0]))
    rmse = float(np.sqrt(np.mean(diff * diff)))
    per_pixel = diff.max(axis=1)
    return ImageError(
        rmse=rmse,
        max_abs=float(per_pixel.max()),
        psnr=psnr(rmse),
        frac_off=float(np.count_nonzero(per_pixel > OFF_THRESHOLD) / per_pixel.size),
        pixels=int(per_pixel.size),
    )


def psnr(rmse: float, peak: float = 1.0) -> float:
    """Peak signal-to-noise ratio in dB of an RMSE (inf for 0)."""
    return math.inf if rmse == 0 else 20.0 * math.log10(peak / rmse)
