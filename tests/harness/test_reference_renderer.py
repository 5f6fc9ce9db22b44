"""Float64 reference renderer: closed-form scenes, agreement with the engine on its own sample grid,
convergence of the engine towards the reference as the step shrinks, chunking and pixel subsets."""

import math

import numpy as np
import pytest

import engine
from harness.accuracy.reference_renderer import REFERENCE_STEP, camera_rays, render_reference, voxel_segments
from engine.scenes import blob_volume, ramp_tf
from tests.helpers.scenes import VOXEL_TYPE_SCENES


def constant_tf(alpha, rgb=(0.8, 0.4, 0.2)):
    """Two equal entries: the same colour and opacity at every value."""
    return engine.TransferFunction([[*rgb, alpha], [*rgb, alpha]], (0.0, 255.0))


@pytest.mark.parametrize("rule,step", [("midpoint", 0.3), ("midpoint", REFERENCE_STEP), ("engine", 0.3)])
def test_homogeneous_slab_closed_form(rule, step):
    """Constant medium, rays along z through nz = 7.3 voxels (spacing): A = 1 - (1-a)^L exactly
    for the midpoint rule; the engine rule covers K*step >= L (K = ceil(L/step))."""
    arr = np.full((5, 3, 4), 100, np.uint8)
    a = 0.2
    tf = constant_tf(a)
    cam = engine.OrthoCamera((2.0, 1.5, -3.0), (0, 0, 1), (0, 1, 0), 3, 3, 0.5)
    img = render_reference(arr, tf, cam, spacing=(1, 1, 1), step=step, rule=rule)
    L = 5.0
    covered = L if rule == "midpoint" else math.ceil(L / step) * step
    A = 1 - (1 - a) ** covered
    assert np.allclose(img[..., 3], A, atol=1e-12)
    assert np.allclose(img[..., :3], np.array([0.8, 0.4, 0.2]) * A, atol=1e-12)


def test_linear_extinction_closed_form():
    """Two-entry table over a linear ramp: the extinction is linear along the ray between the
    clamped ends, so T = exp(-integral) in closed form, which the midpoint rule integrates exactly."""
    nx = 16
    values = np.linspace(0.0, 255.0, nx, dtype=np.float32)
    arr = np.broadcast_to(values, (2, 2, nx)).copy()
    a0, a1 = 0.05, 0.4
    tf = engine.TransferFunction([[1, 1, 1, a0], [1, 1, 1, a1]], (0.0, 255.0))
    cam = engine.OrthoCamera((-2.0, 1.0, 1.0), (1, 0, 0), (0, 1, 0), 1, 1, 1.0)
    tau0, tau1 = -math.log1p(-a0), -math.log1p(-a1)
    depth = 0.5 * tau0 + 0.5 * tau1 + (nx - 1.0) * (tau0 + tau1) / 2  # clamped halves + the linear ramp
    for h in (1 / 4, 1 / 16):
        assert render_reference(arr, tf, cam, step=h)[0, 0, 3] == pytest.approx(1 - math.exp(-depth), abs=1e-8)


def test_midpoint_rule_is_second_order():
    """Self-convergence on a smooth scene: halving the step divides the change by about 4."""
    arr = blob_volume((14, 13, 15), seed=6, count=4, radius=3.0)
    tf = ramp_tf(20)
    cam = engine.OrthoCamera.fit(engine.Volume(arr), 9, 9, (20, 30, 0))
    refs = [render_reference(arr, tf, cam, step=h) for h in (1 / 4, 1 / 8, 1 / 16)]
    d1, d2 = np.abs(refs[0] - refs[1]).max(), np.abs(refs[1] - refs[2]).max()
    assert 3.0 < d1 / d2 < 5.0, (d1, d2)


def test_fully_opaque_entries():
    """Alpha 1 entries (infinite extinction) give opaque segments, never NaN, in both rules."""
    arr = np.array([[[0.0, 255.0, 0.0]]], np.float32)
    tf = engine.TransferFunction([[0.2, 0.4, 0.6, 0.0], [1.0, 0.5, 0.25, 1.0]], (0.0, 255.0))
    cam = engine.OrthoCamera((-1.0, 0.5, 0.5), (1, 0, 0), (0, 1, 0), 1, 1, 1.0)
    for rule in ("midpoint", "engine"):
        img = render_reference(arr, tf, cam, step=0.25, rule=rule)
        assert np.all(np.isfinite(img)) and img[0, 0, 3] == 1.0


def test_ray_setup_matches_engine_bit_for_bit():
    """The reference's own float64 world -> voxel mapping and clipping, rounded to float32, gives
    the engine's entry points, directions and lengths exactly (same formulas, same order)."""
    arr = blob_volume((20, 17, 23))
    for spacing, origin in (((1, 1, 1), (0, 0, 0)), ((0.7, 1.3, 2.0), (-3, 5, 1e3))):
        vol = engine.Volume(arr, spacing=spacing, origin=origin)
        for cam in (
            engine.OrthoCamera.fit(vol, 21, 19, (20, 30, 40)),
            engine.PerspectiveCamera.fit(vol, 21, 19, (-20, 130, 40)),
        ):
            rays = engine.ray_setup(vol, cam, 0.5)
            o, d = camera_rays(cam)
            e, dv, length = voxel_segments(o, d, vol.dims, spacing, origin)
            hit = rays["length"].ravel() > 0
            assert np.array_equal(hit, length > 0)
            assert np.array_equal(e[hit].astype(np.float32), rays["entry"].reshape(-1, 3)[hit])
            assert np.array_equal(dv[hit].astype(np.float32), rays["dir"].reshape(-1, 3)[hit])
            assert np.array_equal(length[hit].astype(np.float32), rays["length"].ravel()[hit])


SCENES = VOXEL_TYPE_SCENES


@pytest.mark.parametrize("name", list(SCENES))
def test_engine_grid_rule_matches_engine(name):
    """On the engine's own sample grid the float64 reference differs from the float32 engine by
    rounding only (ert off; ortho, perspective, anisotropic, camera inside)."""
    make, tf = SCENES[name]
    arr = make()
    for spacing in ((1, 1, 1), (0.5, 1.0, 2.5)):
        vol = engine.Volume(arr, spacing=spacing)
        inside = np.array(vol.dims) * np.array(spacing) * 0.45
        cams = [
            engine.OrthoCamera.fit(vol, 20, 18, (25, 35, 5)),
            engine.PerspectiveCamera.fit(vol, 18, 20, (-30, 60, 10)),
            engine.PerspectiveCamera(inside, (0.3, 0.2, 1), (0, 1, 0), 16, 16, fovy=100),
        ]
        for cam in cams:
            for step in (0.5, 0.3):
                img, _ = engine.render(vol, tf, cam, step=step, ert=None)
                ref = render_reference(arr, tf, cam, spacing, step=step, rule="engine")
                assert np.abs(img - ref).max() < 1e-5
                assert img[..., 3].max() > 0.05


def test_engine_converges_to_reference_first_order():
    """The engine's left-point sum converges at first order: the error roughly halves per halving
    (a generic view; views whose rays share one length mod the step converge less regularly)."""
    arr = blob_volume((24, 22, 26), seed=4, count=6, radius=3.5)
    tf = ramp_tf(30)
    vol = engine.Volume(arr)
    cam = engine.OrthoCamera.fit(vol, 20, 20, (11, 47, 23))
    ref = render_reference(arr, tf, cam)
    rmse = []
    for step in (1.0, 0.5, 0.25, 0.125):
        img, _ = engine.render(vol, tf, cam, step=step, ert=None)
        rmse.append(float(np.sqrt(np.mean((img - ref) ** 2))))
    ratios = [rmse[i] / rmse[i + 1] for i in range(3)]
    assert all(1.7 < r < 2.3 for r in ratios), (rmse, ratios)
    half = render_reference(arr, tf, cam, step=REFERENCE_STEP * 2)
    assert np.abs(half - ref).max() < rmse[-1] / 20  # the reference's own error is far below the engine's


def test_chunking_and_pixel_subsets_do_not_change_results():
    arr = blob_volume((15, 14, 16), seed=5, count=3)
    tf = ramp_tf(30)
    cam = engine.PerspectiveCamera.fit(engine.Volume(arr), 13, 11, (10, 20, 30))
    full = render_reference(arr, tf, cam, step=0.1)
    small = render_reference(arr, tf, cam, step=0.1, max_block=97)
    assert np.allclose(full, small, rtol=0, atol=1e-13)
    pick = np.array([0, 5, 17, 60, 142])
    sub = render_reference(arr, tf, cam, step=0.1, pixels=pick)
    assert np.allclose(sub, full.reshape(-1, 4)[pick], rtol=0, atol=1e-13)


def test_misses_and_faces():
    """Rays that miss give 0; a ray exactly on the outer face y = ny hits (closed box), one 1e-9 outside misses."""
    arr = np.full((4, 4, 4), 200, np.uint8)
    tf = constant_tf(0.3)
    on = engine.OrthoCamera((2.0, 4.0, -1.0), (0, 0, 1), (0, 1, 0), 1, 1, 1.0)
    off = engine.OrthoCamera((2.0, 4.0 + 1e-9, -1.0), (0, 0, 1), (0, 1, 0), 1, 1, 1.0)
    away = engine.OrthoCamera((2.0, 2.0, -1.0), (0, 0, -1), (0, 1, 0), 2, 2, 1.0)
    assert render_reference(arr, tf, on)[0, 0, 3] == pytest.approx(1 - 0.7**4)
    assert not render_reference(arr, tf, off).any()
    assert not render_reference(arr, tf, away).any()


def test_argument_errors():
    arr = np.zeros((2, 2, 2), np.float32)
    cam = engine.OrthoCamera((1, 1, -1), (0, 0, 1), (0, 1, 0), 1, 1, 1.0)
    tf = constant_tf(0.1)
    bad = arr.copy()
    bad[0, 0, 0] = np.inf
    with pytest.raises(ValueError, match="NaN/Inf"):
        render_reference(bad, tf, cam)
    with pytest.raises(ValueError, match="rule"):
        render_reference(arr, tf, cam, rule="trapezoid")
    with pytest.raises(ValueError, match="step"):
        render_reference(arr, tf, cam, step=0)
    with pytest.raises(ValueError, match="pixel"):
        render_reference(arr, tf, cam, pixels=[1])
