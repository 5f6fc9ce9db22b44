"""Karras 2012 radix trees against a brute-force recursive split on random sorted codes."""

import numpy as np
import pytest

from engine import _backend


def reference_ranges(keys):
    """(first, last, split) of every internal node, by splitting at the highest differing bit."""
    out = set()

    def rec(a, b):
        if a == b:
            return
        x = int(keys[a]) ^ int(keys[b])
        bit = x.bit_length() - 1
        split = a
        while (int(keys[split + 1]) >> bit) & 1 == (int(keys[a]) >> bit) & 1:
            split += 1
        out.add((a, b, split))
        rec(a, split)
        rec(split + 1, b)

    rec(0, len(keys) - 1)
    return out


def engine_ranges(left, right, n):
    """Same triples from the engine's links, walking down from the root."""
    out = set()

    def span(node):
        if node >= n - 1:
            m = node - (n - 1)
            return m, m
        a, s = span(left[node])
        _, b = span(right[node])
        out.add((a, b, s))
        return a, b

    if n > 1:
        span(0)
    return out


SIZES = [1, 2, 3, 5, 7, 8, 9, 15, 16, 17, 31, 33, 63, 65, 257, 1023, 1025]


@pytest.mark.parametrize("n", SIZES)
@pytest.mark.parametrize("bits", [30, 63])
def test_tree_matches_reference(backend, n, bits):
    rng = np.random.default_rng(n * 31 + bits)
    keys = np.unique(rng.integers(0, 2**bits, size=n * 2, dtype=np.uint64))[:n]
    while keys.size < n:
        keys = np.unique(np.concatenate([keys, rng.integers(0, 2**bits, size=n, dtype=np.uint64)]))[:n]
    left, right, parent = _backend.core(backend).karras_links(np.ascontiguousarray(keys), bits)
    assert left.size == 2 * n - 1
    assert engine_ranges(left, right, n) == reference_ranges(keys)
    if n > 1:
        assert parent[0] == -1
        children = np.concatenate([left[: n - 1], right[: n - 1]])
        assert np.array_equal(np.sort(children), np.arange(1, 2 * n - 1))
        assert np.all(parent[left[: n - 1]] == np.arange(n - 1))
        assert np.all(parent[right[: n - 1]] == np.arange(n - 1))


def test_dense_consecutive_codes(backend):
    keys = np.arange(0, 100, dtype=np.uint64)
    left, right, _ = _backend.core(backend).karras_links(keys, 30)
    assert engine_ranges(left, right, 100) == reference_ranges(keys)
