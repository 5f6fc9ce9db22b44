"""Per-ray ordered brick lists (CSR) and the rule that says which bricks a ray visits.

A ray is given in voxel space by its entry point ``e`` into the volume box, its direction
``d`` and its length ``L`` inside the volume (``L == 0``: the ray misses). It covers the
parameter range t in [0, L]. A brick with box [lo, hi] (voxel space, integer faces) is *on
the ray* when both hold:

1. for every axis a with ``d[a] == 0`` (+0.0 or -0.0) the ray lies in the plane
   x_a = e_a, and that plane belongs to the brick half-open: ``lo[a] <= e[a] < hi[a]``, or
   ``e[a] == hi[a] == extent[a]`` (the volume's far face belongs to the last brick). This is
   the engine's rule, so a ray running exactly in a face plane is assigned to exactly one of
   the two bricks that share the face;
2. over the other axes the slab interval, clipped to the ray,
   ``t_in = max(0, max_a min(t_lo, t_hi))`` and ``t_out = min(L, min_a max(t_lo, t_hi))``
   with ``t_lo = (lo[a] - e[a]) / d[a]`` and ``t_hi = (hi[a] - e[a]) / d[a]`` (float64), has
   positive length: ``t_in < t_out``.

A brick that the ray only touches at a single point (an edge or a corner, t_in == t_out) is
not on the ray: that point also lies in the closed box of the bricks the ray traverses just
before and after it, so no sample is lost. The bricks on a ray are listed in increasing
``t_in`` (ties broken by brick index); their open intervals are disjoint.

``brute_force_sequences`` evaluates the rule against every brick (the reference used in the
tests); ``baselines.embree`` produces the same lists with Embree. Both return an
``engine.BrickSequence``; the CSR helpers here build its (offsets, brick indices) arrays.
"""

from __future__ import annotations

import numpy as np

import engine


def csr_from_pairs(ray_count: int, rays: np.ndarray, bricks: np.ndarray, t_in: np.ndarray):
    """(offsets (R + 1,) int64, brick indices int32) of (ray, brick, t_in) triples, each ray's bricks ordered
    by t_in, then by brick index."""
    rays = np.asarray(rays, dtype=np.int64)
    bricks = np.asarray(bricks, dtype=np.int32)
    order = np.lexsort((bricks, np.asarray(t_in, dtype=np.float64), rays))
    offsets = np.zeros(ray_count + 1, dtype=np.int64)
    np.cumsum(np.bincount(rays, minlength=ray_count), out=offsets[1:])
    return offsets, np.ascontiguousarray(bricks[order])


def concatenate_csr(parts: list):
    """Join (offsets, brick indices) pairs of consecutive ray ranges into one (rays of ``parts[0]`` first)."""
    if not parts:
        return np.zeros(1, np.int64), np.zeros(0, np.int32)
    shifts = np.cumsum([0] + [int(offsets[-1]) for offsets, _ in parts[:-1]])
    offsets = np.concatenate([parts[0][0][:1]] + [o[1:] + shift for (o, _), shift in zip(parts, shifts)])
    return offsets.astype(np.int64), np.concatenate([indices for _, indices in parts]).astype(np.int32)


def as_ray_arrays(entry: np.ndarray, direction: np.ndarray, length: np.ndarray):
    """Flatten ray arrays (..., 3), (..., 3), (...) to (R, 3) float32, (R, 3) float32, (R,) float32."""
    entry = np.ascontiguousarray(np.asarray(entry, dtype=np.float32).reshape(-1, 3))
    direction = np.ascontiguousarray(np.asarray(direction, dtype=np.float32).reshape(-1, 3))
    length = np.ascontiguousarray(np.asarray(length, dtype=np.float32).reshape(-1))
    if not (entry.shape[0] == direction.shape[0] == length.shape[0]):
        raise ValueError(
            f"ray arrays disagree: {entry.shape[0]} entries, {direction.shape[0]} directions, {length.shape[0]} lengths"
        )
    return entry, direction, length


def ray_brick_intervals(
    entry: np.ndarray,
    direction: np.ndarray,
    length: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    extent,
):
    """Return (t_in, t_out, on_ray) of pairs of rays and boxes, element-wise (broadcasting).

    ``entry``/``direction``/``lo``/``hi`` have shape (..., 3) and ``length`` shape (...);
    ``extent`` is the volume's (nx, ny, nz). ``on_ray`` applies the module's rule.
    """
    e = np.asarray(entry, dtype=np.float64)
    d = np.asarray(direction, dtype=np.float64)
    lo = np.asarray(lo, dtype=np.float64)
    hi = np.asarray(hi, dtype=np.float64)
    t_in = np.zeros(np.broadcast_shapes(e.shape[:-1], d.shape[:-1], lo.shape[:-1], hi.shape[:-1]))
    t_out = np.broadcast_to(np.asarray(length, dtype=np.float64), t_in.shape).copy()
    planes_ok = np.ones(t_in.shape, dtype=bool)
    for a in range(3):
        ea, da, la, ha = e[..., a], d[..., a], lo[..., a], hi[..., a]
        zero = da == 0.0
        safe = np.where(zero, 1.0, da)
        t_lo = (la - ea) / safe
        t_hi = (ha - ea) / safe
        np.maximum(t_in, np.where(zero, -np.inf, np.minimum(t_lo, t_hi)), out=t_in)
        np.minimum(t_out, np.where(zero, np.inf, np.maximum(t_lo, t_hi)), out=t_out)
        in_plane = ((la <= ea) & (ea < ha)) | ((ea == ha) & (ha == float(extent[a])))
        planes_ok &= ~zero | in_plane
    return t_in, t_out, planes_ok & (t_in < t_out)


def brute_force_sequences(
    entry: np.ndarray, direction: np.ndarray, length: np.ndarray, bricks: engine.BrickSet, chunk: int = 4096
) -> engine.BrickSequence:
    """Reference enumeration: test every ray against every box of ``bricks`` (in its volume of ``bricks.dims``),
    O(R * n)."""
    entry, direction, length = as_ray_arrays(entry, direction, length)
    lo, hi = bricks.boxes()
    ray_count = entry.shape[0]
    rays, found, t_ins = [], [], []
    step = max(1, chunk // max(1, lo.shape[0]))
    for start in range(0, ray_count, step):
        sl = slice(start, min(ray_count, start + step))
        t_in, _, on = ray_brick_intervals(
            entry[sl, None, :], direction[sl, None, :], length[sl, None], lo[None], hi[None], bricks.dims
        )
        r, b = np.nonzero(on)
        rays.append(r + start)
        found.append(b)
        t_ins.append(t_in[r, b])
    if rays:
        offsets, indices = csr_from_pairs(ray_count, np.concatenate(rays), np.concatenate(found), np.concatenate(t_ins))
    else:
        offsets, indices = np.zeros(ray_count + 1, np.int64), np.zeros(0, np.int32)
    return engine.BrickSequence(offsets, indices, bricks, builder="brute-force")
