"""Float64 reference renderer for absorption/emission direct volume rendering.

Method: the emission-absorption model of Max ("Optical models for direct volume rendering",
IEEE TVCG 1995), evaluated by front-to-back compositing of short segments in float64 numpy,
vectorised over rays and samples and written independently of the engine's float32 marchers.
It shares only the camera model with the engine: ray origins and directions come from the
camera's ``params()`` record (the pixel-centre formula of engine/include/bvh/core/camera.h); the
world -> voxel mapping, the clipping, the sampling, the interpolation and the compositing are
all done here in float64.

Model (docs/ARCHITECTURE.md, the exact-equality contract, in exact arithmetic):

- voxel space: voxel (i, j, k) has its centre at (i+0.5, j+0.5, k+0.5); a world point w maps to
  (w - origin) / spacing; the ray direction is normalised in voxel space, so a step is in voxels;
- the ray is clipped to the closed box [0, nx] x [0, ny] x [0, nz]; t_in is clamped to 0 (a camera
  inside the volume starts at its eye); a zero direction component keeps the ray only if its
  origin lies in [0, n] on that axis;
- values: trilinear interpolation with clamp-to-edge; transfer function: linear interpolation
  between table entries at lo + j*(hi-lo)/(N-1), position clamped to [0, N-1];
- opacity: a table alpha a_j is the opacity of one voxel of distance, i.e. the extinction
  tau_j = -ln(1 - a_j) per voxel; the reference's extinction at a value is the linear
  interpolation of the tau_j (the limit of the engine's scheme, which interpolates the entries
  corrected for its step, a_j' = 1 - (1-a_j)^dt, as dt goes to 0), and a segment of length h
  has opacity 1 - exp(-h * tau);
- compositing: T = prod(1 - a'_k), C = sum_k T_before_k * a'_k * rgb_k, A = 1 - T (the closed
  form of the engine's w = (1-A)*a'; C += w*rgb; A += w); no early termination.

Sample rules:

- ``"midpoint"`` (the reference): the segment [0, L] is cut into pieces of length ``step`` (the
  last one shorter), each sampled at its midpoint and weighted by its own length: second-order
  accurate in ``step``; default ``REFERENCE_STEP`` = 1/64 voxel;
- ``"engine"``: the engine's own sample grid, s_k = k*step for k = 0, 1, ... while s_k < L, every
  sample weighted by ``step``, with the engine's opacity scheme (entries corrected for the step,
  then interpolated), in float64: the same discrete sum as the engine, so the difference to an
  engine image is the engine's float32 rounding alone.
"""

from __future__ import annotations

import math

import numpy as np

REFERENCE_STEP = 1.0 / 64.0
SAMPLE_RULES = ("midpoint", "engine")
DEFAULT_BLOCK = 1 << 18  # (ray, sample) pairs evaluated at once: bounds memory to ~100 MB


def camera_rays(camera, pixels=None) -> tuple[np.ndarray, np.ndarray]:
    """World-space ray origins and directions (n, 3) float64 of an engine camera's pixels.

    ``pixels``: flat pixel indices (row-major, row 0 at the top); all pixels if None.
    """
    p = camera.params()
    width, height = int(p["width"]), int(p["height"])
    idx = np.arange(width * height, dtype=np.int64) if pixels is None else np.asarray(pixels, dtype=np.int64).ravel()
    if idx.size and (idx.min() < 0 or idx.max() >= width * height):
        raise ValueError(f"pixel indices must lie in [0, {width * height})")
    u = (idx % width + 0.5) - 0.5 * width
    v = 0.5 * height - (idx // width + 0.5)
    eye, fw = np.array(p["eye"], dtype=np.float64), np.array(p["forward"], dtype=np.float64)
    rt, up = np.array(p["right"], dtype=np.float64), np.array(p["up"], dtype=np.float64)
    if p["kind"] == 0:
        ps = float(p["pixel_size"])
        origins = eye + rt * (u * ps)[:, None] + up * (v * ps)[:, None]
        dirs = np.broadcast_to(fw, origins.shape).copy()
    else:
        s = 2.0 * float(p["tan_half_fovy"]) / height
        dirs = fw + rt * (u * s)[:, None] + up * (v * s)[:, None]
        dirs /= _norm(dirs)
        origins = np.broadcast_to(eye, dirs.shape).copy()
    return origins, dirs


def _norm(v):
    """Euclidean norms (n, 1), summed x + y + z in that order (as camera.h and ray.h do)."""
    return np.sqrt(v[:, 0] * v[:, 0] + v[:, 1] * v[:, 1] + v[:, 2] * v[:, 2])[:, None]


def voxel_segments(origins, dirs, dims, spacing, origin) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Voxel-space entry points (n, 3), unit directions (n, 3) and lengths (n,) inside the box.

    ``dims`` is (nx, ny, nz); a ray that misses has length 0.
    """
    spacing = np.asarray(spacing, dtype=np.float64)
    ov = (np.asarray(origins, dtype=np.float64) - np.asarray(origin, dtype=np.float64)) / spacing
    dv = np.asarray(dirs, dtype=np.float64) / spacing
    norm = _norm(dv)
    dv = np.divide(dv, norm, out=np.zeros_like(dv), where=norm > 0)
    ext = np.asarray(dims, dtype=np.float64)
    zero = dv == 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        t0 = (0.0 - ov) / dv
        t1 = (ext - ov) / dv
    near = np.where(zero, -np.inf, np.minimum(t0, t1))
    far = np.where(zero, np.inf, np.maximum(t0, t1))
    inside_flat = np.all(~zero | ((ov >= 0.0) & (ov <= ext)), axis=1) & (norm[:, 0] > 0)
    t_in = np.maximum(near.max(axis=1), 0.0)
    t_out = far.min(axis=1)
    hit = inside_flat & (t_in < t_out)
    length = np.where(hit, t_out - t_in, 0.0)
    entry = ov + dv * np.where(hit, t_in, 0.0)[:, None]
    entry = np.clip(entry, 0.0, ext)
    return entry, dv, length


def _trilinear(flat, shape, p):
    """Trilinear interpolation (clamp to edge) of the (nz, ny, nx) array at voxel positions p (m, 3)."""
    nz, ny, nx = shape
    u = p - 0.5
    f0 = np.floor(u)
    frac = u - f0
    i0 = f0.astype(np.int64)
    n = np.array([nx, ny, nz], dtype=np.int64)
    lo = np.clip(i0, 0, n - 1)
    hi = np.clip(i0 + 1, 0, n - 1)
    fx, fy, fz = frac[:, 0], frac[:, 1], frac[:, 2]
    out = np.zeros(p.shape[0])
    for cz, wz in ((lo[:, 2], 1.0 - fz), (hi[:, 2], fz)):
        for cy, wy in ((lo[:, 1], 1.0 - fy), (hi[:, 1], fy)):
            row = (cz * ny + cy) * nx
            wzy = wz * wy
            out += wzy * ((1.0 - fx) * flat[row + lo[:, 0]] + fx * flat[row + hi[:, 0]])
    return out


class _Table:
    """Float64 transfer-function lookup: interpolated colour and opacity for a segment length."""

    def __init__(self, tf):
        table = np.asarray(tf.table, dtype=np.float64)
        self.n = table.shape[0]
        self.lo, self.hi = (float(v) for v in tf.domain)
        self.rgb = table[:, :3]
        with np.errstate(divide="ignore"):
            self.tau = -np.log1p(-table[:, 3])  # extinction per voxel: inf where a == 1

    def lookup(self, values, h, corrected_entries):
        """(rgb (m, 3), alpha (m,)) at values for segment lengths h (m,); ``corrected_entries``:
        interpolate the step-corrected entries (the engine's scheme), else the extinction."""
        x = np.clip((values - self.lo) * ((self.n - 1) / (self.hi - self.lo)), 0.0, self.n - 1)
        i = np.minimum(x.astype(np.int64), self.n - 2)
        f = x - i
        rgb = self.rgb[i] + f[:, None] * (self.rgb[i + 1] - self.rgb[i])
        t0, t1 = self.tau[i], self.tau[i + 1]
        if corrected_entries:
            a0 = -np.expm1(-h * t0)
            a1 = -np.expm1(-h * t1)
            return rgb, a0 + f * (a1 - a0)
        with np.errstate(invalid="ignore"):
            tau = np.where(f < 1, (1 - f) * t0, 0.0) + np.where(f > 0, f * t1, 0.0)
        return rgb, -np.expm1(-h * tau)


def _sample_plan(length, step, rule):
    """Per ray: sample count, and for the midpoint rule the length of the last segment."""
    if rule == "midpoint":
        count = np.where(length > 0, np.ceil(length / step), 0).astype(np.int64)
        last = length - (count - 1) * step
        return count, last
    count = np.where(length > 0, np.ceil(length / step), 0).astype(np.int64)
    count -= (count > 0) & ((count - 1) * step >= length)
    count += (count * step < length) & (length > 0)
    return count, np.full_like(length, step)


def render_reference(
    array,
    tf,
    camera,
    spacing=(1.0, 1.0, 1.0),
    origin=(0.0, 0.0, 0.0),
    step=REFERENCE_STEP,
    rule="midpoint",
    pixels=None,
    max_block=DEFAULT_BLOCK,
    length_scale=1.0,
) -> np.ndarray:
    """Float64 RGBA image (H, W, 4) of ``array`` (nz, ny, nx) through ``tf`` from an engine ``camera``.

    ``tf`` is anything with ``table`` (N, 4) and ``domain`` (an engine.TransferFunction);
    ``rule`` is ``"midpoint"`` (the reference) or ``"engine"`` (the engine's sample grid in
    float64); with ``pixels`` (flat indices) only those rays are rendered and (n, 4) returned.
    ``length_scale`` multiplies every ray's length: 1 -+ a few float32 ulps brackets the
    engine's rounding of the length to float32, which can add or drop a sample lying within
    rounding of the exit point. Memory stays under about ``max_block`` * 400 bytes.
    """
    arr = np.asarray(array)
    if arr.ndim != 3 or min(arr.shape) == 0:
        raise ValueError(f"volume array must be 3-D and non-empty, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError("volume has NaN/Inf voxels")
    if rule not in SAMPLE_RULES:
        raise ValueError(f"rule must be one of {SAMPLE_RULES}, got {rule!r}")
    step = float(step)
    if not (math.isfinite(step) and step > 0):
        raise ValueError(f"step must be positive and finite, got {step!r}")
    flat = np.ascontiguousarray(arr).ravel()
    dims = (arr.shape[2], arr.shape[1], arr.shape[0])
    table = _Table(tf)
    origins, dirs = camera_rays(camera, pixels)
    entry, dv, length = voxel_segments(origins, dirs, dims, spacing, origin)
    length = length * float(length_scale)
    count, last = _sample_plan(length, step, rule)
    out = np.zeros((origins.shape[0], 4))
    order = np.argsort(-count, kind="stable")
    order = order[count[order] > 0]
    start = 0
    while start < order.size:
        longest = int(count[order[start]])
        block = max(1, min(longest, max_block))
        rays = max(1, max_block // block)
        group = order[start : start + rays]
        start += rays
        out[group] = _march_group(
            flat, arr.shape, table, entry[group], dv[group], count[group], last[group], step, rule, block
        )
    p = camera.params()
    return out if pixels is not None else out.reshape(int(p["height"]), int(p["width"]), 4)


def _march_group(flat, shape, table, entry, dv, count, last, step, rule, block):
    """Composited RGBA (g, 4) of a group of rays, marched in blocks of ``block`` samples."""
    g = entry.shape[0]
    colour = np.zeros((g, 3))
    trans = np.ones(g)
    longest = int(count.max())
    for k0 in range(0, longest, block):
        active = np.nonzero(count > k0)[0]
        k = np.arange(k0, min(k0 + block, longest), dtype=np.float64)
        valid = k[None, :] < count[active, None]
        if rule == "midpoint":
            h = np.where(k[None, :] == (count[active, None] - 1), last[active, None], step)
            s = k[None, :] * step + 0.5 * h
        else:
            h = np.full(valid.shape, step)
            s = np.broadcast_to(k[None, :] * step, valid.shape)
        pos = entry[active, None, :] + s[..., None] * dv[active, None, :]
        rgb, alpha = table.lookup(_trilinear(flat, shape, pos.reshape(-1, 3)), h.ravel(), rule == "engine")
        alpha = np.where(valid, alpha.reshape(valid.shape), 0.0)
        one_minus = 1.0 - alpha
        before = np.cumprod(np.concatenate([trans[active, None], one_minus[:, :-1]], axis=1), axis=1)
        weight = before * alpha
        colour[active] += np.einsum("rk,rkc->rc", weight, rgb.reshape(valid.shape + (3,)))
        trans[active] = before[:, -1] * one_minus[:, -1]
    return np.concatenate([colour, (1.0 - trans)[:, None]], axis=1)
