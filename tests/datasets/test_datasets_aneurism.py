"""Aneurism-like generator: determinism, geometry requirements, contrast look, sparsity of the presets."""

from __future__ import annotations

import numpy as np
import pytest

from datasets_gen import aneurism, presets, sparsity
from datasets_gen.vessel_tree import grow_tree


@pytest.fixture(scope="module")
def volume():
    return aneurism.generate(256, seed=0)


def test_same_seed_same_bytes_and_seed_matters(volume):
    again = aneurism.generate(256, seed=0)
    other = aneurism.generate(256, seed=1)
    assert volume.array.tobytes() == again.array.tobytes()
    assert volume.array.tobytes() != other.array.tobytes()


def test_shape_dtype(volume):
    assert volume.array.shape == (256, 256, 256)
    assert volume.array.dtype == np.uint8 and volume.array.flags.c_contiguous
    assert volume.name == "aneurism"
    as_float = aneurism.generate(64, seed=0, dtype="float32")
    assert as_float.array.dtype == np.float32 and as_float.array.shape == (64, 64, 64)
    with pytest.raises(ValueError, match="dtype"):
        aneurism.generate(64, seed=0, dtype="uint16")


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_tree_geometry(seed):
    tree = grow_tree(256, np.random.default_rng(seed))
    assert len(tree.bifurcations) >= 20
    assert len(tree.aneurysms) >= 2
    radii = [s.r0 for s in tree.segments] + [s.r1 for s in tree.segments]
    assert 0.7 <= min(radii) <= 1.5
    assert 6.0 <= max(radii) <= 8.0
    for sac in tree.aneurysms:
        assert sac.radius > sac.neck_radius


def test_contrast_enhanced_look(volume):
    array = volume.array
    assert np.median(array) < 40
    bright = array >= 150
    assert 0.002 < bright.mean() < 0.05
    assert np.percentile(array[bright], 50) > 180
    background = array[array < 100]
    assert background.std() > 2.0


def test_sparsity(volume):
    fractions = {
        p: sparsity.nonempty_brick_fraction(volume.array, presets.get("aneurism", p)) for p in presets.PRESET_NAMES
    }
    assert 0.01 <= fractions["sparse"] <= 0.10
    assert fractions["dense"] == 1.0
    assert 0.0 < fractions["narrow"] <= fractions["sparse"] + 1e-9
