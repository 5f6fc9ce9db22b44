"""Cameras: orthographic (the paper's setup) and perspective, with `fit` constructors that
frame a whole volume under a rotation about its centre."""
from __future__ import annotations

import math

import numpy as np

ORTHOGRAPHIC, PERSPECTIVE = 0, 1


def rotation_matrix(rotation) -> np.ndarray:
    """3x3 matrix of Euler angles (rx, ry, rz) in degrees, applied x first, then y, then z."""
    rx, ry, rz = (math.radians(float(a)) for a in rotation)
    cx, sx, cy, sy, cz, sz = math.cos(rx), math.sin(rx), math.cos(ry), math.sin(ry), math.cos(rz), math.sin(rz)
    mx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    my = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    mz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return mz @ my @ mx


def _basis(forward, up):
    f = np.asarray(forward, dtype=np.float64)
    if not np.all(np.isfinite(f)) or np.linalg.norm(f) == 0:
        raise ValueError(f"camera forward direction must be finite and non-zero, got {forward!r}")
    f = f / np.linalg.norm(f)
    u = np.asarray(up, dtype=np.float64)
    r = np.cross(f, u)
    if np.linalg.norm(r) < 1e-12:
        raise ValueError("camera up vector must not be parallel to the forward direction")
    r = r / np.linalg.norm(r)
    u = np.cross(r, f)
    return f, r, u


def _check_size(width, height):
    if int(width) != width or int(height) != height or width < 1 or height < 1:
        raise ValueError(f"image size must be positive integers, got {width}x{height}")
    return int(width), int(height)


def _view(volume, rotation):
    """Centre, world diagonal, and rotated forward/up of the default view (looking along -z)."""
    lo, hi = volume.world_bounds()
    centre = (lo + hi) / 2
    diag = float(np.linalg.norm(hi - lo))
    rot = rotation_matrix(rotation)
    return centre, diag, rot @ np.array([0.0, 0.0, -1.0]), rot @ np.array([0.0, 1.0, 0.0])


class OrthoCamera:
    """Parallel rays: pixel (i, j) starts at eye + right*(i+0.5-W/2)*pixel_size + up*(H/2-j-0.5)*pixel_size."""

    def __init__(self, eye, forward, up, width, height, pixel_size):
        self.width, self.height = _check_size(width, height)
        if not (pixel_size > 0 and math.isfinite(pixel_size)):
            raise ValueError(f"pixel_size must be positive and finite, got {pixel_size!r}")
        self.eye = np.asarray(eye, dtype=np.float64)
        self.forward, self.right, self.up = _basis(forward, up)
        self.pixel_size = float(pixel_size)

    @classmethod
    def fit(cls, volume, width, height, rotation=(0.0, 0.0, 0.0)):
        """Frames the whole volume (its diagonal fits the shorter image side) under `rotation`."""
        width, height = _check_size(width, height)
        centre, diag, forward, up = _view(volume, rotation)
        return cls(centre - forward * diag, forward, up, width, height, diag / min(width, height))

    def params(self) -> dict:
        """Parameter record read by the engine."""
        return {"kind": ORTHOGRAPHIC, "width": self.width, "height": self.height, "eye": self.eye.tolist(),
                "forward": self.forward.tolist(), "right": self.right.tolist(), "up": self.up.tolist(),
                "pixel_size": self.pixel_size, "tan_half_fovy": 0.0}

    def __repr__(self) -> str:
        return f"OrthoCamera({self.width}x{self.height}, eye={self.eye.tolist()}, forward={self.forward.tolist()})"


class PerspectiveCamera:
    """Pinhole camera at `eye` looking along `forward` with vertical field of view `fovy` degrees."""

    def __init__(self, eye, forward, up, width, height, fovy=40.0):
        self.width, self.height = _check_size(width, height)
        if not 0 < fovy < 180:
            raise ValueError(f"fovy must be in (0, 180) degrees, got {fovy!r}")
        self.eye = np.asarray(eye, dtype=np.float64)
        self.forward, self.right, self.up = _basis(forward, up)
        self.fovy = float(fovy)

    @classmethod
    def fit(cls, volume, width, height, rotation=(0.0, 0.0, 0.0), fovy=40.0):
        """Places the eye so that the volume's bounding sphere fits the view under `rotation`."""
        width, height = _check_size(width, height)
        centre, diag, forward, up = _view(volume, rotation)
        half = math.radians(fovy) / 2
        half_min = min(half, math.atan(math.tan(half) * width / height))
        dist = (diag / 2) / math.sin(half_min)
        return cls(centre - forward * dist, forward, up, width, height, fovy)

    def params(self) -> dict:
        """Parameter record read by the engine."""
        return {"kind": PERSPECTIVE, "width": self.width, "height": self.height, "eye": self.eye.tolist(),
                "forward": self.forward.tolist(), "right": self.right.tolist(), "up": self.up.tolist(),
                "pixel_size": 0.0, "tan_half_fovy": math.tan(math.radians(self.fovy) / 2)}

    def __repr__(self) -> str:
        return f"PerspectiveCamera({self.width}x{self.height}, eye={self.eye.tolist()}, fovy={self.fovy})"
