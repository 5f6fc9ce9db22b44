"""Cell grids (engine.build_grid): the macrocell grid and the capped Chebyshev distance field.
Images equal naive marching bit for bit on every camera of the render tests (rays inside
brick face planes included), modes vote and range, early termination on and off; per pixel,
the DDA marches exactly the bricks (and takes exactly the samples) of the one-brick-per-leaf
LBVH; the distance field equals a brute-force one; degenerate grids (0, 1, 2 bricks and
2^k +- 1 bricks per axis, nothing or everything non-empty) render like naive."""

import numpy as np
import pytest
from scipy import ndimage

import engine
from engine.scenes import blobs, dense_tf, noise_cubes, threshold_tf
from tests.helpers.images import assert_images_equal
from tests.helpers.scenes import VOLUMES, build_brick_lbvh, cameras, degenerate_volume

RADII = (1, 2, 5, 255)


def brute_force_cells(mask, cap):
    """min(cap, Chebyshev distance to the nearest True) per cell of a (bz, by, bx) mask (0 on True)."""
    cells = np.full(mask.shape, cap, dtype=np.int64)
    pts = np.argwhere(mask)
    if pts.size:
        idx = np.indices(mask.shape).reshape(3, -1).T
        d = np.abs(idx[:, None, :] - pts[None, :, :]).max(axis=2).min(axis=1)
        cells = np.minimum(cells, d.reshape(mask.shape))
    return cells.astype(np.uint8)


@pytest.mark.parametrize("name", list(VOLUMES))
@pytest.mark.parametrize("mode", ["vote", "range"])
def test_grid_equals_naive(backend, name, mode):
    make, tf, spacing = VOLUMES[name]
    volume = engine.Volume(make(), spacing=spacing, backend=backend)
    grids = []
    for radius in RADII:
        grid, info = engine.build_grid(volume, tf, mode=mode, max_radius=radius)
        assert 0 < info.bricks_nonempty < info.bricks_total
        assert tuple(info.phases) == engine.GRID_PHASES and info.shape == grid.builder
        grids.append(grid)
    tree, _ = build_brick_lbvh(volume, tf, mode=mode)
    assert all(g.bricks == tree.bricks for g in grids)
    for cam_name, cam in cameras(volume).items():
        for ert in (0.95, None):
            naive, ni = engine.render(volume, tf, cam, None, step=0.5, ert=ert)
            assert naive[..., 3].max() > 0.05, "view must see the volume"
            _, bi = engine.render(volume, tf, cam, tree, step=0.5, ert=ert, path="bvh", pixel_stats=True)
            for grid in grids:
                img, gi = engine.render(volume, tf, cam, grid, step=0.5, ert=ert, pixel_stats=True)
                label = f"{backend}-{name}-{mode}-{grid.builder}-{cam_name}-ert{ert}"
                assert gi.path == "grid"
                assert_images_equal(img, naive, label)
                assert gi.samples <= ni.samples
                if ert is None:  # every brick box_interval hits is marched, none twice
                    for k in ("leaves", "samples"):
                        assert np.array_equal(gi.pixel_stats[k], bi.pixel_stats[k]), f"{label}: {k}"


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_distance_field_equals_brute_force(backend, seed):
    rng = np.random.default_rng(seed)
    data = np.zeros((40, 72, 57), np.uint8)  # bricks 8 x 9 x 5, the last ones partial in x
    for _ in range(3 + seed):
        z, y, x = (int(rng.integers(0, s)) for s in data.shape)
        data[z, y, x] = 255
    volume = engine.Volume(data, backend=backend)
    tf = threshold_tf(100)
    plain, _ = engine.build_grid(volume, tf, max_radius=1)
    mask = plain.bricks.mask()
    assert 0 < mask.sum() < mask.size
    assert np.array_equal(plain.cells, np.where(mask, 0, 1).astype(np.uint8))
    for cap in (2, 3, 6, 255):
        grid, info = engine.build_grid(volume, tf, max_radius=cap)
        assert np.array_equal(grid.cells, brute_force_cells(mask, cap)), f"cap {cap}"
        assert info.phases["distance"] >= 0 and grid.bricks == plain.bricks


def reference_cells(mask, cap):
    """min(cap, Chebyshev distance to the nearest True) per cell (0 on True), by scipy's chessboard
    distance transform: an implementation independent of the engine's separable passes."""
    if not mask.any():
        return np.full(mask.shape, cap, np.uint8)
    d = ndimage.distance_transform_cdt(~mask, metric="chessboard")
    return np.minimum(d, cap).astype(np.uint8)


def random_masks(seed):
    """(label, mask) pairs: random densities on shapes whose x extent crosses the CPU schedule's
    64-brick runs, one-brick-thin grids, single bricks in corners, lines and empty/full grids."""
    rng = np.random.default_rng(seed)
    for shape in [(9, 13, 70), (5, 3, 130), (1, 1, 64), (17, 1, 65), (1, 40, 1), (30, 2, 63)]:
        for density in (0.0, 0.002, 0.03, 0.3, 1.0):
            yield f"{shape}-{density}", rng.random(shape) < density
    corner = np.zeros((11, 12, 67), bool)
    corner[0, 0, 0] = corner[-1, -1, -1] = True
    yield "corners", corner
    line = np.zeros((20, 21, 66), bool)
    line[7, :, 40] = True
    line[:, 3, 65] = True
    yield "lines", line


@pytest.mark.parametrize("seed", [0, 1])
def test_grid_cells_both_schedules_equal_reference(backend, seed):
    """Both schedules of the distance field (the backend's own and the per-brick CUDA one) give
    the reference's bytes on every mask and cap, including caps the volumes never reach."""
    core = engine._backend.core(backend)
    for label, mask in random_masks(seed):
        flags = mask.astype(np.uint8) * np.uint8(1 + seed)  # any non-zero flag is non-empty
        for cap in (1, 2, 3, 8, 16, 255):
            want = reference_cells(mask, cap)
            for per_brick in (False, True):
                got = np.asarray(core.grid_cells(flags, cap, per_brick))
                assert got.shape == mask.shape
                assert np.array_equal(got, want), f"{label} cap {cap} per_brick {per_brick}"


# Bricks per axis (size 8): 1; 1 (partial); 2 in x; 2 in z and y; 7, 3, 9 = 2^k -+ 1 (partial
# last bricks); a one-voxel-thin slab of 5 x 7 bricks.
@pytest.mark.parametrize(
    "shape",
    [(8, 8, 8), (5, 3, 7), (8, 8, 16), (16, 9, 8), (8 * 7 - 1, 8 * 3, 8 * 9 - 3), (1, 8 * 4 + 1, 8 * 7 - 1)],
    ids=lambda s: "x".join(map(str, s)),
)
@pytest.mark.parametrize("kind", ["empty", "sparse", "dense"])
@pytest.mark.parametrize("mode", ["vote", "range"])
def test_degenerate_grids(backend, shape, kind, mode):
    volume = engine.Volume(degenerate_volume(shape, kind), backend=backend)
    tf = dense_tf() if kind == "dense" else threshold_tf(100)
    for radius in (1, 3):
        grid, info = engine.build_grid(volume, tf, mode=mode, max_radius=radius)
        if kind == "empty":
            assert info.bricks_nonempty == 0 and np.all(grid.cells == radius)
        if kind == "dense":
            assert info.bricks_nonempty == info.bricks_total and not grid.cells.any()
        for cam_name, cam in cameras(volume).items():
            for ert in (0.9, None):
                naive, _ = engine.render(volume, tf, cam, None, ert=ert)
                img, gi = engine.render(volume, tf, cam, grid, ert=ert)
                assert gi.path == "grid"
                assert_images_equal(img, naive, f"{backend}-{shape}-{kind}-{mode}-r{radius}-{cam_name}-ert{ert}")
                if kind == "empty":
                    assert gi.samples == 0 and gi.leaves == 0


@pytest.mark.parametrize("step", [1.0, 0.25, 0.3])
def test_grid_steps_and_camera_inside_volume(backend, step):
    arr = blobs((40, 40, 40), count=8, radius=5)
    volume = engine.Volume(arr, backend=backend)
    tf = threshold_tf(30)
    k, j, i = np.unravel_index(np.argmax(arr), arr.shape)
    inside = engine.PerspectiveCamera((i + 0.3, j + 0.6, k + 0.2), (0.3, -0.5, 0.8), (0, 1, 0), 40, 36, fovy=90)
    grids = [engine.build_grid(volume, tf, max_radius=r)[0] for r in (1, 4)]
    for cam in (inside, engine.OrthoCamera.fit(volume, 40, 40, (12, 0, 77))):
        naive, _ = engine.render(volume, tf, cam, None, step=step)
        for grid in grids:
            img, _ = engine.render(volume, tf, cam, grid, step=step)
            assert_images_equal(img, naive, f"{backend}-grid-inside-step{step}-{grid.builder}")


def test_distance_field_jumps_read_fewer_cells(backend):
    """Mostly empty space: jumps skip cell reads (same image, same marched bricks)."""
    volume = engine.Volume(blobs((96, 96, 96), count=3, radius=3.0), backend=backend)
    tf = threshold_tf(120)
    cam = engine.OrthoCamera.fit(volume, 64, 64, (15, 25, 0))
    plain, _ = engine.build_grid(volume, tf, max_radius=1)
    field, _ = engine.build_grid(volume, tf, max_radius=8)
    a, ai = engine.render(volume, tf, cam, plain, ert=None)
    b, bi = engine.render(volume, tf, cam, field, ert=None)
    assert_images_equal(b, a, f"{backend}-jumps")
    assert bi.leaves == ai.leaves and bi.samples == ai.samples
    assert bi.fetches < ai.fetches / 2


def test_grid_is_checked_against_the_volume(backend):
    volume = engine.Volume(noise_cubes(), backend=backend)
    tf = threshold_tf(100)
    cam = engine.OrthoCamera.fit(volume, 16, 16)
    for shape, match in (((41, 24, 17), "brick grid"), ((40, 24, 17), "voxels")):
        grid, _ = engine.build_grid(engine.Volume(noise_cubes(shape), backend=backend), tf)
        with pytest.raises(ValueError, match=match):
            engine.render(volume, tf, cam, grid)
    for bad in (0, 256, 2.5, True):
        with pytest.raises(ValueError, match="max_radius"):
            engine.build_grid(volume, tf, max_radius=bad)
    grid, _ = engine.build_grid(volume, tf)
    _, info = engine.render(volume, tf, cam, grid, path="naive")
    assert info.path == "naive" and info.fetches == 0
    assert repr(grid).startswith("MacrocellGrid(grid-dda")


def test_grid_and_ploc_are_bound_to_their_scene():
    """A grid or PLOC tree built under one transfer function is refused under another."""
    volume = engine.Volume(blobs((24, 24, 24)))
    cam = engine.OrthoCamera.fit(volume, 16, 16)
    grid, _ = engine.build_grid(volume, threshold_tf(60), max_radius=4)
    ploc, _ = engine.build_ploc(volume, threshold_tf(60), radius=4)
    for accel in (grid, ploc):
        engine.render(volume, threshold_tf(60), cam, accel)
        with pytest.raises(engine.SceneMismatchError, match="transfer function"):
            engine.render(volume, threshold_tf(90), cam, accel)
