"""Small synthetic volumes and transfer functions for the engine tests (fixed seeds)."""
from __future__ import annotations

import numpy as np

import engine


def blobs(shape=(45, 39, 50), count=6, seed=1, dtype=np.uint8, radius=4.0):
    """Gaussian blobs on a dark background: sparse after a threshold transfer function."""
    rng = np.random.default_rng(seed)
    nz, ny, nx = shape
    z, y, x = np.meshgrid(np.arange(nz), np.arange(ny), np.arange(nx), indexing="ij")
    out = np.zeros(shape, np.float64)
    for _ in range(count):
        c = rng.uniform(0, 1, 3) * np.array([nx, ny, nz])
        r2 = (x - c[0]) ** 2 + (y - c[1]) ** 2 + (z - c[2]) ** 2
        out += 230.0 * np.exp(-r2 / (2 * radius**2))
    return _cast(out, dtype)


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


def _cast(values, dtype):
    if np.dtype(dtype) == np.float32:
        return values.astype(np.float32)
    scale = 1.0 if np.dtype(dtype) == np.uint8 else 257.0
    return np.clip(values * scale, 0, np.iinfo(dtype).max).astype(dtype)


def threshold_tf(lo_value=60.0, domain=(0.0, 255.0), n=128):
    """Zero alpha below lo_value, rising colour and opacity above."""
    return engine.TransferFunction.from_points(
        [(domain[0], 0, 0, 0, 0), (lo_value, 0.1, 0.2, 0.9, 0.0), (lo_value + (domain[1] - lo_value) * 0.3, 0.9, 0.6, 0.1, 0.25),
         (domain[1], 1, 1, 1, 0.9)], domain, n=n)


def band_tf(center, width, domain, n=256):
    """Non-zero alpha only in a narrow band around `center`."""
    return engine.TransferFunction.from_points(
        [(domain[0], 0, 0, 0, 0), (center - width, 1, 0.5, 0, 0), (center, 1, 0.8, 0.2, 0.6), (center + width, 1, 0.5, 0, 0),
         (domain[1], 0, 0, 0, 0)], domain, n=n)


def dense_tf(domain=(0.0, 255.0)):
    """Non-zero alpha everywhere (no empty brick)."""
    return engine.TransferFunction.from_points([(domain[0], 0.2, 0.2, 0.2, 0.02), (domain[1], 1, 1, 1, 0.3)], domain, n=64)
