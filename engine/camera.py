"""Cameras: orthographic (the paper's setup) and perspective, with `fit` constructors that
frame a whole volume under a rotation about its centre."""

from __future__ import annotations

import math

import numpy as np

from .vocabulary import CAMERA_ORTHOGRAPHIC as ORTHOGRAPHIC
from .vocabulary import CAMERA_PERSPECTIVE as PERSPECTIVE
from .vocabulary import MAX_CAMERA_DIAGONALS, MAX_IMAGE_PIXELS, MAX_IMAGE_SIDE


def rotation_matrix(rotation) -> np.ndarray:
    """3x3 matrix of Euler angles (rx, ry, rz) in degrees, applied x first, then y, then z."""
    rx, ry, rz = (math.radians(float(a)) for a in rotation)
    cx, sx, cy, sy, cz, sz = math.cos(rx), math.sin(rx), math.cos(ry), math.sin(ry), math.cos(rz), math.sin(rz)
    mx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    my = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    mz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return mz @ my @ mx


def _vec3(value, name) -> np.ndarray:
    """A finite 3-vector of float64, or a ValueError naming the camera field."""
    try:
        vec = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"camera {name} must be 3 finite numbers, got {value!r}") from None
    if vec.shape != (3,) or not np.all(np.isfinite(vec)):
        raise ValueError(f"camera {name} must be 3 finite numbers, got {value!r}")
    return vec


def _direction(value, name) -> np.ndarray:
    """The unit vector along a non-zero finite 3-vector, scaled by its largest component first
    (so that 1e-300 or 1e300 components neither underflow nor overflow the norm)."""
    vec = _vec3(value, name)
    largest = float(np.max(np.abs(vec)))
    if largest == 0:
        raise ValueError(f"camera {name} must be non-zero, got {value!r}")
    vec = vec / largest
    return vec / np.linalg.norm(vec)


def _positive(value, name) -> float:
    """A positive finite number as float, or a ValueError naming the camera field."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"camera {name} must be a positive finite number, got {value!r}") from None
    if not (math.isfinite(number) and number > 0):
        raise ValueError(f"camera {name} must be a positive finite number, got {value!r}")
    return number


class _Checked:
    """A camera attribute whose every assignment passes through `check(value, name)`, so that a
    camera changed after it was made holds checked values too (ValueError naming the attribute)."""

    def __init__(self, check):
        self.check = check

    def __set_name__(self, owner, name):
        self.name, self.slot = name, "_" + name

    def __get__(self, obj, owner=None):
        return self if obj is None else getattr(obj, self.slot)

    def __set__(self, obj, value):
        setattr(obj, self.slot, self.check(value, self.name))


def _basis(forward, up):
    f = _direction(forward, "forward direction")
    u = _direction(up, "up vector")
    r = np.cross(f, u)
    if np.linalg.norm(r) < 1e-12:
        raise ValueError("camera up vector must not be parallel to the forward direction")
    r = r / np.linalg.norm(r)
    u = np.cross(r, f)
    return f, r, u


def _check_size(width, height):
    for side in (width, height):
        if isinstance(side, bool) or not isinstance(side, (int, np.integer, float, np.floating)):
            raise ValueError(f"image size must be positive integers, got {width!r}x{height!r}")
        if not (math.isfinite(side) and int(side) == side and 1 <= side <= MAX_IMAGE_SIDE):
            raise ValueError(f"image size must be integers in [1, {MAX_IMAGE_SIDE}], got {width!r}x{height!r}")
    if int(width) * int(height) > MAX_IMAGE_PIXELS:
        raise ValueError(f"image {int(width)}x{int(height)} has more than {MAX_IMAGE_PIXELS} pixels")
    return int(width), int(height)


def check_params(params: dict, volume) -> dict:
    """Validates a camera parameter record before it reaches the engine; returns it.

    Checks what the binding would otherwise trust: kind, image size (int32-safe, bounded),
    3-component finite vectors, a unit forward/right/up basis, a positive finite pixel size
    (orthographic) or tan(fovy/2) (perspective), and an eye and image extent within
    MAX_CAMERA_DIAGONALS volume diagonals of the volume centre. Raises ValueError naming the field.
    """
    if params.get("kind") not in (ORTHOGRAPHIC, PERSPECTIVE):
        raise ValueError(
            f"camera kind must be {ORTHOGRAPHIC} (ortho) or {PERSPECTIVE} (perspective), got {params.get('kind')!r}"
        )
    _check_size(params.get("width"), params.get("height"))
    vecs = {name: _vec3(params.get(name), name) for name in ("eye", "forward", "right", "up")}
    for name in ("forward", "right", "up"):
        if abs(np.linalg.norm(vecs[name]) - 1.0) > 1e-6:
            raise ValueError(f"camera {name} must be a unit vector, got {params[name]!r}")
    lo, hi = volume.world_bounds()
    diag = float(np.linalg.norm(hi - lo))
    limit = MAX_CAMERA_DIAGONALS * diag
    if np.linalg.norm(vecs["eye"] - (lo + hi) / 2) > limit:
        raise ValueError(
            f"camera eye {params['eye']!r} is more than {MAX_CAMERA_DIAGONALS:g} volume diagonals from the volume"
        )
    field, value = (
        ("pixel_size", params.get("pixel_size"))
        if params["kind"] == ORTHOGRAPHIC
        else ("tan_half_fovy", params.get("tan_half_fovy"))
    )
    value = _positive(value, field)
    if params["kind"] == ORTHOGRAPHIC and value * max(params["width"], params["height"]) > limit:
        raise ValueError(
            f"camera image extent {value * max(params['width'], params['height']):g} exceeds "
            f"{MAX_CAMERA_DIAGONALS:g} volume diagonals"
        )
    return params


def _params(camera, kind: int, pixel_size: float = 0.0, tan_half_fovy: float = 0.0) -> dict:
    """The parameter record of `camera` read by the engine (the keywords of the extension's Camera):
    its kind, image size and basis, and the scale of its kind (the other one 0)."""
    return {
        "kind": kind,
        "width": camera.width,
        "height": camera.height,
        "eye": camera.eye.tolist(),
        "forward": camera.forward.tolist(),
        "right": camera.right.tolist(),
        "up": camera.up.tolist(),
        "pixel_size": pixel_size,
        "tan_half_fovy": tan_half_fovy,
    }


def _view(volume, rotation):
    """Centre, world diagonal, and rotated forward/up of the default view (looking along -z)."""
    lo, hi = volume.world_bounds()
    centre = (lo + hi) / 2
    diag = float(np.linalg.norm(hi - lo))
    rot = rotation_matrix(rotation)
    return centre, diag, rot @ np.array([0.0, 0.0, -1.0]), rot @ np.array([0.0, 1.0, 0.0])


class OrthoCamera:
    """Parallel rays: pixel (i, j) starts at eye + right*(i+0.5-W/2)*pixel_size + up*(H/2-j-0.5)*pixel_size."""

    eye, forward, right, up = _Checked(_vec3), _Checked(_vec3), _Checked(_vec3), _Checked(_vec3)
    pixel_size = _Checked(_positive)

    def __init__(self, eye, forward, up, width, height, pixel_size):
        self.width, self.height = _check_size(width, height)
        self.pixel_size = pixel_size
        self.eye = eye
        self.forward, self.right, self.up = _basis(forward, up)

    @classmethod
    def fit(cls, volume, width, height, rotation=(0.0, 0.0, 0.0)):
        """Frames the whole volume (its diagonal fits the shorter image side) under `rotation`."""
        width, height = _check_size(width, height)
        centre, diag, forward, up = _view(volume, rotation)
        return cls(centre - forward * diag, forward, up, width, height, diag / min(width, height))

    def params(self) -> dict:
        """Parameter record read by the engine."""
        return _params(self, ORTHOGRAPHIC, pixel_size=self.pixel_size)

    def __repr__(self) -> str:
        return f"OrthoCamera({self.width}x{self.height}, eye={self.eye.tolist()}, forward={self.forward.tolist()})"


class PerspectiveCamera:
    """Pinhole camera at `eye` looking along `forward` with vertical field of view `fovy` degrees."""

    eye, forward, right, up = _Checked(_vec3), _Checked(_vec3), _Checked(_vec3), _Checked(_vec3)

    def __init__(self, eye, forward, up, width, height, fovy=40.0):
        self.width, self.height = _check_size(width, height)
        if not 0 < fovy < 180:
            raise ValueError(f"fovy must be in (0, 180) degrees, got {fovy!r}")
        self.eye = eye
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
        return _params(self, PERSPECTIVE, tan_half_fovy=math.tan(math.radians(self.fovy) / 2))

    def __repr__(self) -> str:
        return f"PerspectiveCamera({self.width}x{self.height}, eye={self.eye.tolist()}, fovy={self.fovy})"
