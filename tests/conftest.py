"""Shared fixtures: backends (cpu always, cuda under the `gpu` marker), the slow-test switch,
and image comparison that writes image, reference and difference PNGs on a mismatch."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

ARTIFACTS = Path(os.environ.get("BVHBENCH_TEST_ARTIFACTS", Path(__file__).resolve().parent.parent / "test-artifacts"))


def pytest_addoption(parser):
    parser.addoption("--runslow", action="store_true", default=False, help="also run tests marked slow")


def pytest_collection_modifyitems(config, items):
    if config.getoption("--runslow") or "slow" in (config.getoption("-m") or ""):
        return
    skip = pytest.mark.skip(reason="slow: use --runslow or -m slow")
    for item in items:
        if item.get_closest_marker("slow") is not None:
            item.add_marker(skip)


def _cuda_ready() -> bool:
    import engine

    return "cuda" in engine.available_backends()


BACKENDS = ["cpu", pytest.param("cuda", marks=pytest.mark.gpu)]


@pytest.fixture(params=BACKENDS)
def backend(request):
    """Each engine backend; cuda is skipped where no GPU or no cuda build exists."""
    if request.param == "cuda" and not _cuda_ready():
        pytest.skip("no CUDA backend/GPU here")
    return request.param


def _to_png(img: np.ndarray, path: Path) -> None:
    from PIL import Image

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


@pytest.fixture(scope="module")
def dataset_cache(tmp_path_factory):
    """A dataset cache (BVHBENCH_CACHE) shared by a module's runs, set before any cluster worker starts
    (generation is deterministic from the seed)."""
    path = tmp_path_factory.getbasetemp() / "bvhbench-datasets"
    path.mkdir(exist_ok=True)
    old = os.environ.get("BVHBENCH_CACHE")
    os.environ["BVHBENCH_CACHE"] = str(path)
    yield path
    if old is None:
        os.environ.pop("BVHBENCH_CACHE", None)
    else:
        os.environ["BVHBENCH_CACHE"] = old


def build_brick_lbvh(volume, tf, **kw):
    """engine.build_lbvh with the paper's one brick per leaf, for tests of the Karras tree itself
    (build_lbvh's default shape merges exact boxes)."""
    import engine

    kw.setdefault("leaves", "brick")
    return engine.build_lbvh(volume, tf, **kw)
