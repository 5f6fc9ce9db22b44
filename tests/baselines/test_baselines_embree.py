"""Embree baseline: brick meshes, parity classes, and front-to-back brick lists equal to the brute-force rule."""

from __future__ import annotations

import numpy as np
import pytest

import engine
from baselines.brick_sequences import brute_force_sequences, ray_brick_intervals
from baselines.embree import (
    PARITY_CLASSES,
    TRIANGLES_PER_BOX,
    EmbreeBrickScene,
    box_mesh,
    DEFAULT_MAX_THREADS,
    core_count,
    default_thread_count,
    parity_class,
)

DIMS = np.array([37, 29, 41])  # not multiples of the brick size: partial bricks on every far face
BRICK = 8


def grid_coords(dims=DIMS, brick=BRICK) -> np.ndarray:
    nb = -(-np.asarray(dims) // brick)
    return np.stack(np.meshgrid(*[np.arange(k) for k in nb], indexing="ij"), -1).reshape(-1, 3)


def brick_set(count: int, seed: int, dims=DIMS, brick=BRICK) -> engine.BrickSet:
    """An engine BrickSet of count distinct bricks of the grid, chosen with a fixed seed."""
    rng = np.random.default_rng(seed)
    all_coords = grid_coords(dims, brick)
    coords = all_coords[np.sort(rng.choice(all_coords.shape[0], size=count, replace=False))]
    return bricks_at(coords, dims, brick)


def bricks_at(coords: np.ndarray, dims=DIMS, brick=BRICK) -> engine.BrickSet:
    """The BrickSet of the bricks at (x, y, z) coords."""
    nb = -(-np.asarray(dims) // brick)
    ids = coords[:, 0] + nb[0] * (coords[:, 1] + nb[1] * coords[:, 2])
    return engine.BrickSet(np.sort(ids), tuple(nb), brick, tuple(dims))


def clip_to_volume(origin: np.ndarray, direction: np.ndarray, dims=DIMS):
    """Entry points and lengths of rays in the volume box, as the engine's ray setup gives them."""
    o = origin.astype(np.float64)
    d = direction.astype(np.float64)
    zero = d == 0
    safe = np.where(zero, 1.0, d)
    t1, t2 = (0 - o) / safe, (dims - o) / safe
    t_in = np.maximum(np.where(zero, -np.inf, np.minimum(t1, t2)).max(1), 0.0)
    t_out = np.where(zero, np.inf, np.maximum(t1, t2)).min(1)
    inside = np.all(~zero | ((o >= 0) & (o <= dims)), axis=1) & (t_out > t_in)
    entry = np.clip(o + np.where(inside, t_in, 0.0)[:, None] * d, 0, dims)
    return entry.astype(np.float32), np.where(inside, t_out - t_in, 0.0).astype(np.float32)


def random_rays(count: int, seed: int):
    rng = np.random.default_rng(seed)
    origin = rng.uniform(-12, DIMS + 12, (count, 3))
    direction = rng.normal(size=(count, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    entry, length = clip_to_volume(origin, direction)
    return entry, direction.astype(np.float32), length


def face_plane_rays(seed: int):
    """Axis-aligned rays whose fixed coordinates lie exactly on brick faces, with +0.0 and -0.0 components."""
    rng = np.random.default_rng(seed)
    origins, directions = [], []
    planes = [np.unique(np.concatenate([np.arange(0, n + 1, BRICK), [n], np.arange(0, n, 3)])) for n in DIMS]
    for axis in range(3):
        others = [a for a in range(3) if a != axis]
        for sign in (1.0, -1.0):
            for zero in (0.0, -0.0):
                for _ in range(60):
                    o = np.zeros(3)
                    for a in others:
                        o[a] = rng.choice(planes[a])
                    o[axis] = 0.0 if sign > 0 else float(DIMS[axis])
                    d = np.full(3, zero)
                    d[axis] = sign
                    origins.append(o)
                    directions.append(d)
    origin = np.array(origins)
    direction = np.array(directions)
    entry, length = clip_to_volume(origin, direction)
    return entry, direction.astype(np.float32), length


def assert_same_sequences(got: engine.BrickSequence, want: engine.BrickSequence):
    assert got.rays == want.rays
    bad = np.nonzero(got.counts() != want.counts())[0]
    assert bad.size == 0, (
        f"{bad.size} rays differ in brick count, first ray {bad[0]}: {got.of_ray(bad[0])} vs {want.of_ray(bad[0])}"
    )
    assert np.array_equal(got.offsets, want.offsets)
    assert np.array_equal(got.brick_indices, want.brick_indices)


def test_box_mesh_has_twelve_triangles_covering_all_six_faces():
    lo = np.array([[1, 2, 3], [8, 8, 8]], np.float32)
    hi = np.array([[4, 7, 5], [16, 9, 11]], np.float32)
    vertices, triangles = box_mesh(lo, hi)
    assert vertices.shape == (16, 3) and triangles.shape == (2 * TRIANGLES_PER_BOX, 3)
    for box in range(2):
        tri = vertices[triangles[box * 12 : (box + 1) * 12]]
        assert np.all((tri == lo[box]) | (tri == hi[box]))
        normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        axes = np.argmax(np.abs(normals), axis=1)
        assert np.all(np.count_nonzero(normals, axis=1) == 1)
        # two triangles per face, each face covers the whole box side: areas add up
        for axis in range(3):
            on_axis = axes == axis
            assert np.count_nonzero(on_axis) == 4
            ext = np.delete(hi[box] - lo[box], axis)
            assert np.isclose(np.abs(normals[on_axis, axis]).sum() / 2, 2 * ext[0] * ext[1])


def test_bricks_of_one_parity_class_share_no_point():
    coords = grid_coords()
    klass = parity_class(coords)
    assert set(np.unique(klass)) == set(range(PARITY_CLASSES))
    for c in range(PARITY_CLASSES):
        members = coords[klass == c]
        diff = np.abs(members[:, None, :] - members[None, :, :])
        same = np.eye(members.shape[0], dtype=bool)
        # touching bricks differ by at most 1 on every axis
        assert not np.any(np.all(diff <= 1, axis=2) & ~same)


@pytest.mark.parametrize("count", [0, 1, 2, 3, 7, 9, 15, 17, 31, 33])
def test_sequences_equal_brute_force_on_random_rays(count):
    bricks = brick_set(count, seed=count)
    scene = EmbreeBrickScene.from_brick_set(bricks, DIMS)
    entry, direction, length = random_rays(3000, seed=100 + count)
    assert_same_sequences(
        scene.sequences(entry, direction, length), brute_force_sequences(entry, direction, length, bricks)
    )


@pytest.mark.parametrize("count", [1, 2, 33, 65])
def test_sequences_equal_brute_force_on_face_plane_rays(count):
    bricks = brick_set(count, seed=7 * count)
    scene = EmbreeBrickScene.from_brick_set(bricks, DIMS)
    entry, direction, length = face_plane_rays(seed=count)
    assert np.any(np.signbit(direction) & (direction == 0)), "the test needs -0.0 components"
    want = brute_force_sequences(entry, direction, length, bricks)
    assert want.brick_indices.size > 0
    assert_same_sequences(scene.sequences(entry, direction, length), want)


def test_all_bricks_and_rays_along_brick_edges():
    bricks = brick_set(grid_coords().shape[0], seed=0)
    scene = EmbreeBrickScene.from_brick_set(bricks, DIMS)
    entry, direction, length = face_plane_rays(seed=5)
    seq = scene.sequences(entry, direction, length)
    assert_same_sequences(seq, brute_force_sequences(entry, direction, length, bricks))
    # every brick grid is full: a ray along an axis visits ceil(extent / 8) bricks, one per layer
    axis = np.argmax(np.abs(direction), axis=1)
    expected = -(-DIMS[axis] // BRICK)
    assert np.array_equal(seq.counts()[length > 0], expected[length > 0])


def test_face_plane_rule_is_half_open_except_at_the_far_face():
    bricks = bricks_at(np.array([[0, 0, 0], [1, 0, 0], [4, 0, 0]]))  # boxes x in [0, 8], [8, 16], [32, 37]
    lo, hi = bricks.boxes()
    assert lo[:, 0].tolist() == [0, 8, 32] and hi[:, 0].tolist() == [8, 16, 37] and np.all(hi[:, 1:] == 8)
    # rays along +y in the plane x = 8 (shared by bricks 0 and 1), x = 37 (far face), x = 0
    entry = np.array([[8, 0, 4], [37, 0, 4], [0, 0, 4], [16, 0, 4]], np.float32)
    direction = np.array([[-0.0, 1, 0.0], [0.0, 1, -0.0], [0.0, 1, 0.0], [0.0, 1, 0.0]], np.float32)
    length = np.full(4, 29, np.float32)
    seq = brute_force_sequences(entry, direction, length, bricks)
    assert [list(seq.of_ray(r)) for r in range(4)] == [[1], [2], [0], []]


def test_corner_touch_is_not_on_the_ray():
    lo = np.array([[0, 0, 0], [8, 8, 0]], np.float32)
    hi = np.array([[8, 8, 8], [16, 16, 8]], np.float32)
    # passes through the shared edge x = y = 8 diagonally: touches both bricks at one point only
    entry = np.array([[0, 16, 4]], np.float32)
    direction = np.array([[1, -1, 0]], np.float32) / np.sqrt(np.float32(2))
    t_in, t_out, on = ray_brick_intervals(entry, direction, np.array([30.0]), lo, hi, DIMS)
    assert np.allclose(t_in, t_out) and not np.any(on)


def test_engine_rays_give_brute_force_lists():
    rng = np.random.default_rng(11)
    data = (rng.random((DIMS[2], DIMS[1], DIMS[0])) > 0.97).astype(np.uint8) * 200
    volume = engine.Volume(data, brick_size=BRICK)
    tf = engine.TransferFunction.from_points([(0, 0, 0, 0, 0), (100, 0, 0, 0, 0), (255, 1, 1, 1, 0.5)], (0, 255))
    bricks = volume.classify(tf, mode="range")
    assert 0 < bricks.count < bricks.total
    scene = EmbreeBrickScene.from_brick_set(bricks, volume.dims)
    for rotation in [(0, 0, 0), (0, 90, 0), (90, 0, 0), (17, 33, 5)]:
        for camera in (
            engine.OrthoCamera.fit(volume, 40, 30, rotation=rotation),
            engine.PerspectiveCamera.fit(volume, 40, 30, rotation=rotation),
        ):
            rays = engine.ray_setup(volume, camera)
            got = scene.sequences(rays["entry"], rays["dir"], rays["length"])
            assert_same_sequences(got, brute_force_sequences(rays["entry"], rays["dir"], rays["length"], bricks))


def test_thread_count_does_not_change_the_lists():
    scene = EmbreeBrickScene.from_brick_set(brick_set(65, seed=3), DIMS)
    entry, direction, length = random_rays(5000, seed=4)
    one = scene.sequences(entry, direction, length, threads=1, chunk=512)
    many = scene.sequences(entry, direction, length, threads=4, chunk=512)
    assert_same_sequences(many, one)
    assert 1 <= default_thread_count() == min(core_count(), DEFAULT_MAX_THREADS)


def test_zero_rays_and_missing_rays():
    scene = EmbreeBrickScene.from_brick_set(brick_set(5, seed=1), DIMS)
    empty = scene.sequences(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0))
    assert empty.rays == 0 and empty.offsets.tolist() == [0]
    missed = scene.sequences(np.zeros((4, 3)), np.tile([[1.0, 0, 0]], (4, 1)), np.zeros(4))
    assert missed.offsets.tolist() == [0, 0, 0, 0, 0]


def test_timings_and_stats_are_reported():
    bricks = brick_set(17, seed=2)
    scene = EmbreeBrickScene.from_brick_set(bricks, DIMS)
    assert set(scene.timings_ms) == {"mesh", "commit"}
    assert all(v >= 0 for v in scene.timings_ms.values())
    assert scene.stats() == {"bricks": 17, "triangles": 17 * 12, "scenes": len(np.unique(parity_class(bricks.coords)))}


def test_bad_input_is_rejected():
    scene = EmbreeBrickScene.from_brick_set(brick_set(3, seed=1), DIMS)
    with pytest.raises(ValueError, match="disagree"):
        scene.sequences(np.zeros((3, 3)), np.ones((2, 3)), np.ones(3))
    with pytest.raises(ValueError, match="finite"):
        scene.sequences(np.full((1, 3), np.nan), np.ones((1, 3)), np.ones(1))
    with pytest.raises(ValueError, match="zero direction"):
        scene.sequences(np.zeros((1, 3)), np.zeros((1, 3)), np.ones(1))
