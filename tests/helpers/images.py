"""Image comparison for tests: bit-for-bit equality that writes image, reference and difference PNGs on a
mismatch (under test-artifacts/, or BVHBENCH_TEST_ARTIFACTS)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from PIL import Image

from tests.helpers import REPO_ROOT

ARTIFACTS = Path(os.environ.get("BVHBENCH_TEST_ARTIFACTS", REPO_ROOT / "test-artifacts"))


def _to_png(img: np.ndarray, path: Path) -> None:
    rgba = np.clip(np.nan_to_num(img), 0.0, 1.0)
    Image.fromarray((rgba * 255 + 0.5).astype(np.uint8), mode="RGBA").save(path)


def save_mismatch(name: str, img: np.ndarray, ref: np.ndarray) -> Path:
    """Writes NAME_image.png, NAME_reference.png and NAME_diff.png (scaled |diff|) under test-artifacts/."""
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in name)
    _to_png(img, ARTIFACTS / f"{safe}_image.png")
    _to_png(ref, ARTIFACTS / f"{safe}_reference.png")
    diff = np.abs(img.astype(np.float64) - ref)
    scale = diff.max() or 1.0
    d = np.zeros_like(img)
    d[..., :3] = diff[..., :3].max(axis=-1, keepdims=True) / scale
    d[..., 3] = 1.0
    _to_png(d, ARTIFACTS / f"{safe}_diff.png")
    return ARTIFACTS


def assert_images_equal(img: np.ndarray, ref: np.ndarray, name: str) -> None:
    """Bit-for-bit image equality; on failure the three PNGs are written and the diff summarised."""
    assert img.shape == ref.shape and img.dtype == ref.dtype
    if np.array_equal(img, ref):
        return
    where = save_mismatch(name, img, ref)
    bad = np.any(img != ref, axis=-1)
    raise AssertionError(
        f"{name}: {int(bad.sum())} pixels differ, max abs diff "
        f"{float(np.abs(img - ref).max()):.3g}; images written to {where}"
    )
