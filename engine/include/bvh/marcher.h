// marcher.h — absorption/emission ray marching on one global sample grid per ray.
//
// Sample k sits at s_k = sample_offset(k, dt) along the segment from its entry point; it
// is sampled (trilinear), classified (transfer-function lookup) and composited front to
// back by the functions below, the only ones any path uses. `march_box` marches the
// samples of one box (a BVH leaf, or a brick of a sequence): k in
// [max(k_next, floor(t0/dt) - 1), min(K, floor(t1/dt) + 2)), one sample wider than the
// conservative interval at each end, so samples are taken in increasing k, each at most
// once, and every sample inside the box is taken (DESIGN.md, the exact-equality contract).
#pragma once

#include "grid.h"
#include "ray.h"
#include "transfer_function.h"

namespace bvh {

// Accumulated colour and opacity of one ray, and the next sample not yet taken.
struct MarchState {
    float r, g, b, a;
    int64_t k_next;
    int64_t samples;
    bool done;  // early ray termination reached
};

BVH_HDI MarchState march_start() { return {0.0f, 0.0f, 0.0f, 0.0f, 0, 0, false}; }

// Front-to-back compositing; a sample with alpha 0 leaves the state unchanged bit for bit.
BVH_HDI void composite(MarchState& st, const Rgba& c) {
    float w = (1.0f - st.a) * c.a;
    st.r = st.r + w * c.r;
    st.g = st.g + w * c.g;
    st.b = st.b + w * c.b;
    st.a = st.a + w;
}

// Marches samples k in [k0, k1) (k0 >= k_next is the caller's duty); stops at ert.
template <class T>
BVH_HDI void march_range(const RaySegment& r, int64_t k0, int64_t k1, const VoxelGrid<T>& grid,
                         const TFTable& tf, float dt, float ert, MarchState& st) {
    for (int64_t k = k0; k < k1; ++k) {
        float s = sample_offset(k, dt);
        V3f p{r.e.x + s * r.d.x, r.e.y + s * r.d.y, r.e.z + s * r.d.z};
        composite(st, tf.lookup(grid.sample(p)));
        ++st.samples;
        if (st.a >= ert) {
            st.done = true;
            st.k_next = k + 1;
            return;
        }
    }
    st.k_next = max_of(st.k_next, k1);
}

// Sample index range of a box interval: [floor(t0/dt) - 1, floor(t1/dt) + 2) within [k_next, K).
BVH_HDI void box_sample_range(const RaySegment& r, float t0, float t1, float dt, int64_t k_next,
                              int64_t& k0, int64_t& k1) {
    k0 = static_cast<int64_t>(floor(static_cast<double>(t0) / dt)) - 1;
    k1 = static_cast<int64_t>(floor(static_cast<double>(t1) / dt)) + 2;
    k0 = max_of(k0, k_next);
    k1 = min_of(k1, r.K);
}

// Marches the not-yet-taken samples inside box [lo, hi]; returns false if the ray misses it.
template <class T>
BVH_HDI bool march_box(const RaySegment& r, const float lo[3], const float hi[3], const VoxelGrid<T>& grid,
                       const TFTable& tf, float dt, float ert, MarchState& st) {
    float t0, t1;
    if (!box_interval(r, lo, hi, t0, t1)) return false;
    int64_t k0, k1;
    box_sample_range(r, t0, t1, dt, st.k_next, k0, k1);
    if (k0 < k1) march_range(r, k0, k1, grid, tf, dt, ert, st);
    return true;
}

}  // namespace bvh
