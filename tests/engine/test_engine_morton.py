"""Morton codes of the engine against a bit-by-bit Python reference."""

import numpy as np
import pytest

import engine
from engine import _backend


def morton_reference(x, y, z, bits_per_axis):
    """Interleave bits: for bit b, x goes to 3b+2, y to 3b+1, z to 3b."""
    code = 0
    for b in range(bits_per_axis):
        code |= ((x >> b) & 1) << (3 * b + 2)
        code |= ((y >> b) & 1) << (3 * b + 1)
        code |= ((z >> b) & 1) << (3 * b)
    return code


@pytest.mark.parametrize("bits,per_axis", [(30, 10), (63, 21)])
def test_codes_match_reference(backend, bits, per_axis):
    rng = np.random.default_rng(7)
    xyz = rng.integers(0, 2**per_axis, size=(500, 3), dtype=np.int64)
    xyz[:4] = [[0, 0, 0], [2**per_axis - 1] * 3, [1, 0, 0], [0, 0, 1]]
    got = _backend.core(backend).morton_codes(np.ascontiguousarray(xyz, dtype=np.int32), bits)
    want = np.array([morton_reference(int(a), int(b), int(c), per_axis) for a, b, c in xyz], dtype=np.uint64)
    assert np.array_equal(got, want)


@pytest.mark.parametrize("dims", [(1, 1, 1), (2, 3, 5), (17, 16, 15)])
def test_codes_unique_over_a_grid(backend, dims):
    grid = np.stack(np.meshgrid(*[np.arange(d) for d in dims], indexing="ij"), axis=-1).reshape(-1, 3)
    codes = _backend.core(backend).morton_codes(np.ascontiguousarray(grid, dtype=np.int32), 30)
    assert np.unique(codes).size == codes.size


def test_build_uses_63_bit_codes_past_1024_bricks_per_axis():
    vol = np.zeros((1, 1, 1025 * 4), np.uint8)
    vol[0, 0, ::97] = 255
    v = engine.Volume(vol, brick_size=4)
    tf = engine.TransferFunction([[0, 0, 0, 0], [1, 1, 1, 1]], (0, 255))
    tree, info = engine.build_lbvh(v, tf)
    assert info.key_bits == 63
    assert tree.validate().bricks == info.bricks_nonempty > 1
