"""Reference speeds for the GPU targets, measured in the same run: copy bandwidth and a bare
radix sort of as many 32-bit key/value pairs as there are bricks."""

from __future__ import annotations

from . import _backend


def copy_bandwidth_gbs(backend: str, nbytes: int = 1 << 30, repeats: int = 5) -> float:
    """Device-to-device copy bandwidth in GB/s, counting bytes read plus bytes written."""
    return float(_backend.core(backend).copy_bandwidth_gbs(int(nbytes), int(repeats)))


def sort_pairs_ms(backend: str, n: int, repeats: int = 5) -> float:
    """Median time of a bare radix sort of n random 32-bit key/value pairs (ms)."""
    return float(_backend.core(backend).sort_pairs_ms(int(n), int(repeats)))
