"""Transfer-function presets and the brick-emptiness rule used for sparsity, checked against the engine's `range` mode."""

from __future__ import annotations

import numpy as np
import pytest

import engine
from datasets_gen import presets, sparsity
from datasets_gen.presets import TransferFunctionPreset


@pytest.mark.parametrize("dataset", presets.DATASET_NAMES)
@pytest.mark.parametrize("name", presets.PRESET_NAMES)
@pytest.mark.parametrize("dtype", ["uint8", "float32"])
def test_preset_tables_are_valid(dataset, name, dtype):
    preset = presets.get(dataset, name, dtype=dtype)
    assert isinstance(preset, TransferFunctionPreset)
    assert preset.table.dtype == np.float32 and preset.table.ndim == 2 and preset.table.shape[1] == 4
    assert preset.table.min() >= 0.0 and preset.table.max() <= 1.0
    lo, hi = preset.domain
    assert hi > lo
    assert preset.entry_values()[0] == lo and preset.entry_values()[-1] == pytest.approx(hi)
    alpha = preset.table[:, 3]
    if name == "dense":
        assert np.all(alpha > 0)
    elif name == "sparse":
        assert alpha[0] == 0 and alpha[-1] > 0
        assert np.all(np.diff(alpha) >= 0)
    else:
        visible = np.flatnonzero(alpha > 0)
        assert visible.size > 0 and alpha[0] == 0 and alpha[-1] == 0
        assert np.all(np.diff(visible) == 1)


def test_uint8_tables_have_one_entry_per_value():
    preset = presets.get("nbody", "sparse", "uint8")
    assert preset.table.shape == (256, 4) and preset.domain == (0.0, 255.0)


def test_nbody_float_table_matches_uint8_threshold():
    u8 = presets.get("nbody", "sparse", "uint8")
    f32 = presets.get("nbody", "sparse", "float32")
    first_u8 = np.flatnonzero(u8.table[:, 3] > 0)[0]
    first_density = f32.entry_values()[np.flatnonzero(f32.table[:, 3] > 0)[0]]
    value_of_density = 255.0 * (np.log10(first_density) + 1.0) / 4.0
    assert abs(value_of_density - first_u8) < 1.5


def test_unknown_names_raise():
    with pytest.raises(ValueError, match="no presets for dataset"):
        presets.get("teapot", "sparse")
    with pytest.raises(ValueError, match="unknown preset"):
        presets.get("nbody", "medium")
    with pytest.raises(ValueError, match="uint8 and float32"):
        presets.get("nbody", "sparse", "int16")


def engine_nonempty(array: np.ndarray, preset: TransferFunctionPreset, brick: int) -> np.ndarray:
    """The engine's `range` classification of `array` under `preset`: the rule sparsity.py must match."""
    volume = engine.Volume(array, brick_size=brick)
    return volume.classify(engine.TransferFunction(preset.table, preset.domain), "range").mask()


def step_preset(threshold_entry: int, entries: int = 16, domain=(0.0, 15.0)) -> TransferFunctionPreset:
    table = np.zeros((entries, 4), dtype=np.float32)
    table[threshold_entry:, 3] = 0.5
    return TransferFunctionPreset(table, domain, "step")


@pytest.mark.parametrize("dims", [(13, 9, 7), (8, 8, 8), (17, 1, 5)])
@pytest.mark.parametrize("brick", [4, 8])
def test_rule_matches_the_engine(dims, brick):
    rng = np.random.default_rng(7)
    array = (rng.random(dims) ** 6 * 15.0).astype(np.float32)
    for threshold in (3, 9, 14):
        preset = step_preset(threshold)
        bmin, bmax = sparsity.brick_value_ranges(array, brick)
        np.testing.assert_array_equal(
            sparsity.nonempty_bricks(bmin, bmax, preset), engine_nonempty(array, preset, brick)
        )


@pytest.mark.parametrize("dataset", presets.DATASET_NAMES)
@pytest.mark.parametrize("name", presets.PRESET_NAMES)
@pytest.mark.parametrize("dtype", ["uint8", "float32"])
def test_rule_matches_the_engine_on_every_preset(dataset, name, dtype):
    rng = np.random.default_rng(11)
    preset = presets.get(dataset, name, dtype=dtype)
    lo, hi = preset.domain
    # one narrow band of values per 16^3 block, the bands spread over the domain and a little past it, so
    # bricks (8^3 and their aprons) land on both sides of the table's edges
    bands = np.kron(rng.random((4, 3, 5)) * 1.2 - 0.1, np.ones((16, 16, 16)))[:60, :41, :77]
    values = lo + (hi - lo) * (bands + 0.01 * rng.random(bands.shape))
    array = np.clip(np.round(values), 0, 255).astype(np.uint8) if dtype == "uint8" else values.astype(np.float32)
    bmin, bmax = sparsity.brick_value_ranges(array, 8)
    np.testing.assert_array_equal(sparsity.nonempty_bricks(bmin, bmax, preset), engine_nonempty(array, preset, 8))


def test_apron_reaches_into_neighbouring_brick():
    array = np.zeros((16, 16, 16), dtype=np.uint8)
    array[3, 3, 3] = 200
    bmin, bmax = sparsity.brick_value_ranges(array, 8)
    preset = presets.get("nbody", "sparse", "uint8")
    mask = sparsity.nonempty_bricks(bmin, bmax, preset)
    assert mask[0, 0, 0]
    assert mask.sum() == 1
    array[3, 3, 3] = 0
    array[8, 3, 3] = 200
    mask = sparsity.nonempty_bricks(*sparsity.brick_value_ranges(array, 8), preset)
    assert mask[0, 0, 0] and mask[1, 0, 0] and mask.sum() == 2


def test_interpolation_margin_of_the_table():
    preset = step_preset(10)
    for value, expected in ((7.99, False), (8.0, True), (9.5, True), (20.0, True), (-5.0, False)):
        array = np.full((8, 8, 8), value, dtype=np.float32)
        assert sparsity.nonempty_brick_fraction(array, preset) == float(expected), value


def test_slabbed_ranges_equal_whole_volume_ranges():
    rng = np.random.default_rng(3)
    array = rng.integers(0, 255, (70, 21, 19), dtype=np.uint8)
    bmin, bmax = sparsity.brick_value_ranges(array, 8, slab_bricks=1)
    bmin2, bmax2 = sparsity.brick_value_ranges(array, 8, slab_bricks=100)
    np.testing.assert_array_equal(bmin, bmin2)
    np.testing.assert_array_equal(bmax, bmax2)
    assert bmin.shape == (9, 3, 3)
