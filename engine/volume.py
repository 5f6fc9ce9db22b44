"""Volume: a voxel array on one backend, its brick grid and per-brick value ranges."""

from __future__ import annotations

import math
import threading

import numpy as np

from . import _backend
from .scene_key import SceneKey, new_volume_token
from .transfer_function import TransferFunction
from .tree import BrickSet
from .vocabulary import (
    BRICK_SIZES,
    CLASSIFY_MODES,
    CLASSIFY_PATHS,
    DEFAULT_MODE,
    MAX_ABS_ORIGIN,
    MAX_VOLUME_SIDE,
    MIN_SPACING_PER_ORIGIN,
    SPACING_RANGE,
    VOXEL_TYPES,
)

_NUMPY_TYPES = {"u8": np.uint8, "u16": np.uint16, "f32": np.float32}  # numpy's type of each engine voxel type
VOXEL_DTYPES = {np.dtype(_NUMPY_TYPES[name]): code for name, code in VOXEL_TYPES.items()}


def _vector3(value, name, positive):
    try:
        vec = tuple(float(v) for v in value)
    except TypeError:
        vec = (float(value),) * 3
    if len(vec) != 3:
        raise ValueError(f"{name} must have 3 components (x, y, z), got {value!r}")
    if not all(math.isfinite(v) for v in vec):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if positive and not all(SPACING_RANGE[0] <= v <= SPACING_RANGE[1] for v in vec):
        raise ValueError(f"{name} must be positive, in [{SPACING_RANGE[0]:g}, {SPACING_RANGE[1]:g}], got {value!r}")
    if not all(abs(v) <= MAX_ABS_ORIGIN for v in vec):
        raise ValueError(f"{name} components must lie within +-{MAX_ABS_ORIGIN:g}, got {value!r}")
    return vec


def _check_precision(spacing, origin):
    """Refuses a spacing so small beside the origin that world positions lose the voxel grid."""
    for axis, s, o in zip("xyz", spacing, origin):
        if s < abs(o) * MIN_SPACING_PER_ORIGIN:
            raise ValueError(
                f"spacing {s:g} along {axis} is below |origin| {abs(o):g} x 2^-32: world positions there "
                "cannot resolve a voxel; move the origin nearer 0 or use a larger spacing"
            )


def check_mode(mode: str) -> int:
    """Code of a classification mode, with a clear error for unknown names."""
    if mode not in CLASSIFY_MODES:
        raise ValueError(f"unknown classification mode {mode!r}: expected one of {tuple(CLASSIFY_MODES)}")
    return CLASSIFY_MODES[mode]


def check_tf(tf) -> TransferFunction:
    """The argument if it is a TransferFunction, else a TypeError."""
    if not isinstance(tf, TransferFunction):
        raise TypeError(f"expected an engine.TransferFunction, got {type(tf).__name__}")
    return tf


class Volume:
    """A uniform-grid volume resident on a backend.

    `array` has shape (nz, ny, nx) (x fastest) and dtype uint8, uint16 or float32. World
    position of voxel-space point p is origin + p * spacing; voxel (i, j, k) is centred at
    (i+0.5, j+0.5, k+0.5). NaN/Inf voxels raise unless `nonfinite` gives a replacement value.
    """

    def __init__(
        self, array, spacing=(1.0, 1.0, 1.0), origin=(0.0, 0.0, 0.0), brick_size=8, backend="cpu", nonfinite="error"
    ):
        arr = np.asarray(array)
        if arr.ndim != 3:
            raise ValueError(f"volume array must be 3-D (nz, ny, nx), got {arr.ndim}-D shape {arr.shape}")
        if min(arr.shape) == 0:
            raise ValueError(f"volume array has a zero-size axis: shape {arr.shape}")
        if max(arr.shape) > MAX_VOLUME_SIDE:
            raise ValueError(f"volume axis too large: shape {arr.shape}, at most {MAX_VOLUME_SIDE} voxels per axis")
        if not arr.dtype.isnative and arr.dtype.newbyteorder("=") in VOXEL_DTYPES:
            arr = arr.astype(arr.dtype.newbyteorder("="))
        if arr.dtype not in VOXEL_DTYPES:
            raise ValueError(
                f"unsupported voxel dtype {arr.dtype}: expected uint8, uint16 or float32 "
                "(datasets_gen.loaders converts other types)"
            )
        if arr.dtype == np.float32:
            arr = self._replace_nonfinite(arr, nonfinite)
        if isinstance(brick_size, bool) or int(brick_size) != brick_size or int(brick_size) not in BRICK_SIZES:
            raise ValueError(f"brick_size must be a power of two in {BRICK_SIZES}, got {brick_size!r}")
        self.spacing = _vector3(spacing, "spacing", positive=True)
        self.origin = _vector3(origin, "origin", positive=False)
        _check_precision(self.spacing, self.origin)
        self.brick_size = int(brick_size)
        self.backend = backend
        self.dtype = arr.dtype
        self.shape = arr.shape
        self.dims = (arr.shape[2], arr.shape[1], arr.shape[0])
        module = _backend.core(backend)
        self._core = module.VolumeCore(
            np.ascontiguousarray(arr), VOXEL_DTYPES[arr.dtype], self.brick_size, self.origin, self.spacing
        )
        self.brick_dims = tuple(self._core.brick_dims)
        self.brick_count = int(self._core.brick_count)
        self.upload_ms = float(self._core.upload_ms)
        self.ranges_ms = float(self._core.ranges_ms)
        self.token = new_volume_token()
        self.lock = threading.RLock()  # serialises engine calls: the core's scratch and rebuild cache are shared

    @staticmethod
    def _replace_nonfinite(arr, nonfinite):
        bad = ~np.isfinite(arr)
        count = int(np.count_nonzero(bad))
        if count == 0:
            return arr
        if isinstance(nonfinite, str):
            if nonfinite != "error":
                raise ValueError(f"nonfinite must be 'error' or a replacement number, got {nonfinite!r}")
            k, j, i = (int(v[0]) for v in np.nonzero(bad))
            raise ValueError(
                f"volume has {count} NaN/Inf voxels (first at x={i}, y={j}, z={k}); "
                "pass nonfinite=<value> to replace them"
            )
        value = float(nonfinite)
        if not math.isfinite(value):
            raise ValueError(f"nonfinite replacement must be finite, got {nonfinite!r}")
        return np.where(bad, np.float32(value), arr)

    def world_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """World-space corners (lo, hi) of the volume box."""
        lo = np.array(self.origin)
        return lo, lo + np.array(self.dims, dtype=np.float64) * np.array(self.spacing)

    def brick_value_ranges(self) -> np.ndarray:
        """(bnz, bny, bnx, 2) float32 min/max over each brick plus a one-voxel apron."""
        return self._core.brick_ranges()

    def classify(self, tf, mode: str = DEFAULT_MODE, per_brick: bool = False, path: str | None = None):
        """Non-empty bricks under `tf` by classification `mode` ('paper', 'vote' or 'range').

        path: which implementation classifies vote/paper (for tests that compare them):
        'fastest' (default), 'per_brick' (the reference functors), 'runs' (the uint8 run
        functions) or 'slabs' (the cpu backend's slab streams); a path that does not apply
        falls back to 'per_brick'. per_brick=True is path='per_brick'.
        """
        code = check_mode(mode)
        check_tf(tf)
        if path is None:
            path = "per_brick" if per_brick else "fastest"
        if path not in CLASSIFY_PATHS:
            raise ValueError(f"classify path must be one of {CLASSIFY_PATHS}, got {path!r}")
        with self.lock:
            ids, ms = self._core.classify(tf.table, tf.domain[0], tf.domain[1], code, CLASSIFY_PATHS.index(path))
        return BrickSet(
            ids,
            self.brick_dims,
            self.brick_size,
            self.dims,
            classify_ms=ms,
            mode=mode,
            scene=SceneKey.of(self, tf, mode),
        )

    def clear_cache(self) -> None:
        """Drop the trees kept for rebuilds with an unchanged classification, and the brick occupancy and
        cell map kept for renders with the last transfer function and step."""
        with self.lock:
            self._core.clear_cache()

    def __repr__(self) -> str:
        return (
            f"Volume(dims={self.dims}, dtype={self.dtype}, spacing={self.spacing}, brick_size={self.brick_size}, "
            f"backend={self.backend!r})"
        )
