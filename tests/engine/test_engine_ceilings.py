"""Reference-speed probes (copy bandwidth, bare radix sort) run and return plausible numbers."""

import math

from engine import ceilings


def test_copy_bandwidth_and_sort(backend):
    gbs = ceilings.copy_bandwidth_gbs(backend, 1 << 22, repeats=2)
    assert math.isfinite(gbs) and gbs > 0.01
    for n in (1, 1000, 1 << 16):
        ms = ceilings.sort_pairs_ms(backend, n, repeats=2)
        assert math.isfinite(ms) and ms >= 0
