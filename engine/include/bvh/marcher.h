// marcher.h — absorption/emission ray marching on one global sample grid per ray.
//
// Sample k sits at s_k = k*dt along the segment from its entry point e. Its position is
// formed from an anchor every kAnchorSamples samples (k_a = k - k mod kAnchorSamples):
// P_a = e + k_a*dt*d in double, split into an integer cell and a float fraction, plus
// (k - k_a)*dt*d in float; so positions stay within ~1e-6 voxel of exact for any k and any
// volume size, and depend on k alone (never on where a leaf started). The sample is then
// interpolated (trilinear), classified (table lookup) and composited front to back by the
// functions below, the only ones any path uses. Compositing keeps the transmittance T and
// Kahan-compensated colour sums, so tiny opacities still accumulate at small steps; a
// sample with alpha 0 is skipped entirely (state unchanged bit for bit). `march_box` marches the
// samples of one box (a BVH leaf, or a brick of a sequence): k in
// [max(k_next, floor(t0/dt) - 1), min(K, floor(t1/dt) + 2)), one sample wider than the
// conservative interval at each end, so samples are taken in increasing k, each at most
// once, and every sample inside the box is taken (docs/ARCHITECTURE.md, the exact-equality contract).
#pragma once

#include "brick_occupancy.h"
#include "grid.h"
#include "ray.h"
#include "transfer_function.h"

namespace bvh {

// Samples between two position anchors (a power of two).
constexpr int64_t kAnchorSamples = 32;

// Accumulated colour (with Kahan compensation) and transmittance of one ray, and the next
// sample not yet taken.
struct MarchState {
    float r, g, b;     // premultiplied colour sums
    float cr, cg, cb;  // their compensation terms
    float T;           // transmittance (1 - opacity)
    int64_t k_next;
    int64_t samples;  // samples taken (interpolated, classified, composited)
    int32_t skips;    // jumps over empty bricks inside leaves that hold some (brick_occupancy.h)
    bool done;        // early ray termination reached
};

BVH_HDI MarchState march_start() { return {0.0f, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f, 1.0f, 0, 0, 0, false}; }

// sum += x with Kahan compensation (needs contraction off, which the build sets).
BVH_HDI_SAMPLE void kahan_add(float& sum, float& comp, float x) {
    float y = x - comp;
    float t = sum + y;
    comp = (t - sum) - y;
    sum = t;
}

// Front-to-back compositing; a sample with alpha 0 leaves the state unchanged bit for bit.
BVH_HDI_SAMPLE void composite(MarchState& st, const Rgba& c) {
    if (!(c.a > 0.0f)) return;
    float w = st.T * c.a;
    kahan_add(st.r, st.cr, w * c.r);
    kahan_add(st.g, st.cg, w * c.g);
    kahan_add(st.b, st.cb, w * c.b);
    st.T = st.T - w;
}

// Final opacity of a ray.
BVH_HDI float opacity(const MarchState& st) { return 1.0f - st.T; }

// Integer cell and float fraction of the anchor position e + k_a*dt*d (double).
BVH_HDI void sample_anchor(const RaySegment& r, int64_t ka, float dt, int base[3], V3f& frac) {
    double s = static_cast<double>(ka) * static_cast<double>(dt);
    double p[3] = {r.e.x + s * r.d.x, r.e.y + s * r.d.y, r.e.z + s * r.d.z};
    float f[3];
    for (int a = 0; a < 3; ++a) {
        double fl = floor(p[a]);
        base[a] = static_cast<int>(fl);
        f[a] = static_cast<float>(p[a] - fl);
    }
    frac = {f[0], f[1], f[2]};
}

// Marches samples k in [k0, k1) (k0 >= k_next is the caller's duty); stops when the
// transmittance falls to t_stop (= 1 - ert). A sample whose cell the filter does not keep
// (brick_occupancy.h: it lies in an empty brick, so its alpha is 0) is skipped: neither
// interpolated nor counted, and the state is unchanged as compositing it would leave it; so are
// the samples after it that certainly lie in the same empty brick (one skip jumps over them).
// A sample in a non-empty brick is taken, and so are the next ones in that brick without a test.
template <class T, class Filter>
BVH_HDI void march_range(const RaySegment& r, int64_t k0, int64_t k1, const VoxelGrid<T>& grid, const TFTable& tf,
                         float dt, float t_stop, MarchState& st, const Filter& filter) {
    int base[3];
    V3f frac{0.0f, 0.0f, 0.0f};
    int64_t ka = -1;
    int64_t test_at = k0;  // the next sample whose brick is tested
    for (int64_t k = k0; k < k1; ++k) {
        int64_t a = k & ~(kAnchorSamples - 1);
        if (a != ka) {
            ka = a;
            sample_anchor(r, ka, dt, base, frac);
        }
        float ds = static_cast<float>(k - ka) * dt;
        V3f rel{frac.x + ds * r.d.x, frac.y + ds * r.d.y, frac.z + ds * r.d.z};
        TrilinearCell c = grid.cell(base, rel);
        if constexpr (Filter::kFilters) {
            if (k >= test_at) {
                if (!filter.keeps(c)) {  // alpha 0 here and for the next samples in the same empty brick
                    ++st.skips;
                    k += filter.empty_run(c, base, rel, r.d, dt, k1 - 1 - k);
                    continue;
                }
                test_at = k + 1 + filter.full_run(c, base, rel, r.d, dt, k1 - 1 - k);
            }
        }
        composite(st, tf.lookup(grid.interpolate(c)));
        ++st.samples;
        if (st.T <= t_stop) {
            st.done = true;
            st.k_next = k + 1;
            return;
        }
    }
    st.k_next = max_of(st.k_next, k1);
}

// Marches every sample k in [k0, k1).
template <class T>
BVH_HDI void march_range(const RaySegment& r, int64_t k0, int64_t k1, const VoxelGrid<T>& grid, const TFTable& tf,
                         float dt, float t_stop, MarchState& st) {
    march_range(r, k0, k1, grid, tf, dt, t_stop, st, KeepAll{});
}

// Sample index range of a box interval: [floor(t0/dt) - 1, floor(t1/dt) + 2) within [k_next, K).
BVH_HDI void box_sample_range(const RaySegment& r, float t0, float t1, float dt, int64_t k_next, int64_t& k0,
                              int64_t& k1) {
    k0 = static_cast<int64_t>(floor(static_cast<double>(t0) / dt)) - 1;
    k1 = static_cast<int64_t>(floor(static_cast<double>(t1) / dt)) + 2;
    k0 = max_of(k0, k_next);
    k1 = min_of(k1, r.K);
}

// Marches the not-yet-taken samples inside box [lo, hi] that the filter keeps; returns false
// if the ray misses the box.
template <class T, class Filter>
BVH_HDI bool march_box(const RaySegment& r, const float lo[3], const float hi[3], const VoxelGrid<T>& grid,
                       const TFTable& tf, float dt, float t_stop, MarchState& st, const Filter& filter) {
    float t0, t1;
    if (!box_interval(r, lo, hi, t0, t1)) return false;
    int64_t k0, k1;
    box_sample_range(r, t0, t1, dt, st.k_next, k0, k1);
    if (k0 < k1) march_range(r, k0, k1, grid, tf, dt, t_stop, st, filter);
    return true;
}

// Marches every not-yet-taken sample inside box [lo, hi]; returns false if the ray misses it.
template <class T>
BVH_HDI bool march_box(const RaySegment& r, const float lo[3], const float hi[3], const VoxelGrid<T>& grid,
                       const TFTable& tf, float dt, float t_stop, MarchState& st) {
    return march_box(r, lo, hi, grid, tf, dt, t_stop, st, KeepAll{});
}

}  // namespace bvh
