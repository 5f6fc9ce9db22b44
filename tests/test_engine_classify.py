"""Classification on CUDA (tuned per-cell/per-voxel kernels) equals the shared per-brick path on
the CPU, for every mode, odd dims and every brick size."""
import numpy as np
import pytest

import engine
from volumes import band_tf, blobs, shell, threshold_tf


@pytest.mark.gpu
@pytest.mark.parametrize("shape,b", [((1, 1, 1), 8), ((7, 9, 13), 4), ((33, 17, 40), 8), ((41, 64, 23), 16),
                                     ((65, 33, 31), 32)])
@pytest.mark.parametrize("mode", ["paper", "vote", "range"])
def test_cuda_flags_equal_cpu(shape, b, mode):
    if "cuda" not in engine.available_backends():
        pytest.skip("no CUDA backend/GPU here")
    for arr, tf in ((blobs(shape, seed=4), band_tf(120, 10, (0, 255))), (blobs(shape, seed=5), threshold_tf(50)),
                    (shell(shape), band_tf(150 * 257, 20 * 257, (0, 65535)))):
        got = {be: engine.Volume(arr, brick_size=b, backend=be).classify(tf, mode).ids for be in ("cpu", "cuda")}
        assert np.array_equal(got["cpu"], got["cuda"]), (shape, b, mode)
