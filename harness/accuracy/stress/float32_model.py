"""A numpy float32 model of the engine's sample offsets, positions and counts (engine/include/bvh/core/ray.h
``sample_offset``, ``sample_count``; marcher.h ``march_range``), and the position-error study built on it.

Each product and sum is rounded to float32 as the engine does (built with floating-point contraction
off, so there is no FMA); the model's inputs are checked bit for bit against ``engine.ray_setup``
(tests/engine/test_sample_positions.py).
"""

from __future__ import annotations

import math

import numpy as np

import engine
from harness.accuracy.reference_renderer import voxel_segments

POSITION_TARGET = 1e-4  # voxels: wanted accuracy of a sample position after 10^6 samples


def engine_sample_offsets(k, dt):
    """The engine's s_k = float(double(k) * double(dt)) (ray.h sample_offset), in numpy."""
    return (np.asarray(k, dtype=np.int64).astype(np.float64) * np.float64(np.float32(dt))).astype(np.float32)


ANCHOR_SAMPLES = engine.vocabulary.ANCHOR_SAMPLES


def engine_sample_positions(entry, direction, k, dt):
    """The engine's sample positions (marcher.h march_range), shape (len(k), 3), as float64:
    anchor k_a = k - k mod 32, P_a = e + (k_a*dt)*d in double split into floor(P_a) and a
    float32 fraction, then fraction + float32(k - k_a)*dt*d in float32 (no FMA)."""
    e = np.asarray(entry, dtype=np.float32)
    d = np.asarray(direction, dtype=np.float32)
    k = np.asarray(k, dtype=np.int64)
    dt32 = np.float32(dt)
    ka = k & ~np.int64(ANCHOR_SAMPLES - 1)
    p_a = (
        e.astype(np.float64)[None, :]
        + (ka.astype(np.float64) * np.float64(dt32))[:, None] * d.astype(np.float64)[None, :]
    )
    base = np.floor(p_a)
    frac = (p_a - base).astype(np.float32)
    ds = (k - ka).astype(np.float32) * dt32
    rel = frac + ds[:, None] * d[None, :]
    return base + rel.astype(np.float64)


def engine_sample_count(length, dt):
    """The engine's K = number of k >= 0 with s_k < L (ray.h sample_count), for float32 L."""
    L = np.float32(length)
    if not L > 0:
        return 0
    dt32 = np.float32(dt)
    k = int(math.ceil(float(L) / float(dt32)))
    while k > 0 and engine_sample_offsets(k - 1, dt32) >= L:
        k -= 1
    while engine_sample_offsets(k, dt32) < L:
        k += 1
    return k


def float32_segments(origins, dirs, dims, spacing=(1, 1, 1), origin=(0, 0, 0)):
    """Voxel-space segments rounded to float32 as the engine stores them: entry, dir, length,
    and the exact float64 entry and direction they come from."""
    e64, d64, L64 = voxel_segments(origins, dirs, dims, spacing, origin)
    d64 = np.where(np.abs(d64) < 1e-20, 0.0, d64)
    e32 = np.clip(e64.astype(np.float32), np.float32(0), np.asarray(dims, dtype=np.float32))
    return e32, d64.astype(np.float32), L64.astype(np.float32), e64, d64


def position_errors(e32, d32, e64, d64, dt, k):
    """Max abs error (voxels) of the engine's float32 positions at samples k against exact
    positions: (vs e32 + k*dt32*d32 in exact arithmetic, vs e64 + k*dt*d64 of the float64 ray)."""
    p = engine_sample_positions(e32, d32, k, dt).astype(np.float64)
    kk = np.asarray(k, dtype=np.float64)[:, None]
    exact_inputs = e32.astype(np.float64) + kk * np.float64(np.float32(dt)) * d32.astype(np.float64)
    exact_ray = np.asarray(e64, dtype=np.float64) + kk * float(dt) * np.asarray(d64, dtype=np.float64)
    return float(np.abs(p - exact_inputs).max()), float(np.abs(p - exact_ray).max())


def sample_position_study(n, dt, rays=64, max_samples=10**6, seed=0):
    """Worst position error over ``rays`` random rays entering an n^3 volume through a face, over
    their samples k < min(K, max_samples): dict with both errors (see position_errors) and K."""
    rng = np.random.default_rng(seed)
    worst_in, worst_ray, kmax = 0.0, 0.0, 0
    dims = (n, n, n)
    for _ in range(rays):
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        target = rng.uniform(0.25 * n, 0.75 * n, 3)
        o = target - d * (3.0 * n)
        e32, d32, L32, e64, d64 = float32_segments(o[None], d[None], dims)
        K = min(engine_sample_count(L32[0], dt), max_samples)
        if K == 0:
            continue
        k = np.arange(K, dtype=np.int64)
        a, b = position_errors(e32[0], d32[0], e64[0], d64[0], dt, k)
        worst_in, worst_ray, kmax = max(worst_in, a), max(worst_ray, b), max(kmax, K)
    return {
        "n": n,
        "dt": dt,
        "rays": rays,
        "max_k": kmax,
        "err_vs_float32_inputs": worst_in,
        "err_vs_float64_ray": worst_ray,
    }
