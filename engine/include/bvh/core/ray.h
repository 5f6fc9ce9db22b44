// ray.h — a camera ray mapped into voxel space and clipped to the volume box, and the
// conservative ray/box interval test every traverser uses.
//
// Ray setup (double): o_v = (o - origin)/spacing, d_v = normalize(d/spacing); direction
// components under 1e-20 in magnitude are flushed to exactly 0; the ray is clipped to
// [0,nx]x[0,ny]x[0,nz] (closed), t_in clamped to 0. Marching then uses a segment that
// starts at the entry point e (float), so the parameter s in [0, L) is voxel-space arc
// length from the entry and stays small even for cameras far from the volume.
//
// Box test (float): a slab test whose per-axis interval is widened by 1e-6 relative,
// far more than the rounding of (lo - e) * (1/d), so it contains the exact interval.
// For a zero direction component the ray is inside [lo, hi] on that axis iff
// lo <= e < hi, or e == hi == the volume extent: half-open, so that a ray lying exactly
// in a face plane shared by two bricks belongs to one of them only, and sibling boxes
// that touch in that plane stay ordered along the ray.
#pragma once

#include <cstddef>

#include "bvh/core/camera.h"
#include "bvh/core/host_simd.h"

namespace bvh {

// Volume placement: world = origin + voxel * spacing; dims in voxels.
struct VolumeFrame {
    double origin[3];
    double spacing[3];
    int dims[3];
};

// Ray segment inside the volume box, in voxel space.
struct RaySegment {
    V3f e;              // entry point
    V3f d;              // direction (unit, tiny components flushed to 0)
    V3f inv;            // 1/d per axis (0 where d is 0)
    V3f ext;            // volume extent (nx, ny, nz)
    float L;            // segment length; samples at s_k = k*dt < L
    int32_t zero_axes;  // bit a set where d[a] == 0 (the host's SSE box test needs none)
    int64_t K;          // number of samples
};
static_assert(sizeof(RaySegment) == 64, "RaySegment must stay 64 bytes");

// Offset of sample k along the segment: the one formula for s_k on every path.
BVH_HDI float sample_offset(int64_t k, float dt) {
    return static_cast<float>(static_cast<double>(k) * static_cast<double>(dt));
}

// Number of samples k >= 0 with sample_offset(k) < L.
BVH_HDI int64_t sample_count(float L, float dt) {
    if (!(L > 0.0f)) return 0;
    int64_t k = static_cast<int64_t>(ceil(static_cast<double>(L) / static_cast<double>(dt)));
    while (k > 0 && sample_offset(k - 1, dt) >= L) --k;
    while (sample_offset(k, dt) < L) ++k;
    return k;
}

// Voxel-space point of world point o.
BVH_HDI void voxel_origin(const V3d& o, const VolumeFrame& f, double ov[3]) {
    for (int a = 0; a < 3; ++a) ov[a] = (o[a] - f.origin[a]) / f.spacing[a];
}

// Unit voxel-space direction dv of world direction wd, tiny components flushed to 0; false when the
// ray misses for its direction alone: a zero length, or a zero component whose axis the origin ov
// lies outside (from that axis on, the components are 0).
BVH_HDI bool unit_direction(const V3d& wd, const double ov[3], const VolumeFrame& f, double dv[3]) {
    for (int a = 0; a < 3; ++a) dv[a] = wd[a] / f.spacing[a];
    double n = sqrt(dv[0] * dv[0] + dv[1] * dv[1] + dv[2] * dv[2]);
    bool hit = n > 0.0;
    for (int a = 0; a < 3; ++a) {
        dv[a] = hit ? dv[a] / n : 0.0;
        if (fabs(dv[a]) < 1e-20) dv[a] = 0.0;
        if (dv[a] == 0.0 && (ov[a] < 0.0 || ov[a] > static_cast<double>(f.dims[a]))) hit = false;
    }
    return hit;
}

// The float direction d of unit direction dv and its reciprocals (0 where d is 0).
BVH_HDI void float_direction(const double dv[3], float d[3], float inv[3]) {
    for (int a = 0; a < 3; ++a) {
        d[a] = static_cast<float>(dv[a]);
        inv[a] = d[a] != 0.0f ? 1.0f / d[a] : 0.0f;
    }
}

// The segment of the ray from ov along dv (d, inv its float form) clipped to the volume box;
// `hit` is unit_direction's answer.
BVH_HDI RaySegment clip_to_volume(const double ov[3], const double dv[3], bool hit, const float d[3],
                                  const float inv[3], const VolumeFrame& f, float dt) {
    double t_in = 0.0, t_out = INFINITY;
    for (int a = 0; a < 3; ++a) {
        if (dv[a] == 0.0) continue;
        double ext = f.dims[a];
        double t0 = (0.0 - ov[a]) / dv[a], t1 = (ext - ov[a]) / dv[a];
        if (t0 > t1) {
            double t = t0;
            t0 = t1;
            t1 = t;
        }
        t_in = t0 > t_in ? t0 : t_in;
        t_out = t1 < t_out ? t1 : t_out;
    }
    RaySegment r;
    float e[3];
    for (int a = 0; a < 3; ++a) {
        double p = ov[a] + dv[a] * (hit && t_in < t_out ? t_in : 0.0);
        e[a] = clamp_to(static_cast<float>(p), 0.0f, static_cast<float>(f.dims[a]));
    }
    r.e = {e[0], e[1], e[2]};
    r.d = {d[0], d[1], d[2]};
    r.inv = {inv[0], inv[1], inv[2]};
    r.ext = {static_cast<float>(f.dims[0]), static_cast<float>(f.dims[1]), static_cast<float>(f.dims[2])};
    r.L = (hit && t_in < t_out) ? static_cast<float>(t_out - t_in) : 0.0f;
    r.zero_axes = (d[0] == 0.0f ? 1 : 0) | (d[1] == 0.0f ? 2 : 0) | (d[2] == 0.0f ? 4 : 0);
    r.K = sample_count(r.L, dt);
    return r;
}

// Voxel-space segment of a world ray; K == 0 when it misses the volume.
BVH_HDI RaySegment ray_segment(const WorldRay& w, const VolumeFrame& f, float dt) {
    double ov[3], dv[3];
    voxel_origin(w.o, f, ov);
    bool hit = unit_direction(w.d, ov, f, dv);
    float d[3], inv[3];
    float_direction(dv, d, inv);
    return clip_to_volume(ov, dv, hit, d, inv, f, dt);
}

// The direction part of every pixel's ray setup, made once per image where it is the same for all
// pixels: an orthographic camera whose voxel-space direction has a length and no zero component
// (so unit_direction reads no origin). `shared` false: each pixel sets its ray up in full.
struct PixelDirection {
    double dv[3];
    float d[3], inv[3];
    bool shared;
};

// The pixels' shared direction of camera c in frame f, if they have one.
BVH_HDI PixelDirection pixel_direction(const CameraParams& c, const VolumeFrame& f) {
    PixelDirection p{};
    if (c.kind != kOrthographic) return p;
    const double nowhere[3] = {-1.0, -1.0, -1.0};  // outside every axis: a zero component misses
    if (!unit_direction(V3d{c.forward[0], c.forward[1], c.forward[2]}, nowhere, f, p.dv)) return p;
    float_direction(p.dv, p.d, p.inv);
    p.shared = true;
    return p;
}

// Segment of the ray through pixel `pix` (row-major, row 0 at the top); `dir` from
// pixel_direction(cam, f) (the same bits as setting the ray up in full).
BVH_HDI RaySegment pixel_segment(const CameraParams& cam, const PixelDirection& dir, const VolumeFrame& f, float dt,
                                 int64_t pix) {
    int ix = static_cast<int>(pix % cam.width), iy = static_cast<int>(pix / cam.width);
    WorldRay w = camera_ray(cam, ix, iy);
    if (!dir.shared) return ray_segment(w, f, dt);
    double ov[3];
    voxel_origin(w.o, f, ov);
    return clip_to_volume(ov, dir.dv, true, dir.d, dir.inv, f, dt);
}

// Widened interval [tn, tf] of the segment between the planes lo and hi of axis a (d[a] != 0):
// the per-axis part of box_interval, also used by the grid sweep (grid_dda.h) so that both
// compute the same times bit for bit.
BVH_HDI void slab_interval(const RaySegment& r, int a, float lo, float hi, float& tn, float& tf) {
    float e = r.e[a];
    float ta = (lo - e) * r.inv[a];
    float tb = (hi - e) * r.inv[a];
    tn = min_of(ta, tb);
    tf = max_of(ta, tb);
    tn -= fabsf(tn) * 1e-6f;
    tf += fabsf(tf) * 1e-6f;
}

// Half-open inside test of a zero direction component: lo <= e < hi, or e == hi == extent.
BVH_HDI bool inside_slab(const RaySegment& r, int a, float lo, float hi) {
    float e = r.e[a];
    return lo <= e && (e < hi || (e == hi && hi == r.ext[a]));
}

// The shared form of box_interval (CUDA, and host rays along a face or an edge): axis by axis.
BVH_HDI bool box_interval_shared(const RaySegment& r, const float lo[3], const float hi[3], float& t0, float& t1) {
    t0 = 0.0f;
    t1 = r.L;
    for (int a = 0; a < 3; ++a) {
        if (r.d[a] == 0.0f) {
            if (!inside_slab(r, a, lo[a], hi[a])) return false;
        } else {
            float tn, tf;
            slab_interval(r, a, lo[a], hi[a], tn, tf);
            t0 = max_of(t0, tn);
            t1 = min_of(t1, tf);
        }
    }
    return t0 <= t1;
}

#if BVH_HOST_SIMD
// The host's form of box_interval for a ray with no zero direction component, the box's bounds
// on SSE lanes x, y, z (lane 3 is ignored): each lane does slab_interval's operations
// (min_of(a, b) is _mm_min_ps(b, a), max_of(a, b) is _mm_max_ps(b, a)), then box_interval's
// folds run in axis order; t0, t1 and the answer are equal bit for bit
// (tests/engine/host_simd_check.cpp). The ray's e and inv are read as four lanes each (the
// field after each lands in lane 3).
BVH_HDI_SAMPLE bool box_interval_simd(const RaySegment& r, __m128 lo, __m128 hi, float& t0, float& t1) {
    static_assert(offsetof(RaySegment, d) == offsetof(RaySegment, e) + 12 &&
                      offsetof(RaySegment, ext) == offsetof(RaySegment, inv) + 12,
                  "four-lane loads of e and inv stay inside the ray");
    __m128 e = _mm_loadu_ps(&r.e.x), inv = _mm_loadu_ps(&r.inv.x);
    __m128 ta = _mm_mul_ps(_mm_sub_ps(lo, e), inv);
    __m128 tb = _mm_mul_ps(_mm_sub_ps(hi, e), inv);
    __m128 magnitude = _mm_castsi128_ps(_mm_set1_epi32(0x7fffffff)), rel = _mm_set1_ps(1e-6f);
    __m128 tn = _mm_min_ps(tb, ta), tf = _mm_max_ps(tb, ta);
    tn = _mm_sub_ps(tn, _mm_mul_ps(_mm_and_ps(tn, magnitude), rel));
    tf = _mm_add_ps(tf, _mm_mul_ps(_mm_and_ps(tf, magnitude), rel));
    float n[4], f[4];
    _mm_storeu_ps(n, tn);
    _mm_storeu_ps(f, tf);
    float a0 = max_of(max_of(max_of(0.0f, n[0]), n[1]), n[2]);
    float a1 = min_of(min_of(min_of(r.L, f[0]), f[1]), f[2]);
    t0 = a0;
    t1 = a1;
    return a0 <= a1;
}

// True if the host's box_interval_simd may test boxes for ray r (no zero direction component).
BVH_HDI_SAMPLE bool simd_box_ray(const RaySegment& r) { return r.zero_axes == 0; }
#endif

// Conservative interval [t0, t1] of the segment inside box [lo, hi]; false if none. On the
// host a ray with no zero direction component takes the SSE form (the same bits).
BVH_HDI_SAMPLE bool box_interval(const RaySegment& r, const float lo[3], const float hi[3], float& t0, float& t1) {
#if BVH_HOST_SIMD
    if (simd_box_ray(r))
        return box_interval_simd(r, _mm_setr_ps(lo[0], lo[1], lo[2], 0.0f), _mm_setr_ps(hi[0], hi[1], hi[2], 0.0f), t0,
                                 t1);
#endif
    return box_interval_shared(r, lo, hi, t0, t1);
}

}  // namespace bvh
