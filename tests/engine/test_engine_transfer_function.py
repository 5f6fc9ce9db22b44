"""Transfer-function checks, opacity correction and the conservative classification rule."""

import numpy as np
import pytest

import engine
from engine.scenes import band_tf, blobs, shell, threshold_tf
from tests.helpers.scenes import reference_ranges


@pytest.mark.parametrize(
    "table,domain,message",
    [
        (np.zeros((4, 3)), (0, 1), r"shape \(N, 4\)"),
        (np.zeros((1, 4)), (0, 1), "at least 2"),
        (np.full((4, 4), np.nan), (0, 1), "NaN"),
        (np.full((4, 4), 2.0), (0, 1), r"\[0, 1\]"),
        (np.zeros((4, 4)), (1, 1), "lo < hi"),
        (np.zeros((4, 4)), (0, np.inf), "finite"),
    ],
)
def test_bad_tables(table, domain, message):
    with pytest.raises(ValueError, match=message):
        engine.TransferFunction(table, domain)


def test_opacity_correction():
    tf = engine.TransferFunction([[1, 1, 1, 0.0], [1, 1, 1, 0.5], [1, 1, 1, 1.0]], (0, 1))
    t = tf.opacity_corrected(0.25)
    assert t[0, 3] == 0.0 and t[2, 3] == 1.0
    assert np.isclose(t[1, 3], 1 - 0.5**0.25)


def reference_flags(arr, tf, b):
    """Range-mode rule in numpy: apron range -> table positions -> entries floor-1 .. floor+2."""
    r = reference_ranges(arr.astype(np.float32), b)
    n = tf.size
    lo, hi = tf.domain
    scale = np.float32((n - 1) / (hi - lo))
    x0 = np.clip((r[..., 0] - np.float32(lo)) * scale, -4, n + 4)
    x1 = np.clip((r[..., 1] - np.float32(lo)) * scale, -4, n + 4)
    i0 = np.clip(np.floor(x0).astype(int) - 1, 0, n - 1)
    i1 = np.clip(np.floor(x1).astype(int) + 2, 0, n - 1)
    prefix = np.concatenate([[0], np.cumsum(tf.table[:, 3] > 0)])
    return (prefix[i1 + 1] - prefix[i0]) > 0


@pytest.mark.parametrize(
    "make,tf",
    [
        (lambda: blobs((30, 20, 41)), threshold_tf()),
        (lambda: shell((26, 33, 19)), band_tf(180 * 257, 8 * 257, (0, 65535))),
    ],
)
def test_range_mode_matches_reference(backend, make, tf):
    arr = make()
    v = engine.Volume(arr, backend=backend)
    got = v.classify(tf, "range").mask()
    assert np.array_equal(got, reference_flags(arr, tf, 8))


@pytest.mark.parametrize("seed", range(4))
def test_vote_is_between_paper_and_range(backend, seed):
    """paper (no apron, voxel values) ⊆ ... vote (cells) ⊆ range (whole apron range) for bricks that
    vote non-empty by their own voxel values; vote never exceeds range."""
    arr = blobs((24, 27, 30), seed=seed)
    v = engine.Volume(arr, backend=backend)
    tf = band_tf(120, 6, (0, 255))
    paper, vote, rng = (v.classify(tf, m).mask() for m in ("paper", "vote", "range"))
    assert not np.any(vote & ~rng)
    assert not np.any(paper & ~vote)
