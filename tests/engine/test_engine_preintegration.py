"""Pre-integrated classification (engine/include/bvh/render/preintegration.h): the segment table against a
float64 integration of the same model, its exact zeros and diagonal; and images of every accelerator
bit-identical to naive marching with pre-integration on, on scenes built to catch a wrong skip of a
segment (docs/ARCHITECTURE.md, the exact-equality contract, rule 8)."""

import numpy as np
import pytest

import engine
from engine.scenes import band_tf, blobs, threshold_tf
from tests.helpers.images import assert_images_equal
from tests.helpers.scenes import SHAPES, cameras, degenerate_volume

PRE = "preintegrated"
BRICK = 8


def reference_segment(tf, i, j, step):
    """Float64 (r, g, b, a) of the segment from entry i to entry j by fine quadrature of the model:
    extinction and colour linear between entries, the value linear along the segment, colour the
    extinction-weighted mean times the opacity."""
    table = tf.table.astype(np.float64)
    tau = -np.log1p(-np.minimum(table[:, 3], 1 - 1e-16))
    if i == j:
        alpha = -np.expm1(-step * tau[i])
        return np.concatenate([alpha * table[i, :3], [alpha]])
    x = np.linspace(i, j, 20001)
    t = np.interp(x, np.arange(tf.size), tau)
    rgb = np.stack([np.interp(x, np.arange(tf.size), table[:, c]) for c in range(3)], axis=1)
    mean_tau = np.trapezoid(t, x) / (j - i)
    alpha = -np.expm1(-step * mean_tau)
    depth = np.trapezoid(t, x)
    colour = alpha * np.trapezoid(rgb * t[:, None], x, axis=0) / depth if depth != 0 else np.zeros(3)
    return np.concatenate([colour, [alpha]])


@pytest.mark.parametrize("n", [2, 3, 17, 256])
def test_segment_table_integrates_the_model(n):
    rng = np.random.default_rng(n)
    table = rng.uniform(0, 1, (n, 4)) * (rng.uniform(0, 1, (n, 1)) > 0.3)
    table[:, 3] *= 0.9
    tf = engine.TransferFunction(table, (0.0, 255.0))
    records, _, _ = tf.preintegrated(0.5)
    assert records.shape == (n, n, 4) and records.dtype == np.float32
    pairs = [(0, 0), (0, n - 1), (n - 1, 0), (n // 2, n // 2)] + [tuple(rng.integers(0, n, 2)) for _ in range(6)]
    for i, j in pairs:
        np.testing.assert_allclose(records[i, j], reference_segment(tf, int(i), int(j), 0.5), rtol=2e-6, atol=1e-7)


@pytest.mark.parametrize("step", [0.05, 0.5, 1.7])
def test_diagonal_is_the_point_model(step):
    tf = band_tf(100, 20, (0.0, 255.0))
    records, _, _ = tf.preintegrated(step)
    diag = records[np.arange(tf.size), np.arange(tf.size)]
    corrected = tf.opacity_corrected(step)
    np.testing.assert_allclose(diag[:, 3], corrected[:, 3], rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(diag[:, :3], corrected[:, :3] * corrected[:, 3:], rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize("n", [256, 1024])
def test_segments_over_zero_entries_are_exactly_zero(n):
    """A segment whose value interval holds only raw entries of alpha 0 has every channel exactly 0, also
    beyond non-zero entries (running integrals of zeros are equal); clear_through is the first
    non-zero entry minus one, clear_from the last plus one."""
    table = np.zeros((n, 4))
    table[:, :3] = 0.7
    spike = n // 2
    table[spike - 1 : spike + 2, 3] = [0.2, 0.9, 0.2]
    table[n - 3, 3] = 1.0
    tf = engine.TransferFunction(table, (0.0, 1.0))
    records, clear_through, clear_from = tf.preintegrated(0.5)
    assert clear_through == spike - 2 and clear_from == n - 2
    assert not np.any(records[: spike - 1, : spike - 1]) and not np.any(records[n - 2 :, n - 2 :])
    lo, hi = np.arange(n)[:, None], np.arange(n)[None, :]
    a, b = np.minimum(lo, hi), np.maximum(lo, hi)
    reaches = ((a <= spike + 1) & (b >= spike - 1)) | ((a <= n - 3) & (b >= n - 3))
    assert np.all(records[~reaches] == 0)
    assert np.all(records[reaches][:, 3] > 0)
    assert np.all(records[n - 3, :, 3] == 1) and np.all(records[:, n - 3, 3] == 1)


def test_empty_table_is_clear_everywhere():
    tf = engine.TransferFunction(np.zeros((5, 4)), (0.0, 1.0))
    records, clear_through, clear_from = tf.preintegrated(1.0)
    assert not np.any(records) and clear_through == 5 and clear_from == -1


def test_thin_feature_is_integrated_not_sampled():
    """A sheet where the value jumps across a narrow TF band, viewed along its normal: point samples
    straddle the band at step 2, segments cross it on every ray."""
    array = np.zeros((8, 8, 40), np.uint8)
    array[:, :, 21:] = 200  # the value crosses the band between x = 20.5 and 21.5, between samples
    volume = engine.Volume(array)
    tf = band_tf(100, 2, (0.0, 255.0))
    cam = engine.OrthoCamera.fit(volume, 16, 16, (0, 90, 0))
    point, _ = engine.render(volume, tf, cam, step=2.0, ert=None)
    pre, info = engine.render(volume, tf, cam, step=2.0, ert=None, classification=PRE)
    inside = engine.ray_setup(volume, cam, step=2.0)["length"] > 0
    assert info.classification == PRE and inside.sum() >= 16 and point[..., 3].max() < 1e-3
    assert pre[..., 3][inside].min() > 0.01


def test_table_is_built_on_a_change_and_reused():
    volume = engine.Volume(blobs((20, 20, 20)))
    cam = engine.OrthoCamera.fit(volume, 8, 8)
    tf = threshold_tf(60, n=1024)
    _, first = engine.render(volume, tf, cam, classification=PRE)
    _, again = engine.render(volume, tf, cam, classification=PRE)
    _, other_step = engine.render(volume, tf, cam, step=0.3, classification=PRE)
    _, point = engine.render(volume, tf, cam)
    assert first.preintegration_ms > 0 and again.preintegration_ms == 0 and other_step.preintegration_ms > 0
    assert point.preintegration_ms == 0 and point.classification == engine.DEFAULT_CLASSIFICATION


def test_classification_argument_errors():
    volume = engine.Volume(blobs((10, 10, 10)))
    cam = engine.OrthoCamera.fit(volume, 4, 4)
    with pytest.raises(ValueError, match="classification must be one of"):
        engine.render(volume, threshold_tf(), cam, classification="exact")
    big = engine.TransferFunction(np.zeros((engine.vocabulary.MAX_SEGMENT_TABLE_ENTRIES + 1, 4)), (0.0, 1.0))
    with pytest.raises(ValueError, match="at most"):
        engine.render(volume, big, cam, classification=PRE)


def jump_sheet(shape=(17, 20, 57)):
    """uint8 volume whose value jumps from 5 to 200 across a stepped sheet at x = 18..21, inside brick 2:
    under a band at 100 only that brick column is non-empty, the bricks on its left (range [5, 5]) and
    right ([200, 200]) are empty, and the band's value lies between their ranges, so only segments that
    cross the sheet see it (at 2.5 bricks, some with both samples in those empty bricks)."""
    z, y, x = np.indices(shape)
    edge = 18 + (y + 2 * z) % 4
    return np.where(x >= edge, 200, 5).astype(np.uint8)


def views(volume):
    """The shared six views, and two whose rays run nearly along x and enter through the y and z faces at
    every phase of the sample grid (so that at large steps consecutive samples straddle brick columns)."""
    out = cameras(volume)
    out["graze-ortho"] = engine.OrthoCamera.fit(volume, 48, 40, (0, 70, 0))
    out["graze-persp"] = engine.PerspectiveCamera.fit(volume, 40, 40, (10, 80, 0))
    return out


def corner_specks(shape=(33, 31, 25)):
    """uint8 volume of hard-edged specks on brick corners, edges and faces (values 230), the rest 10."""
    array = np.full(shape, 10, np.uint8)
    for z, y, x in [(7, 7, 7), (8, 16, 8), (15, 8, 16), (24, 23, 15), (16, 0, 8), (31, 15, 23)]:
        array[z : z + 2, y : y + 2, x : x + 2] = 230
    return array


# name -> (array, transfer function): scenes where a segment between two samples in different bricks
# carries opacity that neither sample has
SCENES = {
    "jump-sheet": (jump_sheet, band_tf(100, 3, (0.0, 255.0))),
    "corner-specks": (corner_specks, band_tf(120, 8, (0.0, 255.0))),
    "sparse-specks": (lambda: degenerate_volume((17, 33, 31), "sparse"), threshold_tf(150)),
}
STEPS = [0.25, 0.5, 1.7, 2.5 * BRICK]


def accelerators(volume, tf, mode):
    """Every accelerator the engine builds: each tree shape, PLOC, the macrocell grid and a distance grid."""
    out = {}
    for shape, (opts, _) in SHAPES.items():
        out[shape], _ = engine.build_lbvh(volume, tf, mode=mode, **opts)
    out["ploc"], _ = engine.build_ploc(volume, tf, mode=mode)
    out["grid"], _ = engine.build_grid(volume, tf, mode=mode)
    out["grid-distance"], _ = engine.build_grid(volume, tf, mode=mode, max_radius=4)
    return out


@pytest.mark.parametrize("mode", ["vote", "range"])
@pytest.mark.parametrize("scene", list(SCENES))
def test_every_accelerator_equals_naive_with_segments(backend, scene, mode):
    make, tf = SCENES[scene]
    volume = engine.Volume(make(), brick_size=BRICK, backend=backend)
    accels = accelerators(volume, tf, mode)
    for cam_name, cam in views(volume).items():
        for step in STEPS:
            for ert in (0.9, None):
                naive, _ = engine.render(volume, tf, cam, None, step=step, ert=ert, classification=PRE)
                for name, accel in accels.items():
                    path = "bvh" if isinstance(accel, engine.Tree) else "auto"
                    img, _ = engine.render(volume, tf, cam, accel, step=step, ert=ert, path=path, classification=PRE)
                    assert_images_equal(img, naive, f"{backend}-{scene}-{mode}-{name}-{cam_name}-s{step}-ert{ert}")


def test_the_sheet_between_empty_bricks_is_seen_at_every_step(backend):
    """The jump sheet's band is seen by segments at steps up to 2.5 bricks, where consecutive samples lie
    in empty bricks on either side of it: the scenes above test the skip that would drop them."""
    make, tf = SCENES["jump-sheet"]
    volume = engine.Volume(make(), brick_size=BRICK, backend=backend)
    bricks = volume.classify(tf, "range")
    assert 0 < bricks.count < bricks.total
    cam = engine.OrthoCamera.fit(volume, 24, 24, (0, 90, 0))
    for step in STEPS:
        inside = engine.ray_setup(volume, cam, step=step)["length"] > 0
        img, _ = engine.render(volume, tf, cam, None, step=step, ert=None, classification=PRE)
        assert inside.sum() > 20 and np.all(img[..., 3][inside] > 0), step


@pytest.mark.parametrize("shape", [(1, 1, 1), (2, 2, 2), (1, 9, 2), (17, 15, 33)])
@pytest.mark.parametrize("kind", ["empty", "dense", "sparse"])
def test_degenerate_volumes(backend, shape, kind):
    volume = engine.Volume(degenerate_volume(shape, kind), backend=backend)
    tf = threshold_tf(150) if kind != "dense" else threshold_tf(0)
    accels = accelerators(volume, tf, "range") if kind == "sparse" and min(shape) > 2 else {}
    for cam in (engine.OrthoCamera.fit(volume, 12, 10, (20, 30, 0)), engine.PerspectiveCamera.fit(volume, 9, 9)):
        naive, _ = engine.render(volume, tf, cam, None, classification=PRE)
        if kind == "empty":
            assert not np.any(naive)
        for name, accel in accels.items():
            img, _ = engine.render(volume, tf, cam, accel, classification=PRE)
            assert_images_equal(img, naive, f"{backend}-degenerate-{shape}-{kind}-{name}")


# The CPU cell map under pre-integration (cell_occupancy.h, SegmentClassification::skips_clear): a sample of
# a clear cell goes uninterpolated only where the segment ending at it is clear, and the cells of bricks the
# classification leaves out are opened (their values may lie above the features).


def tiny_alpha_band(center=100, width=3):
    """band_tf whose entries below the band have alpha 1e-20: positive raw alphas whose opacity-corrected
    alpha is 0, so the segment table's clear_through lies below the point table's."""
    tf = band_tf(center, width, (0.0, 255.0))
    table = tf.table.copy()
    lo = int(np.flatnonzero(table[:, 3] > 0)[0])
    table[lo - 12 : lo, 3] = 1e-20
    return engine.TransferFunction(table, tf.domain)


def low_shell(shape=(19, 21, 23), seed=3):
    """uint8 volume: a noisy low background, a ball at 100 (the band's centre) around a core at 200, patches
    one value below and above the band's edges, and single voxels at 100 and 200 on brick corners."""
    rng = np.random.default_rng(seed)
    array = rng.integers(0, 90, shape).astype(np.uint8)
    z, y, x = np.indices(shape)
    r2 = (z - 9) ** 2 + (y - 10) ** 2 + (x - 11) ** 2
    array[r2 <= 30] = 100
    array[r2 <= 8] = 200
    for value, (cz, cy, cx) in zip((96, 97, 103, 104), ((3, 3, 4), (15, 4, 5), (4, 16, 18), (15, 17, 4))):
        array[(z - cz) ** 2 + (y - cy) ** 2 + (x - cx) ** 2 <= 3] = value
    for value, (cz, cy, cx) in zip((100, 200, 200), ((8, 8, 16), (16, 8, 8), (shape[0] - 1, 0, shape[2] - 1))):
        array[cz, cy, cx] = value
    return array


# name -> (array, transfer function, brick edge): thin features between low and high clear values
CELL_MAP_SCENES = {
    "jump-sheet": (jump_sheet, band_tf(100, 3, (0.0, 255.0)), BRICK),
    "low-shell": (low_shell, band_tf(100, 3, (0.0, 255.0)), 4),
    "tiny-alpha": (low_shell, tiny_alpha_band(), 4),
}


def map_views(volume, step):
    """Rotated orthographic, perspective and grazing views, some from the jump sheet's high side (the rays
    that go from a low-clear sample into a left-out brick of high values), with enough pixels for the cell
    map to be made (kCellMapMinSamplesPerVoxel = 2 sample positions per voxel, with room)."""
    voxels, diagonal = np.prod(volume.dims), np.linalg.norm(volume.dims)
    side = max(40, int(np.ceil(np.sqrt(3.0 * voxels * step / diagonal))))
    return {
        "ortho-rot": engine.OrthoCamera.fit(volume, side, side, (30, 40, 10)),
        "persp-rot": engine.PerspectiveCamera.fit(volume, side, side, (-25, 130, 70)),
        "graze": engine.OrthoCamera.fit(volume, side, side, (0, 70, 0)),
        "graze-back": engine.OrthoCamera.fit(volume, side, side, (0, -70, 0)),
        "persp-back": engine.PerspectiveCamera.fit(volume, side, side, (10, -100, 20)),
    }


@pytest.mark.parametrize("scene", list(CELL_MAP_SCENES))
def test_cell_map_with_segments_changes_nothing(scene):
    make, tf, brick = CELL_MAP_SCENES[scene]
    volume = engine.Volume(make(), brick_size=brick, backend="cpu")
    trees = {
        "exact": engine.build_lbvh(volume, tf, mode="range")[0],
        "sparse-leaves": engine.build_lbvh(volume, tf, mode="range", leaves="merged", min_fill=0.05)[0],
    }
    for step in (0.25, 0.5, 1.7, 2.5 * brick):
        for cam_name, cam in map_views(volume, step).items():
            for ert in (0.9, None):
                label = f"{scene}-{cam_name}-s{step}-ert{ert}"
                ref, ri = engine.render(
                    volume, tf, cam, step=step, ert=ert, path="naive", cell_map=False, classification=PRE
                )
                naive, ni = engine.render(volume, tf, cam, step=step, ert=ert, path="naive", classification=PRE)
                assert ni.cell_map and not ri.cell_map and ni.samples == ri.samples, label
                assert_images_equal(naive, ref, f"{label}-naive")
                for name, tree in trees.items():
                    img, bi = engine.render(volume, tf, cam, tree, step=step, ert=ert, path="bvh", classification=PRE)
                    assert bi.cell_map, label
                    assert_images_equal(img, ref, f"{label}-{name}")


def test_cell_map_scenes_see_their_features():
    """The scenes above are not trivially equal: their pre-integrated images carry opacity, and the tiny
    alphas below the band reach the image (a segment over them has alpha > 0, a point sample 0)."""
    for make, tf, brick in CELL_MAP_SCENES.values():
        volume = engine.Volume(make(), brick_size=brick, backend="cpu")
        img, _ = engine.render(volume, tf, engine.OrthoCamera.fit(volume, 32, 32, (30, 40, 10)), classification=PRE)
        assert img[..., 3].max() > 0.1
    _, clear_through, _ = tiny_alpha_band().preintegrated(0.5)
    point_first = np.flatnonzero(tiny_alpha_band().opacity_corrected(0.5)[:, 3] > 0)[0]
    assert clear_through < point_first - 1
