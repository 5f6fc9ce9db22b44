"""Image comparison against the naive reference, and the PNGs the report shows (renders, differences)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image

BACKGROUND = (0.06, 0.06, 0.08)


@dataclass(frozen=True)
class ImageComparison:
    """How an image differs from its reference: bitwise equality, max |difference|, differing pixels."""

    bitwise_equal: bool
    max_abs_diff: float
    differing_pixels: int
    pixels: int

    def as_row(self) -> dict:
        """Result-row fields."""
        return {
            "image_equal": self.bitwise_equal,
            "max_abs_diff": self.max_abs_diff,
            "differing_pixels": self.differing_pixels,
            "pixels": self.pixels,
        }


def compare_images(image: np.ndarray, reference: np.ndarray) -> ImageComparison:
    """Compares two RGBA float images of one shape; a pixel differs if any channel's bits differ."""
    if image.shape != reference.shape:
        raise ValueError(f"image shape {image.shape} differs from the reference's {reference.shape}")
    pixels = int(np.prod(image.shape[:2]))
    if np.array_equal(image, reference):
        return ImageComparison(True, 0.0, 0, pixels)
    differ = np.any(image != reference, axis=-1)
    diff = np.abs(image.astype(np.float64) - reference.astype(np.float64))
    return ImageComparison(False, float(np.nanmax(diff)), int(np.count_nonzero(differ)), pixels)


def display_rgb(image: np.ndarray, background=BACKGROUND) -> np.ndarray:
    """uint8 RGB of a premultiplied RGBA render composited over a background colour."""
    rgba = np.clip(np.nan_to_num(image.astype(np.float64)), 0.0, 1.0)
    rgb = rgba[..., :3] + (1.0 - rgba[..., 3:4]) * np.asarray(background)
    return (np.clip(rgb, 0.0, 1.0) * 255 + 0.5).astype(np.uint8)


def _fit(rgb: np.ndarray, max_edge: int | None) -> np.ndarray:
    """Downscales (box-like, PIL) so the longer edge is at most max_edge; returns uint8 RGB."""
    if not max_edge or max(rgb.shape[:2]) <= max_edge:
        return rgb
    h, w = rgb.shape[:2]
    scale = max_edge / max(h, w)
    size = (max(1, round(w * scale)), max(1, round(h * scale)))
    return np.asarray(Image.fromarray(rgb).resize(size, Image.Resampling.BOX))


def save_render_png(image: np.ndarray, path: Path, max_edge: int | None = 384) -> Path:
    """Writes a render as PNG (composited over the background, downscaled to max_edge)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(_fit(display_rgb(image), max_edge)).save(path, optimize=True)
    return path


def _max_pool_to(rgb: np.ndarray, shape: tuple) -> np.ndarray:
    """Downscales by taking the brightest pixel of each block, so single differing pixels stay visible."""
    h, w = rgb.shape[:2]
    th, tw = shape
    if (h, w) == (th, tw):
        return rgb
    rows = (np.arange(h) * th) // h
    cols = (np.arange(w) * tw) // w
    out = np.zeros((th, tw, 3), dtype=rgb.dtype)
    np.maximum.at(out, (rows[:, None], cols[None, :]), rgb)
    return out


def _halo(mask: np.ndarray, radius: int) -> np.ndarray:
    """The mask grown by `radius` pixels (square neighbourhood)."""
    grown = mask.copy()
    h, w = mask.shape
    for dy in range(-radius, radius + 1):
        for dx in range(-radius, radius + 1):
            src = mask[max(0, -dy) : h - max(0, dy), max(0, -dx) : w - max(0, dx)]
            grown[max(0, dy) : h - max(0, -dy), max(0, dx) : w - max(0, -dx)] |= src
    return grown


def difference_rgb(image: np.ndarray, reference: np.ndarray, halo_radius: int = 3) -> np.ndarray:
    """uint8 RGB map of max-channel |image - reference|: black where equal, magenta where the bits differ
    by less than 1/255, then a yellow-to-white ramp scaled to the largest difference; a dark red halo of
    `halo_radius` pixels around differing pixels makes single ones visible."""
    diff = np.abs(image.astype(np.float64) - reference.astype(np.float64)).max(axis=-1)
    differ = np.any(image != reference, axis=-1)
    out = np.zeros(diff.shape + (3,), dtype=np.float64)
    scale = float(diff.max()) or 1.0
    level = np.sqrt(diff / scale)
    out[..., 0] = np.where(differ, 1.0, 0.0)
    out[..., 1] = np.where(differ, 0.35 + 0.65 * level, 0.0)
    out[..., 2] = np.where(differ, np.where(diff < 1.0 / 255.0, 1.0, level), 0.0)
    if halo_radius > 0:
        ring = _halo(differ, halo_radius) & ~differ
        out[ring] = (0.45, 0.0, 0.0)
    return (out * 255 + 0.5).astype(np.uint8)


def save_difference_png(image: np.ndarray, reference: np.ndarray, path: Path, max_edge: int | None = 256) -> Path:
    """Writes one PNG with three panels: reference, image, and their difference map."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    panels = [_fit(display_rgb(reference), max_edge), _fit(display_rgb(image), max_edge)]
    diff = _max_pool_to(difference_rgb(image, reference), panels[0].shape[:2])
    gap = np.full((panels[0].shape[0], 4, 3), 255, dtype=np.uint8)
    Image.fromarray(np.concatenate([panels[0], gap, panels[1], gap, diff], axis=1)).save(path, optimize=True)
    return path
