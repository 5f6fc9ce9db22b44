"""Classification on CUDA (tuned per-cell/per-voxel kernels) equals the shared per-brick path on
the CPU, for every mode, odd dims and every brick size. Shapes whose x extent is a multiple of
16 take the uint8 byte kernels (16-voxel runs, 8-plane chunks), the others the generic ones."""

import numpy as np
import pytest

import engine
from engine.scenes import band_tf, blobs, shell, threshold_tf

GENERIC_SHAPES = [((1, 1, 1), 8), ((7, 9, 13), 4), ((33, 17, 40), 8), ((41, 64, 23), 16), ((65, 33, 31), 32)]
# (nz, ny, nx): x runs of 1, 3, 4 and 34 (two blocks, a partial one), z chunks ending mid-chunk,
# single planes and rows.
BYTE_SHAPES = [
    ((1, 1, 16), 8),
    ((16, 16, 16), 4),
    ((9, 20, 48), 4),
    ((37, 29, 64), 8),
    ((17, 70, 32), 16),
    ((40, 33, 96), 32),
    ((3, 5, 544), 8),
    ((1, 40, 64), 16),
]


def noise_band(shape, seed):
    """Uniform byte noise under a 5-value band: isolated voting cells on every brick border."""
    arr = np.random.default_rng(seed).integers(0, 256, shape, dtype=np.uint8)
    return arr, band_tf(200, 2, (0, 255))


@pytest.mark.gpu
@pytest.mark.parametrize("shape,b", GENERIC_SHAPES + BYTE_SHAPES)
@pytest.mark.parametrize("mode", ["paper", "vote", "range"])
def test_cuda_flags_equal_cpu(shape, b, mode):
    if "cuda" not in engine.available_backends():
        pytest.skip("no CUDA backend/GPU here")
    cases = [
        (blobs(shape, seed=4), band_tf(120, 10, (0, 255))),
        (blobs(shape, seed=5), threshold_tf(50)),
        (shell(shape), band_tf(150 * 257, 20 * 257, (0, 65535))),
        noise_band(shape, 6),
        (np.zeros(shape, np.uint8), threshold_tf(50)),
        (np.full(shape, 255, np.uint8), threshold_tf(50)),
    ]
    for arr, tf in cases:
        got = {be: engine.Volume(arr, brick_size=b, backend=be).classify(tf, mode).ids for be in ("cpu", "cuda")}
        assert np.array_equal(got["cpu"], got["cuda"]), (shape, b, mode, arr.dtype)


@pytest.mark.parametrize("shape,b", BYTE_SHAPES)
@pytest.mark.parametrize("mode", ["paper", "vote"])
def test_run_path_equals_per_brick(backend, shape, b, mode):
    """The uint8 run path (byte_runs.h; the default for uint8 volumes whose nx is a multiple of
    16) marks exactly the bricks the per-brick reference functors mark."""
    cases = [
        (blobs(shape, seed=4), band_tf(120, 10, (0, 255))),
        (blobs(shape, seed=5), threshold_tf(50)),
        noise_band(shape, 6),
        noise_band(shape, 7),
        (np.zeros(shape, np.uint8), threshold_tf(50)),
        (np.full(shape, 255, np.uint8), threshold_tf(50)),
        (np.full(shape, 200, np.uint8), band_tf(200, 2, (0, 255))),
    ]
    for arr, tf in cases:
        vol = engine.Volume(arr, brick_size=b, backend=backend)
        runs, per_brick = vol.classify(tf, mode).ids, vol.classify(tf, mode, per_brick=True).ids
        assert np.array_equal(runs, per_brick), (shape, b, mode)


def multi_band_tf(centers, width, domain, n=256):
    """Non-zero alpha in several narrow bands (one threshold run per band on the cpu slab path)."""
    lo, hi = domain
    pts = [(lo, 0, 0, 0, 0), (hi, 0, 0, 0, 0)]
    for c in centers:
        pts += [(c - width, 1, 0.5, 0, 0), (c, 1, 0.8, 0.2, 0.5), (c + width, 1, 0.5, 0, 0)]
    return engine.TransferFunction.from_points(pts, domain, n=n)


def _scaled_cases(shape, dtype):
    """Volumes of one dtype and transfer functions over its value range: one band, a threshold,
    3 bands, 12 bands (more runs than the slab path takes: its fallback), empty and full."""
    s = 257 if dtype == np.uint16 else 1
    dom = (0, 255 * s)
    cases = [
        (blobs(shape, seed=4, dtype=dtype), band_tf(120 * s, 10 * s, dom)),
        (blobs(shape, seed=5, dtype=dtype), threshold_tf(50 * s, dom)),
        (shell(shape, dtype=dtype), band_tf(150 * s, 20 * s, dom)),
        (shell(shape, dtype=dtype), multi_band_tf([60 * s, 120 * s, 200 * s], 4 * s, dom)),
        (blobs(shape, seed=6, dtype=dtype), multi_band_tf([(20 + 18 * q) * s for q in range(12)], 2 * s, dom)),
    ]
    rng = np.random.default_rng(7)
    noise = (rng.integers(0, 256, shape) * s).astype(dtype)
    cases += [
        (noise, band_tf(200 * s, 2 * s, dom)),
        (np.zeros(shape, dtype), threshold_tf(50 * s, dom)),
        (np.full(shape, 255 * s, dtype), threshold_tf(50 * s, dom)),
    ]
    if dtype == np.float32:  # values off the integers, and off the table's domain
        cases.append(((noise.astype(np.float32) * 1.37 - 40.0).astype(np.float32), band_tf(120.5, 3.25, dom, n=97)))
    return cases


@pytest.mark.parametrize("shape,b", GENERIC_SHAPES + BYTE_SHAPES)
@pytest.mark.parametrize("mode", ["paper", "vote"])
@pytest.mark.parametrize("dtype", [np.uint8, np.uint16, np.float32])
def test_every_path_equals_per_brick(backend, shape, b, mode, dtype):
    """Every classification path (the default, the uint8 runs, the cpu slab streams with their
    value thresholds) marks exactly the bricks the per-brick reference functors mark, for every
    voxel type; a path that does not apply falls back to the reference."""
    for arr, tf in _scaled_cases(shape, dtype):
        vol = engine.Volume(arr, brick_size=b, backend=backend)
        ref = vol.classify(tf, mode, path="per_brick").ids
        for path in ("fastest", "runs", "slabs"):
            got = vol.classify(tf, mode, path=path).ids
            assert np.array_equal(got, ref), (shape, b, mode, arr.dtype, path)


def test_unknown_classify_path_raises():
    vol = engine.Volume(np.zeros((8, 8, 8), np.uint8))
    with pytest.raises(ValueError, match="classify path"):
        vol.classify(threshold_tf(50), "vote", path="simd")
