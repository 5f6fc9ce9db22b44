"""Synthetic aneurism-like angiography volume: a bright branching vessel tree with saccular
aneurysms over a dark, noisy background, like a contrast-enhanced rotational angiogram.

Method: the tree geometry comes from vessel_tree.py (random branching with Murray's law);
each tube segment and aneurysm is rasterised as a signed distance with a one-voxel
partial-volume edge (occupancy = clamp(0.5 - d, 0, 1)), the union is taken as the
maximum occupancy, and intensities are occupancy-weighted between background and contrast
levels, plus a smooth low-frequency background (trilinear upsampling of a coarse random
grid) and Gaussian acquisition noise. Deterministic from the seed.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from datasets_gen.vessel_tree import VesselTree, grow_tree
from datasets_gen.volume import VolumeData, check_request

GENERATOR_VERSION = 1
DEFAULT_SIZE = 256
BACKGROUND_LEVEL = 22.0
BACKGROUND_VARIATION = 8.0
NOISE_SIGMA = 5.0
VESSEL_LEVEL = 205.0
ANEURYSM_LEVEL = 225.0
DTYPES = ("uint8", "float32")
MIN_SIZE = 32


def _box(lower: np.ndarray, upper: np.ndarray, size: int) -> tuple[slice, slice, slice] | None:
    """Voxel index slices (z, y, x) covering the world box [lower, upper] (x, y, z), or None if outside."""
    lo = np.maximum(np.floor(lower).astype(int), 0)
    hi = np.minimum(np.ceil(upper).astype(int) + 1, size)
    if np.any(hi <= lo):
        return None
    return slice(lo[2], hi[2]), slice(lo[1], hi[1]), slice(lo[0], hi[0])


def _centres(box: tuple[slice, slice, slice]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Voxel-centre coordinates (x, y, z) of a box, broadcastable to its (z, y, x) shape."""
    zs, ys, xs = box
    z = np.arange(zs.start, zs.stop, dtype=np.float32)[:, None, None] + 0.5
    y = np.arange(ys.start, ys.stop, dtype=np.float32)[None, :, None] + 0.5
    x = np.arange(xs.start, xs.stop, dtype=np.float32)[None, None, :] + 0.5
    return x, y, z


def _rasterise_tube(occupancy: np.ndarray, p0, p1, r0: float, r1: float) -> None:
    """Max-combine the partial-volume occupancy of a tapered tube into occupancy (z, y, x)."""
    size = occupancy.shape[0]
    a = np.asarray(p0, dtype=np.float32)
    b = np.asarray(p1, dtype=np.float32)
    reach = max(r0, r1) + 1.5
    box = _box(np.minimum(a, b) - reach, np.maximum(a, b) + reach, size)
    if box is None:
        return
    x, y, z = _centres(box)
    axis = b - a
    length2 = float(axis @ axis) or 1e-12
    t = ((x - a[0]) * axis[0] + (y - a[1]) * axis[1] + (z - a[2]) * axis[2]) / length2
    t = np.clip(t, 0.0, 1.0)
    dx = x - (a[0] + t * axis[0])
    dy = y - (a[1] + t * axis[1])
    dz = z - (a[2] + t * axis[2])
    distance = np.sqrt(dx * dx + dy * dy + dz * dz) - (r0 + (r1 - r0) * t)
    np.maximum(occupancy[box], np.clip(0.5 - distance, 0.0, 1.0), out=occupancy[box])


def _rasterise_sphere(occupancy: np.ndarray, centre, radius: float) -> None:
    """Max-combine the partial-volume occupancy of a sphere into occupancy (z, y, x)."""
    c = np.asarray(centre, dtype=np.float32)
    box = _box(c - radius - 1.5, c + radius + 1.5, occupancy.shape[0])
    if box is None:
        return
    x, y, z = _centres(box)
    distance = np.sqrt((x - c[0]) ** 2 + (y - c[1]) ** 2 + (z - c[2]) ** 2) - radius
    np.maximum(occupancy[box], np.clip(0.5 - distance, 0.0, 1.0), out=occupancy[box])


def _smooth_background(size: int, rng: np.random.Generator) -> np.ndarray:
    """Low-frequency background variation (size^3 float32, zero mean, unit-ish amplitude) by trilinear upsampling."""
    coarse_n = 9
    coarse = rng.standard_normal((coarse_n, coarse_n, coarse_n)).astype(np.float32)
    position = (np.arange(size, dtype=np.float32) + 0.5) * ((coarse_n - 1) / size)
    i0 = np.minimum(position.astype(int), coarse_n - 2)
    f = (position - i0).astype(np.float32)
    along_x = coarse[:, :, i0] * (1 - f) + coarse[:, :, i0 + 1] * f
    along_y = along_x[:, i0, :] * (1 - f)[:, None] + along_x[:, i0 + 1, :] * f[:, None]
    return along_y[i0] * (1 - f)[:, None, None] + along_y[i0 + 1] * f[:, None, None]


def rasterise(tree: VesselTree, size: int) -> tuple[np.ndarray, np.ndarray]:
    """Occupancy volumes (z, y, x) float32 of the vessel tree and of its aneurysms."""
    vessels = np.zeros((size, size, size), dtype=np.float32)
    for segment in tree.segments:
        _rasterise_tube(vessels, segment.p0, segment.p1, segment.r0, segment.r1)
    sacs = np.zeros_like(vessels)
    for aneurysm in tree.aneurysms:
        _rasterise_tube(sacs, aneurysm.neck_point, aneurysm.centre, aneurysm.neck_radius, aneurysm.neck_radius)
        _rasterise_sphere(sacs, aneurysm.centre, aneurysm.radius)
    return vessels, sacs


def generate(
    size: int = DEFAULT_SIZE,
    seed: int = 0,
    dtype: str = "uint8",
    out: np.ndarray | None = None,
    progress: Callable[[float], None] | None = None,
) -> VolumeData:
    """Generate the aneurism-like volume (size^3, default 256^3 uint8), deterministic from seed.

    float32 output holds the same intensities before rounding (range 0..255).
    out: optional preallocated C-contiguous (size, size, size) array of that dtype;
    progress(fraction) reports 0..1.
    """
    size, dtype = check_request("aneurism", size, dtype, out, MIN_SIZE, DTYPES)
    rng = np.random.default_rng(seed)
    tree = grow_tree(size, rng)
    if progress is not None:
        progress(0.1)
    vessels, sacs = rasterise(tree, size)
    if progress is not None:
        progress(0.6)
    noise_rng = np.random.default_rng([seed, 1])
    intensity = BACKGROUND_LEVEL + BACKGROUND_VARIATION * _smooth_background(size, noise_rng)
    intensity += (VESSEL_LEVEL - intensity) * vessels
    intensity += (ANEURYSM_LEVEL - intensity) * sacs
    del vessels, sacs
    intensity += noise_rng.standard_normal(intensity.shape, dtype=np.float32) * NOISE_SIGMA
    np.clip(intensity, 0.0, 255.0, out=intensity)
    if out is None:
        out = np.empty((size,) * 3, dtype=dtype)
    if dtype == "uint8":
        np.rint(intensity, out=intensity)
        out[...] = intensity
    else:
        out[...] = intensity
    if progress is not None:
        progress(1.0)
    meta = {
        "generator": "aneurism",
        "generator_version": GENERATOR_VERSION,
        "seed": int(seed),
        "bifurcations": len(tree.bifurcations),
        "segments": len(tree.segments),
        "aneurysms": len(tree.aneurysms),
        "vessel_radius_range": [min(s.r1 for s in tree.segments), max(s.r0 for s in tree.segments)],
    }
    return VolumeData(out, (1.0, 1.0, 1.0), (0.0, 0.0, 0.0), "aneurism", meta)
