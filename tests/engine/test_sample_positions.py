"""Sample positions: how the engine computes s_k and the sample position, and how far from exact they are.

The engine (engine/include/bvh/render/marcher.h ``march_range``) computes, with e, d the float32
entry point and unit direction of the ray segment in voxel space and dt = float(step):

    k_a = k - (k mod 32)                          (an anchor every 32 samples)
    P_a = e + (k_a * dt) * d                      (double), split into floor(P_a) and a float32 fraction f
    p_k = floor(P_a) + (f + float(k - k_a) * dt * d)   (the bracket in float32, no FMA)

Positions are computed from k, never accumulated, and the float32 part stays below ~32*dt + 1
voxel, so the error is about 2^-24 * (32*dt + 1) whatever k and the volume size (no growth
past |p| = 2048, where a plain float32 position would lose 1.2e-4 voxel). These tests
mirror those float32 operations in numpy (``harness.accuracy.stress.float32_model.engine_sample_positions``; the
mirror's inputs are checked bit for bit against ``engine.ray_setup``) and measure the error
against exact positions over the first 10^6 samples.
"""

import numpy as np
import pytest

import engine
from harness.accuracy.reference_renderer import camera_rays
from engine.scenes import blob_volume
from harness.accuracy.stress.float32_model import (
    POSITION_TARGET,
    engine_sample_count,
    engine_sample_offsets,
    engine_sample_positions,
    float32_segments,
    position_errors,
    sample_position_study,
)


def test_mirror_inputs_equal_the_engine():
    """Entry, direction, length and sample count of the mirror equal engine.ray_setup bit for bit."""
    arr = blob_volume((19, 23, 17), seed=1)
    for spacing, origin in (((1, 1, 1), (0, 0, 0)), ((0.3, 1.0, 2.5), (1e6, -5.0, 3.0))):
        vol = engine.Volume(arr, spacing=spacing, origin=origin)
        cams = [
            engine.OrthoCamera.fit(vol, 17, 15, (10, 80, 33)),
            engine.PerspectiveCamera.fit(vol, 15, 17, (70, 0, -20)),
            engine.OrthoCamera.fit(vol, 9, 9, (0, 0, 0)),
        ]
        for cam in cams:
            for step in (0.5, 0.3, 1e-3):
                rays = engine.ray_setup(vol, cam, step)
                e32, d32, L32, _, _ = float32_segments(*camera_rays(cam), vol.dims, spacing, origin)
                hit = rays["length"].ravel() > 0
                assert np.array_equal(e32[hit], rays["entry"].reshape(-1, 3)[hit])
                assert np.array_equal(d32[hit], rays["dir"].reshape(-1, 3)[hit])
                assert np.array_equal(L32[hit], rays["length"].ravel()[hit])
                counts = [engine_sample_count(L, step) for L in rays["length"].ravel()]
                assert np.array_equal(counts, rays["samples"].ravel())


def test_offsets_are_correctly_rounded_and_monotone():
    """s_k is k*dt rounded once to float32: within half an ulp, never decreasing, exact for dt = 2^-n."""
    k = np.arange(0, 10**6 + 1, dtype=np.int64)
    for dt in (0.5, 0.3, 1e-3, 2.0**-7):
        s = engine_sample_offsets(k, dt)
        exact = k.astype(np.float64) * float(np.float32(dt))
        assert np.all(np.abs(s - exact) <= np.spacing(s.astype(np.float32)) / 2)
        assert np.all(np.diff(s) >= 0)
    assert np.array_equal(engine_sample_offsets(k, 0.5), k * 0.5)


def test_error_does_not_grow_with_k_unlike_accumulation():
    """The same ray: s_k from k stays within an ulp of exact; s += dt in float32 drifts far past 1e-4."""
    k = np.arange(10**6, dtype=np.int64)
    dt = 1e-3
    exact = k * float(np.float32(dt))
    direct = engine_sample_offsets(k, dt).astype(np.float64)
    accumulated = np.cumsum(np.full(k.size, np.float32(dt), dtype=np.float32), dtype=np.float32) - np.float32(dt)
    assert np.abs(direct - exact).max() < 3.1e-5  # half an ulp of 1000
    assert np.abs(accumulated.astype(np.float64) - exact).max() > 1e-2


def test_error_bound_holds_on_engine_rays():
    """Measured position errors over all samples of engine rays stay within the rounding bound."""
    arr = blob_volume((40, 36, 44), seed=2)
    vol = engine.Volume(arr)
    cam = engine.PerspectiveCamera.fit(vol, 12, 12, (33, 21, 7))
    o, d = camera_rays(cam)
    e32, d32, L32, e64, d64 = float32_segments(o, d, vol.dims)
    u = 2.0**-24
    for r in np.flatnonzero(L32 > 0)[::7]:
        K = engine_sample_count(L32[r], 1e-3)
        k = np.arange(K, dtype=np.int64)
        p = engine_sample_positions(e32[r], d32[r], k, 1e-3).astype(np.float64)
        s = k * float(np.float32(1e-3))
        exact = e32[r].astype(np.float64) + s[:, None] * d32[r].astype(np.float64)
        bound = u * (2 * s[:, None] * np.abs(d32[r]) + np.abs(exact)) * 1.01 + 1e-12
        assert np.all(np.abs(p - exact) <= bound)


@pytest.mark.parametrize("n", [128, 256, 512, 1024])
def test_within_target_after_a_million_samples(n):
    """Rays through an n^3 volume, dt = n / 10^6 so that 10^6 samples span n voxels of the ray:
    every sample position within 1e-4 voxel of e + k*dt*d computed exactly (float32 inputs)."""
    study = sample_position_study(n, n / 1e6, rays=6, seed=n)
    assert study["max_k"] == 10**6
    assert study["err_vs_float32_inputs"] <= POSITION_TARGET, study


@pytest.mark.parametrize("n", [128, 256, 512])
def test_within_target_including_input_rounding(n):
    """Also against the float64 ray (entry, direction and step before their rounding to float32)."""
    study = sample_position_study(n, n / 1e6, rays=6, seed=n + 1)
    assert study["err_vs_float64_ray"] <= POSITION_TARGET, study


def test_within_target_for_2048():
    study = sample_position_study(2048, 2048 / 1e6, rays=6, seed=2048)
    assert study["err_vs_float32_inputs"] <= POSITION_TARGET, study


def test_position_errors_helper_against_hand_computation():
    e = np.array([1.25, 2.5, 3.0])
    d = np.array([0.6, 0.0, 0.8])
    k = np.array([0, 1, 10**6])
    a, b = position_errors(e.astype(np.float32), d.astype(np.float32), e, d, 0.5, k)
    p = engine_sample_positions(e, d, k, 0.5).astype(np.float64)
    exact = e + (k * 0.5)[:, None] * d.astype(np.float32).astype(np.float64)
    assert a == pytest.approx(np.abs(p - exact).max(), abs=0)
    assert b >= 0
