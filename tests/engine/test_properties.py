"""Property-based tests (hypothesis): random small volumes, transfer functions, cameras, steps and
early-termination thresholds keep the exact-equality contract (docs/ARCHITECTURE.md) on every accelerator:
the engine's LBVH in modes vote and range, a second tree type with overlapping siblings (random
pairing of single-brick leaves, rendered by the engine's ordered traversal), and a brick sequence
from a brute-force slab ordering, all bit for bit equal to naive marching.

Examples are derandomized (a fixed sequence) and few enough for a 2-core default run; only scenes
whose naive image shows something count (empty views are the stress suite's business).
"""

import math

import numpy as np
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import engine
from tests.helpers.images import assert_images_equal

SETTINGS = settings(
    max_examples=40,
    deadline=None,
    derandomize=True,
    print_blob=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
DTYPES = (np.uint8, np.uint16, np.float32)
RIGHT_ANGLES = (0.0, 90.0, -90.0, 180.0, 270.0)


def dtype_max(dtype):
    """Largest value the generated volumes of a dtype take (255 for float32)."""
    return 255.0 if dtype == np.float32 else float(np.iinfo(dtype).max)


@st.composite
def volumes(draw):
    """(array (nz, ny, nx), spacing, brick_size): 1-3 features (thresholded blobs, constant boxes,
    boxes of noise) on a zero background, sometimes noise everywhere; all three dtypes. Dims,
    dtype and brick size come from hypothesis, the contents from a numpy generator it seeds."""
    nx, ny, nz = (draw(st.integers(1, 20)) for _ in range(3))
    dtype = draw(st.sampled_from(DTYPES))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    top = dtype_max(dtype)
    out = np.zeros((nz, ny, nx))
    z, y, x = np.meshgrid(*(np.arange(n) + 0.5 for n in (nz, ny, nx)), indexing="ij")
    for _ in range(rng.integers(1, 4)):
        kind = rng.choice(("blob", "box", "noise-box"))
        c = rng.uniform(0, 1, 3) * (nx, ny, nz)
        if kind == "blob":
            r = rng.uniform(0.7, 4.0)
            blob = top * 0.9 * np.exp(-((x - c[0]) ** 2 + (y - c[1]) ** 2 + (z - c[2]) ** 2) / (2 * r * r))
            out = np.maximum(out, np.where(blob > 0.05 * top, blob, 0.0))
        else:
            half = rng.uniform(0.5, 5.0, 3)
            inside = (np.abs(x - c[0]) < half[0]) & (np.abs(y - c[1]) < half[1]) & (np.abs(z - c[2]) < half[2])
            values = rng.uniform(0.2 * top, top, out.shape) if kind == "noise-box" else rng.uniform(0.2 * top, top)
            out = np.where(inside, values, out)
    if rng.random() < 0.15:
        out = np.maximum(out, rng.uniform(0, top, out.shape))
    arr = out.astype(np.float32) if dtype == np.float32 else np.clip(np.rint(out), 0, top).astype(dtype)
    spacing = draw(st.sampled_from(((1.0, 1.0, 1.0), (0.5, 1.0, 2.0), (1.0, 0.4, 1.0), (3.0, 3.0, 3.0))))
    return arr, spacing, draw(st.sampled_from((4, 8)))


@st.composite
def transfer_functions(draw, arr):
    """Sparse tables: alpha > 0 only in a window of entries (sometimes a single entry, sometimes
    alpha 1), mostly placed at the table position of a value the volume holds and with the zero
    background transparent; the domain may cut the values or exceed them."""
    top = dtype_max(arr.dtype.type)
    n = draw(st.sampled_from((2, 5, 16, 64, 256)))
    lo = draw(st.sampled_from((0.0, 0.1 * top, -0.2 * top)))
    hi = draw(st.sampled_from((top, 0.6 * top, 1.5 * top)))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    table = np.zeros((n, 4))
    table[:, :3] = rng.uniform(0, 1, (n, 3))
    width = int(rng.choice((max(1, n // 4), 3, 1, 0, n)))
    values = arr[arr > 0].ravel()
    if values.size and rng.random() < 0.8:
        v = float(values[rng.integers(values.size)])
        j0 = int(np.clip(math.floor((v - lo) * (n - 1) / (hi - lo)) - width // 2, 0, n - 1))
    else:
        j0 = int(rng.integers(0, n))
    j1 = min(n - 1, j0 + width)
    table[j0 : j1 + 1, 3] = rng.uniform(0.05, 1.0, j1 - j0 + 1)
    if rng.random() < 0.3:
        table[j0, 3] = 1.0
    if rng.random() < 0.8:  # the zero background transparent, so that bricks can be empty
        x0 = math.floor(np.clip((0.0 - lo) * (n - 1) / (hi - lo), 0, n - 1))
        table[max(0, x0 - 1) : x0 + 2, 3] = 0.0
    return engine.TransferFunction(table, (lo, hi))


def angles():
    """Rotation angles in degrees: exact right angles or any float in [-180, 180]."""
    return st.one_of(st.sampled_from(RIGHT_ANGLES), st.floats(-180.0, 180.0, allow_nan=False))


@st.composite
def cameras(draw, volume):
    """Fitted ortho/perspective views (random or right-angle rotations), exact axis-aligned grids
    whose rays lie in voxel face planes (zero components +0.0 or -0.0), or an eye inside."""
    kind = draw(st.sampled_from(("ortho", "persp", "axis", "inside")))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    w, h = (int(rng.integers(1, 4)) if rng.random() < 0.15 else int(rng.integers(4, 13)) for _ in range(2))
    if kind in ("ortho", "persp"):
        rot = (draw(angles()), draw(angles()), draw(angles()))
        cls = engine.OrthoCamera if kind == "ortho" else engine.PerspectiveCamera
        return cls.fit(volume, w, h, rot)
    dims = np.array(volume.dims, dtype=np.float64)
    sp = np.array(volume.spacing)
    if kind == "axis":
        axis = draw(st.integers(0, 2))
        sign = draw(st.sampled_from((1.0, -1.0)))
        zero = math.copysign(0.0, draw(st.sampled_from((1.0, -1.0))))
        forward = [zero, zero, zero]
        forward[axis] = sign
        up_axis = (axis + 1) % 3
        up = [zero, zero, zero]
        up[up_axis] = 1.0
        pixel = draw(st.sampled_from((1.0, 0.5, 0.25)))
        eye = np.zeros(3)
        eye[axis] = -2.0 if sign > 0 else dims[axis] + 2.0
        eye[3 - axis - up_axis] = np.floor(dims[3 - axis - up_axis] / 2) + (0.5 * pixel if w % 2 == 0 else 0.0)
        eye[up_axis] = np.floor(dims[up_axis] / 2) + (0.5 * pixel if h % 2 == 0 else 0.0)
        r_axis = 3 - axis - up_axis
        return engine.OrthoCamera(np.array(volume.origin) + eye * sp, forward, up, w, h, pixel * sp[r_axis])
    inner = st.one_of(st.floats(0.1, 0.9), st.sampled_from((0.0, 0.5, 1.0)))
    eye = np.array([draw(inner) for _ in range(3)]) * dims * sp
    fwd = np.array([draw(st.floats(-1.0, 1.0)) for _ in range(3)])
    if np.linalg.norm(fwd) < 1e-3:
        fwd = np.array([0.3, -0.2, 1.0])
    up = (0.0, 1.0, 0.0) if abs(fwd[1]) < 0.9 * np.linalg.norm(fwd) else (1.0, 0.0, 0.0)
    return engine.PerspectiveCamera(eye, fwd, up, w, h, fovy=draw(st.floats(20.0, 150.0)))


@st.composite
def scenes(draw):
    """A volume, its transfer function, a camera, a step and an early-termination threshold."""
    arr, spacing, brick_size = draw(volumes())
    volume = engine.Volume(arr, spacing=spacing, brick_size=brick_size)
    tf = draw(transfer_functions(arr))
    camera = draw(cameras(volume))
    step = draw(st.one_of(st.sampled_from((0.25, 0.5, 1.0, 2.0)), st.floats(0.05, 2.5)))
    ert = draw(st.sampled_from((None, 0.5, 0.9, 0.99, 1.0)))
    return volume, tf, camera, step, ert


def random_pairing_tree(bricks, seed):
    """A valid tree whose siblings overlap: single-brick leaves paired at random into a hierarchy."""
    rng = np.random.default_rng(seed)
    if bricks.count == 0:
        empty = np.zeros((0, 3), np.float32)
        return engine.Tree.from_arrays(empty, empty, np.zeros(0), np.zeros(0), np.zeros(0), bricks=bricks)
    lo_b, hi_b = bricks.boxes()
    lo, hi = list(lo_b), list(hi_b)
    left, right = list(range(bricks.count)), [-1] * bricks.count
    ids = list(range(bricks.count))
    while len(ids) > 1:
        rng.shuffle(ids)
        a, b = ids.pop(), ids.pop()
        lo.append(np.minimum(lo[a], lo[b]))
        hi.append(np.maximum(hi[a], hi[b]))
        left.append(a)
        right.append(b)
        ids.append(len(left) - 1)
    order = [ids[0]] + [i for i in range(len(left)) if i != ids[0]]
    new = {old: i for i, old in enumerate(order)}
    L = [new[left[i]] if right[i] >= 0 else left[i] for i in order]
    R = [new[right[i]] if right[i] >= 0 else right[i] for i in order]
    return engine.Tree.from_arrays(
        np.array([lo[i] for i in order]),
        np.array([hi[i] for i in order]),
        np.array(L),
        np.array(R),
        np.arange(bricks.count),
        bricks=bricks,
        builder="random-pairing",
    )


def brute_force_sequence(volume, bricks, camera, step, pad=1e-4):
    """Per-ray brick lists by a float64 slab test of every brick box grown by ``pad`` voxels (a
    superset of the bricks holding samples), ordered by entry distance."""
    rays = engine.ray_setup(volume, camera, step)
    e = rays["entry"].reshape(-1, 1, 3).astype(np.float64)
    d = rays["dir"].reshape(-1, 1, 3).astype(np.float64)
    length = rays["length"].reshape(-1, 1).astype(np.float64)
    lo, hi = bricks.boxes()
    lo, hi = lo[None].astype(np.float64) - pad, hi[None].astype(np.float64) + pad
    with np.errstate(divide="ignore", invalid="ignore"):
        t0, t1 = (lo - e) / d, (hi - e) / d
    flat = d == 0
    inside = (lo <= e) & (e <= hi)
    near = np.where(flat, np.where(inside, -np.inf, np.inf), np.minimum(t0, t1)).max(axis=2)
    far = np.where(flat, np.where(inside, np.inf, -np.inf), np.maximum(t0, t1)).min(axis=2)
    hit = (near <= far) & (far >= 0) & (near <= length) & (length > 0)
    lists = [np.nonzero(hit[r])[0][np.argsort(near[r][hit[r]], kind="stable")] for r in range(hit.shape[0])]
    offsets = np.concatenate([[0], np.cumsum([len(x) for x in lists])]).astype(np.int64)
    indices = np.concatenate(lists).astype(np.int32) if lists else np.zeros(0, np.int32)
    return engine.BrickSequence(offsets, indices, bricks, builder="brute-force")


def _name(tag, volume, camera, step, ert):
    return f"prop-{tag}-{'x'.join(map(str, volume.dims))}-{volume.dtype}-b{volume.brick_size}-step{step:.3g}-ert{ert}"


@SETTINGS
@given(scenes())
def test_lbvh_vote_and_range_equal_naive(scene):
    """The engine's LBVH (vote and range, traversal forced even when every brick is non-empty)."""
    volume, tf, camera, step, ert = scene
    naive, ni = engine.render(volume, tf, camera, step=step, ert=ert)
    assume(naive[..., 3].max() > 0)
    for mode in ("vote", "range"):
        tree, _ = engine.build_lbvh(volume, tf, mode=mode, cache=False)
        img, info = engine.render(volume, tf, camera, tree, step=step, ert=ert, force_bvh=True)
        assert_images_equal(img, naive, _name(f"lbvh-{mode}", volume, camera, step, ert))
        assert info.samples <= ni.samples


@SETTINGS
@given(scenes(), st.integers(0, 2**16))
def test_overlapping_tree_and_brick_sequence_equal_naive(scene, seed):
    """A random-pairing tree (ordered traversal) and a brute-force brick sequence."""
    volume, tf, camera, step, ert = scene
    naive, _ = engine.render(volume, tf, camera, step=step, ert=ert)
    assume(naive[..., 3].max() > 0)
    bricks = volume.classify(tf, "range")
    tree = random_pairing_tree(bricks, seed)
    assert tree.validate().disjoint_leaves
    img, info = engine.render(volume, tf, camera, tree, step=step, ert=ert, force_bvh=True)
    assert_images_equal(img, naive, _name("pairing", volume, camera, step, ert))
    seq = brute_force_sequence(volume, bricks, camera, step)
    img, info = engine.render(volume, tf, camera, seq, step=step, ert=ert)
    assert info.path == "sequence"
    assert_images_equal(img, naive, _name("sequence", volume, camera, step, ert))
