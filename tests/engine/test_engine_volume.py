"""Volume input checks, bricking and per-brick value ranges (brick + one-voxel apron)."""

import numpy as np
import pytest

import engine
from engine.scenes import blobs, threshold_tf
from tests.helpers.images import assert_images_equal
from tests.helpers.scenes import reference_ranges


@pytest.mark.parametrize(
    "shape,b", [((1, 1, 1), 8), ((7, 9, 13), 4), ((17, 8, 9), 8), ((33, 31, 5), 16), ((40, 3, 64), 32)]
)
@pytest.mark.parametrize("dtype", [np.uint8, np.uint16, np.float32])
def test_brick_value_ranges(backend, shape, b, dtype):
    rng = np.random.default_rng(11)
    arr = (rng.uniform(0, 250, shape)).astype(dtype)
    v = engine.Volume(arr, brick_size=b, backend=backend)
    assert v.brick_dims == (-(-shape[2] // b), -(-shape[1] // b), -(-shape[0] // b))
    assert np.array_equal(v.brick_value_ranges(), reference_ranges(arr.astype(np.float32), b))


def test_non_contiguous_arrays_are_copied_not_misread():
    arr = blobs((20, 30, 40))
    view = arr.transpose(0, 2, 1)[:, ::2, :]
    assert not view.flags.c_contiguous
    a = engine.Volume(view)
    b = engine.Volume(np.ascontiguousarray(view))
    assert a.dims == (30, 20, 20)
    assert np.array_equal(a.brick_value_ranges(), b.brick_value_ranges())


def test_big_endian_input_is_converted():
    arr = (np.arange(8 * 8 * 9) % 1000).astype(">u2").reshape(8, 8, 9)
    v = engine.Volume(arr)
    assert v.dtype == np.uint16
    assert np.array_equal(v.brick_value_ranges(), reference_ranges(arr.astype(np.float32), 8))


@pytest.mark.parametrize(
    "array,message",
    [
        (np.zeros((4, 4), np.uint8), "3-D"),
        (np.zeros((4, 4, 4, 1), np.uint8), "3-D"),
        (np.zeros((4, 0, 4), np.uint8), "zero-size"),
        (np.zeros((4, 4, 4), np.int32), "unsupported voxel dtype"),
        (np.zeros((4, 4, 4), np.float64), "unsupported voxel dtype"),
        (np.zeros((4, 4, 4), bool), "unsupported voxel dtype"),
    ],
)
def test_bad_arrays(array, message):
    with pytest.raises(ValueError, match=message):
        engine.Volume(array)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_nonfinite_voxels(bad):
    arr = np.ones((5, 6, 7), np.float32)
    arr[2, 3, 4] = bad
    with pytest.raises(ValueError, match=r"NaN/Inf voxels \(first at x=4, y=3, z=2\)"):
        engine.Volume(arr)
    v = engine.Volume(arr, nonfinite=0.0)
    assert v.brick_value_ranges()[..., 0].min() == 0.0
    with pytest.raises(ValueError, match="finite"):
        engine.Volume(arr, nonfinite=np.nan)
    with pytest.raises(ValueError, match="nonfinite"):
        engine.Volume(arr, nonfinite="zero")


@pytest.mark.parametrize("spacing", [(0, 1, 1), (1, -1, 1), (1, 1, np.nan), (1, np.inf, 1), (1, 1)])
def test_bad_spacing(spacing):
    with pytest.raises(ValueError, match="spacing"):
        engine.Volume(np.zeros((4, 4, 4), np.uint8), spacing=spacing)


def test_bad_origin():
    with pytest.raises(ValueError, match="origin"):
        engine.Volume(np.zeros((4, 4, 4), np.uint8), origin=(0, np.nan, 0))


@pytest.mark.parametrize("brick_size", [0, 1, 2, 3, 6, 12, 64, 8.5, True, "8"])
def test_bad_brick_size(brick_size):
    with pytest.raises(ValueError, match="brick_size"):
        engine.Volume(np.zeros((4, 4, 4), np.uint8), brick_size=brick_size)


def test_unknown_backend_and_mode():
    with pytest.raises(ValueError, match="unknown backend"):
        engine.Volume(np.zeros((4, 4, 4), np.uint8), backend="metal")
    v = engine.Volume(np.zeros((4, 4, 4), np.uint8))
    with pytest.raises(ValueError, match="classification mode"):
        v.classify(threshold_tf(), mode="fast")
    with pytest.raises(TypeError, match="TransferFunction"):
        v.classify("tf")


def test_world_bounds_anisotropic():
    v = engine.Volume(np.zeros((4, 5, 6), np.uint8), spacing=(0.5, 2.0, 3.0), origin=(1, 2, 3))
    lo, hi = v.world_bounds()
    assert np.allclose(lo, [1, 2, 3]) and np.allclose(hi, [4, 12, 15])


def test_read_only_and_memory_mapped_arrays(tmp_path):
    arr = blobs((12, 10, 9))
    ro = arr.copy()
    ro.setflags(write=False)
    np.save(tmp_path / "v.npy", arr)
    mapped = np.load(tmp_path / "v.npy", mmap_mode="r")
    ref = engine.Volume(arr).brick_value_ranges()
    assert np.array_equal(engine.Volume(ro).brick_value_ranges(), ref)
    assert np.array_equal(engine.Volume(mapped).brick_value_ranges(), ref)


def test_read_only_memory_map_renders_like_the_array(tmp_path):
    """A read-only memory map goes to the engine as it is and gives the images of the in-memory array."""
    arr = blobs((30, 26, 33))
    np.save(tmp_path / "v.npy", arr)
    mapped = np.load(tmp_path / "v.npy", mmap_mode="r")
    assert not mapped.flags.writeable
    tf = threshold_tf()
    images = []
    for data in (arr, mapped):
        volume = engine.Volume(data, brick_size=8)
        tree, _ = engine.build_lbvh(volume, tf, mode="range", cache=False)
        camera = engine.OrthoCamera.fit(volume, 40, 36, (20.0, 35.0, 0.0))
        images.append([engine.render(volume, tf, camera, accel)[0] for accel in (None, tree)])
    for name, want, got in zip(("naive", "lbvh"), images[0], images[1]):
        assert_images_equal(got, want, f"memmap_{name}")
