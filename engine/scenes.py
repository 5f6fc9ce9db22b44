"""Small synthetic scenes with fixed seeds, defined once for the tests, the stress cases, the demo
and the benchmarks: volumes (Gaussian blobs, a noisy shell, hard-edged cubes, filament clusters),
transfer functions, and the face-plane camera whose rays run inside voxel and brick face planes."""

from __future__ import annotations

import math

import numpy as np

from .camera import OrthoCamera
from .transfer_function import TransferFunction


def blobs(shape=(45, 39, 50), count=6, seed=1, dtype=np.uint8, radius=4.0, peak=230.0, centred=False):
    """Gaussian blobs (values 0..peak) on a zero background, shape (nz, ny, nx): sparse after a
    threshold transfer function. centred: the blobs are evaluated at voxel centres (i + 0.5)
    instead of at integer positions."""
    rng = np.random.default_rng(seed)
    nz, ny, nx = shape
    offset = 0.5 if centred else 0.0
    z, y, x = np.meshgrid(np.arange(nz) + offset, np.arange(ny) + offset, np.arange(nx) + offset, indexing="ij")
    out = np.zeros(shape, np.float64)
    for _ in range(count):
        c = rng.uniform(0, 1, 3) * np.array([nx, ny, nz])
        out += peak * np.exp(-((x - c[0]) ** 2 + (y - c[1]) ** 2 + (z - c[2]) ** 2) / (2 * radius**2))
    return _cast(out, dtype)


def blob_volume(shape, seed=0, count=4, radius=3.0, dtype=np.uint8, peak=230.0):
    """The stress cases' blobs: ``blobs`` at voxel centres, four of radius 3 unless told."""
    return blobs(shape, count, seed, dtype, radius, peak, centred=True)


def shell(shape=(40, 40, 40), dtype=np.uint16, seed=2):
    """A noisy spherical shell: a narrow-band transfer function makes it thin."""
    rng = np.random.default_rng(seed)
    nz, ny, nx = shape
    z, y, x = np.meshgrid(np.arange(nz), np.arange(ny), np.arange(nx), indexing="ij")
    r = np.sqrt((x - nx / 2) ** 2 + (y - ny / 2) ** 2 + (z - nz / 2) ** 2)
    out = 200.0 * np.exp(-((r - min(shape) / 3) ** 2) / 8.0) + rng.uniform(0, 10, shape)
    return _cast(out, dtype)


def noise_cubes(shape=(33, 24, 17), dtype=np.float32, seed=3):
    """Axis-aligned cubes with hard edges on brick borders and off them, plus noise."""
    rng = np.random.default_rng(seed)
    out = rng.uniform(0, 20, shape)
    out[8:16, 0:8, 3:11] = 200
    out[20:29, 9:21, 5:9] = 150
    out[0:3, 16:24, 8:17] = 250
    return _cast(out, dtype)


def clustered_standin(size: int, seed: int = 0) -> tuple[np.ndarray, TransferFunction]:
    """Stand-in sparse volume: log-density of Gaussian clusters along random filaments (uint8), and its
    transfer function."""
    rng = np.random.default_rng(seed)
    vol = np.zeros((size, size, size), np.float32)
    centres = rng.uniform(0.05, 0.95, (max(8, size // 8), 3)) * size
    radius = size / 64.0
    r = int(4 * radius) + 1
    g = np.arange(-r, r + 1, dtype=np.float32)
    kernel = np.exp(-(g[:, None, None] ** 2 + g[None, :, None] ** 2 + g[None, None, :] ** 2) / (2 * radius**2))
    for c in centres.astype(int):
        lo = np.maximum(c - r, 0)
        hi = np.minimum(c + r + 1, size)
        k = kernel[
            lo[2] - c[2] + r : hi[2] - c[2] + r,
            lo[1] - c[1] + r : hi[1] - c[1] + r,
            lo[0] - c[0] + r : hi[0] - c[0] + r,
        ]
        vol[lo[2] : hi[2], lo[1] : hi[1], lo[0] : hi[0]] += k * rng.uniform(0.5, 1.0)
    arr = np.clip(vol * 255, 0, 255).astype(np.uint8)
    tf = TransferFunction.from_points(
        [(0, 0, 0, 0, 0), (40, 0.2, 0.3, 0.9, 0.0), (120, 0.9, 0.6, 0.2, 0.3), (255, 1, 1, 1, 0.9)], (0, 255), n=256
    )
    return arr, tf


def _cast(values, dtype):
    """float64 values as dtype: float32 as they are; uint8 and uint16 (scaled by 257) clipped to range."""
    if np.dtype(dtype) == np.float32:
        return values.astype(np.float32)
    scale = 1.0 if np.dtype(dtype) == np.uint8 else 257.0
    return np.clip(values * scale, 0, np.iinfo(dtype).max).astype(dtype)


def threshold_tf(lo_value=60.0, domain=(0.0, 255.0), n=128):
    """Zero alpha below lo_value, rising colour and opacity above."""
    return TransferFunction.from_points(
        [
            (domain[0], 0, 0, 0, 0),
            (lo_value, 0.1, 0.2, 0.9, 0.0),
            (lo_value + (domain[1] - lo_value) * 0.3, 0.9, 0.6, 0.1, 0.25),
            (domain[1], 1, 1, 1, 0.9),
        ],
        domain,
        n=n,
    )


def ramp_tf(threshold=40.0, domain=(0.0, 255.0), n=256, peak=0.5):
    """Zero alpha below ``threshold``, colour and opacity rising to ``peak`` at the top."""
    lo, hi = domain
    return TransferFunction.from_points(
        [
            (lo, 0, 0, 0, 0),
            (threshold, 0.2, 0.3, 0.9, 0.0),
            (lo + 0.7 * (hi - lo), 0.9, 0.6, 0.2, 0.3 * peak / 0.5),
            (hi, 1, 1, 1, peak),
        ],
        domain,
        n=n,
    )


def band_tf(center, width, domain, n=256):
    """Non-zero alpha only in a narrow band around `center`."""
    return TransferFunction.from_points(
        [
            (domain[0], 0, 0, 0, 0),
            (center - width, 1, 0.5, 0, 0),
            (center, 1, 0.8, 0.2, 0.6),
            (center + width, 1, 0.5, 0, 0),
            (domain[1], 0, 0, 0, 0),
        ],
        domain,
        n=n,
    )


def dense_tf(domain=(0.0, 255.0)):
    """Non-zero alpha everywhere (no empty brick)."""
    return TransferFunction.from_points([(domain[0], 0.2, 0.2, 0.2, 0.02), (domain[1], 1, 1, 1, 0.3)], domain, n=64)


def face_plane_camera(dims, axis, sign, pixel=1.0, origin=(0, 0, 0), spacing=(1, 1, 1), zero_sign=1.0, margin=3):
    """Orthographic view along +-axis of a volume of `dims` (nx, ny, nz) whose pixel centres sit on
    multiples of ``pixel`` in voxel space (pixel 1: every ray inside voxel face planes, those on
    multiples of the brick size inside brick face planes, the crossings of two such planes on brick
    edges, some on the volume's faces), with ``margin`` pixels beyond the volume on each side. Zero
    components of the forward and up vectors carry the sign ``zero_sign`` (+0.0 or -0.0)."""
    z = math.copysign(0.0, zero_sign)
    forward = [z, z, z]
    forward[axis] = float(sign)
    up_axis = (axis + 1) % 3
    up = [z, z, z]
    up[up_axis] = 1.0
    r_axis = 3 - axis - up_axis
    dims = np.asarray(dims, dtype=np.float64)
    w = int(dims[r_axis] / pixel) + 2 * margin
    h = int(dims[up_axis] / pixel) + 2 * margin
    w += w % 2
    h += h % 2
    eye = np.zeros(3)
    eye[axis] = -5.0 if sign > 0 else dims[axis] + 5.0
    eye[r_axis] = np.floor(dims[r_axis] / 2) + 0.5 * pixel
    eye[up_axis] = np.floor(dims[up_axis] / 2) + 0.5 * pixel
    sp = np.asarray(spacing, dtype=np.float64)
    return OrthoCamera(np.asarray(origin) + eye * sp, forward, up, w, h, pixel * sp[r_axis])
