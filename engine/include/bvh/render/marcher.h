// marcher.h — absorption/emission ray marching on one global sample grid per ray.
//
// Sample k sits at s_k = k*dt along the segment from its entry point e. Its position is
// formed from an anchor every kAnchorSamples samples (k_a = k - k mod kAnchorSamples):
// P_a = e + k_a*dt*d in double, split into an integer cell and a float fraction, plus
// (k - k_a)*dt*d in float; so positions stay within ~1e-6 voxel of exact for any k and any
// volume size, and depend on k alone (never on where a leaf started). The sample is then
// interpolated (trilinear), classified (table lookup) and composited front to back by the
// functions below, the only ones any path uses. Compositing keeps a Kahan-compensated
// transmittance T and colour sums, so tiny opacities still accumulate at small steps; a
// sample with alpha 0 is skipped entirely (state unchanged bit for bit). `march_box` marches the
// samples of one box (a BVH leaf, or a brick of a sequence): k in
// [max(k_next, floor(t0/dt) - 1), min(K, floor(t1/dt) + 2)), one sample wider than the
// conservative interval at each end, so samples are taken in increasing k, each at most
// once, and every sample inside the box is taken (docs/ARCHITECTURE.md, the exact-equality contract).
#pragma once

#include "bvh/core/compensated.h"
#include "bvh/core/grid.h"
#include "bvh/core/ray.h"
#include "bvh/core/transfer_function.h"
#include "bvh/render/brick_occupancy.h"
#include "bvh/render/preintegration.h"

namespace bvh {

// Samples between two position anchors (a power of two).
constexpr int64_t kAnchorSamples = 32;

// Accumulated colour (with Kahan compensation) and transmittance of one ray, and the next
// sample not yet taken.
struct MarchState {
    float r, g, b;     // premultiplied colour sums
    float cr, cg, cb;  // their compensation terms
    float T;           // transmittance (1 - opacity), a Kahan-compensated sum (compensated.h)
    float cT;          // its compensation term (the exact transmittance is T - cT)
    int64_t k_next;
    int64_t samples;  // samples marched: interpolated and composited, or visited in an empty brick (naive)
    int32_t skips;    // jumps over empty bricks inside leaves that hold some (brick_occupancy.h)
    bool done;        // early ray termination reached

    SegmentFront front;  // pre-integrated classification: the last sample taken (preintegration.h)
};

BVH_HDI MarchState march_start() {
    return {0.0f, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f, 1.0f, 0.0f, 0, 0, 0, false, {-2, 0.0f}};
}

// A ray's colour sums and their Kahan compensations while march_range runs (its local copy of
// MarchState's r, g, b, cr, cg, cb): the shared form, six floats.
struct ColourSumsShared {
    float r, g, b, cr, cg, cb;

    BVH_HDI_SAMPLE explicit ColourSumsShared(const MarchState& st)
        : r(st.r), g(st.g), b(st.b), cr(st.cr), cg(st.cg), cb(st.cb) {}

    // Writes the sums back into st.
    BVH_HDI_SAMPLE void store(MarchState& st) const {
        st.r = r, st.g = g, st.b = b;
        st.cr = cr, st.cg = cg, st.cb = cb;
    }

    // sums += w * colour, compensated, per channel.
    BVH_HDI_SAMPLE void add(float w, const Rgba& c) {
        kahan_add(r, cr, w * c.r);
        kahan_add(g, cg, w * c.g);
        kahan_add(b, cb, w * c.b);
    }
};

#if BVH_HOST_SIMD
// The host's form of the colour sums: two SSE registers whose lanes r, g, b do the shared form's
// operations (host_simd.h), the fourth lane unused.
struct ColourSumsSimd {
    __m128 sum, comp;

    BVH_HDI_SAMPLE explicit ColourSumsSimd(const MarchState& st)
        : sum(_mm_setr_ps(st.r, st.g, st.b, 0.0f)), comp(_mm_setr_ps(st.cr, st.cg, st.cb, 0.0f)) {}

    // Writes the sums back into st.
    BVH_HDI_SAMPLE void store(MarchState& st) const {
        float s[4], c[4];
        _mm_storeu_ps(s, sum);
        _mm_storeu_ps(c, comp);
        st.r = s[0], st.g = s[1], st.b = s[2];
        st.cr = c[0], st.cg = c[1], st.cb = c[2];
    }

    // sums += w * colour, compensated, per lane.
    BVH_HDI_SAMPLE void add(float w, __m128 c) {
        __m128 x = _mm_mul_ps(_mm_set1_ps(w), c);
        __m128 y = _mm_sub_ps(x, comp);
        __m128 t = _mm_add_ps(sum, y);
        comp = _mm_sub_ps(_mm_sub_ps(t, sum), y);
        sum = t;
    }
};
using ColourSums = ColourSumsSimd;  // the sums march_range keeps, for the colours TFTable::colour gives
#else
using ColourSums = ColourSumsShared;
#endif

// Front-to-back compositing of one sample into transmittance (T, cT) and the colour sums; a sample
// with alpha 0 leaves them unchanged bit for bit.
template <class Sums, class Colour>
BVH_HDI_SAMPLE void composite(float& T, float& cT, Sums& sums, const Colour& c) {
    float a = alpha_of(c);
    if (!(a > 0.0f)) return;
    float w = T * a;
    sums.add(w, c);
    absorb(T, cT, w);
}

// Final opacity of a ray: 1 - (T - cT), the complement of the compensated transmittance.
BVH_HDI float opacity(const MarchState& st) { return (1.0f - st.T) + st.cT; }

// Integer cell and float fraction of the anchor position e + k_a*dt*d (double).
BVH_HDI void sample_anchor(const RaySegment& r, int64_t ka, float dt, int base[3], V3f& frac) {
    double s = static_cast<double>(ka) * static_cast<double>(dt);
    double p[3] = {r.e.x + s * r.d.x, r.e.y + s * r.d.y, r.e.z + s * r.d.z};
    float f[3];
    for (int a = 0; a < 3; ++a) {  // positions stay inside the volume box, far below 2^31
        base[a] = floor_to_int(p[a]);
        f[a] = static_cast<float>(p[a] - static_cast<double>(base[a]));
    }
    frac = {f[0], f[1], f[2]};
}

// Offset of a sample from its anchor's cell: frac + ds*d (ds = (k - k_a)*dt), per axis.
BVH_HDI_SAMPLE V3f sample_rel(V3f frac, V3f d, float ds) {
    return {frac.x + ds * d.x, frac.y + ds * d.y, frac.z + ds * d.z};
}

// Value of sample k, formed as march_range forms it (anchor, offset, cell, interpolation): the
// same bits, for a pre-integrated segment whose front sample was not taken.
template <class T>
BVH_HDI_SAMPLE float sample_value(const RaySegment& r, int64_t k, float dt, const VoxelGrid<T>& grid) {
    int64_t ka = k & ~(kAnchorSamples - 1);
    int base[3];
    V3f frac;
    sample_anchor(r, ka, dt, base, frac);
    float ds = static_cast<float>(k - ka) * dt;
#if BVH_HOST_SIMD
    __m128i base4 = _mm_setr_epi32(base[0], base[1], base[2], 0);
    __m128 rel4 = _mm_add_ps(_mm_setr_ps(frac.x, frac.y, frac.z, 0.0f),
                             _mm_mul_ps(_mm_set1_ps(ds), _mm_setr_ps(r.d.x, r.d.y, r.d.z, 0.0f)));
    return grid.interpolate(VoxelGrid<T>::cell(base4, rel4));
#else
    return grid.interpolate(grid.cell(base, sample_rel(frac, r.d, ds)));
#endif
}

// Point classification (the default): each sample is classified by itself through the
// opacity-corrected table and composited alone; a sample in an empty brick has alpha 0.
struct PointClassification {
    static constexpr bool kSegments = false;
    TFTable tf;

    // May a sample k in empty brick b be left out? Always: its own alpha is 0.
    BVH_HDI_SAMPLE bool drops(int64_t, const int*) const { return true; }
    // Samples through k lie in empty brick b's region: nothing to record.
    BVH_HDI_SAMPLE void cleared(int64_t, const int*) {}
    // Writes the ray's segment front back: point samples carry none.
    BVH_HDI_SAMPLE void store_front(SegmentFront&) const {}
#if !defined(__CUDA_ARCH__)
    // CPU cell map: a sample of a clear cell may always go uninterpolated (its alpha is 0).
    BVH_HDI_SAMPLE bool skips_clear(int64_t) { return true; }
#endif
    // Classifies and composites sample k at table position x; true if it changed the state.
    template <class Sums, class ValueAt>
    BVH_HDI_SAMPLE bool take(int64_t, float x, float& T, float& cT, Sums& sums, const ValueAt&) {
        if (tf.clear_at(x)) return false;  // alpha <= 0: compositing would change nothing
        composite(T, cT, sums, tf.colour_at(x));
        return true;
    }
};

// The classification march_range uses for a table: a TFTable classifies points.
BVH_HDI_SAMPLE PointClassification classification_of(const TFTable& tf, const SegmentFront&, int64_t) { return {tf}; }

// What every sample of a render reads besides its ray: the voxels (and on the CPU the cell map),
// the classification table, the step and the transmittance at which a ray ends. One record
// travels through every path's marching and traversal functions, as Warp's bvh_query_t carries
// a query's state.
template <class T, class Table>
struct Sampler {
    VoxelGrid<T> grid;
    Table tf;      // TFTable (each sample classified) or PreintegratedTF (each segment)
    float dt;      // the step, in voxels
    float t_stop;  // a ray ends when its transmittance falls to t_stop (1 - ert)
};

// Marches samples k in [k0, k1) (k0 >= k_next is the caller's duty); stops when the
// transmittance falls to smp.t_stop (= 1 - ert). A sample whose cell the filter does not keep
// (brick_occupancy.h: it lies in an empty brick, so its alpha is 0) is not interpolated, and the
// state is unchanged as compositing it would leave it; so are the samples after it that certainly
// lie in the same empty brick's alpha-0 region (empty_run). A filter that jumps (BrickOccupancy)
// counts them as one skip, not as samples; one that visits (VisitEmpty, naive marching) counts
// each of them as a sample, as testing them one by one would (each would find alpha 0).
// A sample in a non-empty brick is taken, and so are the next ones in that brick without a test;
// on the CPU, a taken sample whose cell gives only clear samples (the grid's cell map,
// cell_occupancy.h) is counted and not interpolated where the classification allows it
// (skips_clear: under pre-integration, where the segment ending at it is clear too).
// `Table` picks the classification (classification_of): a TFTable classifies each sample, a
// PreintegratedTF each segment between consecutive samples (preintegration.h).
template <class T, class Table, class Filter>
BVH_HDI void march_range(const RaySegment& r, int64_t k0, int64_t k1, const Sampler<T, Table>& smp, MarchState& st,
                         const Filter& filter_in) {
    // The state, the grid, the table and the filter live in local copies: the voxel loads of a uint8
    // volume may alias any memory, so through references the host compiler stored every state field
    // after every sample and reloaded the others.
    const VoxelGrid<T> grid = smp.grid;
    const float dt = smp.dt, t_stop = smp.t_stop;
    const Filter filter = filter_in;
    MarchState s = st;
    auto cls = classification_of(smp.tf, s.front, r.K);  // the classification and its per-ray state
    const TFTable& tf = cls.tf;
    auto value_at = [&](int64_t j) { return sample_value(r, j, dt, grid); };
    ColourSums sums(s);
    int base[3];
    V3f frac{0.0f, 0.0f, 0.0f};
    int64_t ka = -1;
    int64_t test_at = k0;  // the next sample whose brick is tested
#if BVH_HOST_SIMD
    __m128 d4 = _mm_setr_ps(r.d.x, r.d.y, r.d.z, 0.0f), frac4 = _mm_setzero_ps(), rel = frac4;
    __m128i base4 = _mm_setzero_si128();
    const __m128i& at = base4;  // the position's offset, cell and brick runs on SSE lanes (the same bits)
    const __m128& dir = d4;
    // Cell of sample j (whose anchor is ka), its offset left in rel.
    auto locate = [&](int64_t j) {
        rel = _mm_add_ps(frac4, _mm_mul_ps(_mm_set1_ps(static_cast<float>(j - ka) * dt), d4));
        return VoxelGrid<T>::cell(base4, rel);
    };
#else
    V3f rel{0.0f, 0.0f, 0.0f};
    const int* at = base;
    const V3f& dir = r.d;
    auto locate = [&](int64_t j) {
        rel = sample_rel(frac, r.d, static_cast<float>(j - ka) * dt);
        return grid.cell(base, rel);
    };
#endif
    for (int64_t k = k0; k < k1;) {
        int64_t a = k & ~(kAnchorSamples - 1);
        if (a != ka) {
            ka = a;
            sample_anchor(r, ka, dt, base, frac);
#if BVH_HOST_SIMD
            frac4 = _mm_setr_ps(frac.x, frac.y, frac.z, 0.0f);
            base4 = _mm_setr_epi32(base[0], base[1], base[2], 0);
#endif
        }
        TrilinearCell c = locate(k);
        if constexpr (Filter::kFilters) {
            if (k >= test_at) {
                if (!filter.keeps(c)) {  // alpha 0 here and for the next samples in the same empty brick
                    int b[3];  // the empty brick (pre-integration asks whether the segment ending here is clear)
                    if constexpr (decltype(cls)::kSegments) filter.brick_of(c, b);
                    if (cls.drops(k, b)) {
                        if constexpr (Filter::kJumps) {
                            ++s.skips;
                            k += filter.empty_run(c, at, rel, dir, dt, k1 - 1 - k);
                        } else {  // visited, not interpolated: this one and those certainly in the same region
                            int64_t run = filter.empty_run(c, at, rel, dir, dt, k1 - 1 - k);
                            s.samples += run + 1;
                            k += run;
                        }
                        cls.cleared(k, b);
                        ++k;
                        continue;
                    }
                    cls.cleared(k, b);  // taken below, its value in b's range; the next sample is tested
                } else {
                    test_at = k + 1 + filter.full_run(c, at, rel, dir, dt, k1 - 1 - k);
                }
            }
        }
        // Sample k is taken, and so are the next ones up to `end` in one tight loop: no brick is
        // tested before test_at, and their anchor is ka's.
        int64_t end = min_of(k1, ka + kAnchorSamples);
        if constexpr (Filter::kFilters) end = min_of(end, max_of(test_at, k + 1));
        int64_t first = k;
        for (;;) {
#if !defined(__CUDA_ARCH__)
            // CPU: a clear cell's sample is not interpolated (94 % of them on n-body 256^3 sparse)
            if (BVH_UNLIKELY(!(grid.cell_map.clear(c) && cls.skips_clear(k))))
#endif
            {
                float x = tf.table_x(grid.interpolate(c));
                if (cls.take(k, x, s.T, s.cT, sums, value_at) && s.T <= t_stop) {  // taken, and the ray ends
                    s.samples += k + 1 - first;
                    s.done = true;
                    s.k_next = k + 1;
                    cls.store_front(s.front);
                    sums.store(s);
                    st = s;
                    return;
                }
            }
            if (++k >= end) break;
            c = locate(k);
        }
        s.samples += k - first;
    }
    s.k_next = max_of(s.k_next, k1);
    cls.store_front(s.front);
    sums.store(s);
    st = s;
}

// Marches every sample k in [k0, k1).
template <class T, class Table>
BVH_HDI void march_range(const RaySegment& r, int64_t k0, int64_t k1, const Sampler<T, Table>& smp, MarchState& st) {
    march_range(r, k0, k1, smp, st, KeepAll{});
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
template <class T, class Table, class Filter>
BVH_HDI bool march_box(const RaySegment& r, const float lo[3], const float hi[3], const Sampler<T, Table>& smp,
                       MarchState& st, const Filter& filter) {
    float t0, t1;
    if (!box_interval(r, lo, hi, t0, t1)) return false;
    int64_t k0, k1;
    box_sample_range(r, t0, t1, smp.dt, st.k_next, k0, k1);
    if (k0 < k1) march_range(r, k0, k1, smp, st, filter);
    return true;
}

// Marches every not-yet-taken sample inside box [lo, hi]; returns false if the ray misses it.
template <class T, class Table>
BVH_HDI bool march_box(const RaySegment& r, const float lo[3], const float hi[3], const Sampler<T, Table>& smp,
                       MarchState& st) {
    return march_box(r, lo, hi, smp, st, KeepAll{});
}

}  // namespace bvh
