// preintegration.h — pre-integrated classification: each ray segment between two consecutive
// samples takes its colour and opacity from a 2-D table indexed by the table positions of its
// front and back values (Engel, Kraus and Ertl, "High-Quality Pre-Integrated Volume Rendering
// Using Hardware-Accelerated Pixel Shading", Graphics Hardware 2001), built in O(n^2) from
// running integrals of the transfer function (the incremental construction of Lum, Wilson and
// Ma, "High-Quality Lighting and Efficient Pre-Integration for Volume Rendering", VisSym 2004).
//
// Model. Between samples k-1 and k (distance dt) the scalar is taken to vary linearly from
// table position xf to xb. The transfer function is that of the float64 reference
// (harness/accuracy/reference_renderer.py): extinction tau_j = -ln(1 - a_j) per voxel and colour
// rgb_j at entry j, both linear in the table position between entries. A segment's opacity is
// 1 - exp(-dt * mean of tau over [xf, xb]); its premultiplied colour is that opacity times the
// extinction-weighted mean colour over [xf, xb] (exact for a colour constant over the segment's
// values; it ignores the order of colours inside one segment). Entries sit at integer table
// positions (i, j) = (front, back) and the lookup blends the four around (xf, xb) bilinearly.
// The diagonal (xf = xb) is the point model's opacity-corrected entry.
//
// Exact zeros: an entry whose value interval [min(i, j), max(i, j)] holds only raw entries of
// alpha 0 has opacity and colour exactly 0 (running integrals of zeros are equal), so a segment
// whose front and back positions lie where the brick classification guarantees alpha 0 has
// alpha 0 (docs/ARCHITECTURE.md, the exact-equality contract, rule 8).
#pragma once

#include <cmath>
#include <vector>

#include "bvh/core/compensated.h"
#include "bvh/core/platform.h"
#include "bvh/core/records.h"
#include "bvh/core/transfer_function.h"

namespace bvh {

// Largest transfer-function table that pre-integration takes: its 2-D table holds n * n
// records of 16 bytes (64 MiB at 2048 entries).
constexpr int kMaxSegmentTableEntries = 2048;

// The segment front a ray carries between marched ranges: sample k (k < 0: none) at table position x.
struct SegmentFront {
    int64_t k;  // 8 B
    float x;    // 4 B
};

// SegmentFront::x of a sample the CPU cell map left uninterpolated: its table position is at most the
// segment table's clear_through, its exact value unknown (table positions are never negative).
constexpr float kClearFront = -1.0f;

// The table positions beyond which every segment is clear (8 bytes): segments whose front and
// back positions are both at most clear_through, or both at least clear_from, read only records of
// opacity 0 (or of weight 0). clear_through is the first raw entry of alpha > 0 minus 1 (n where
// none is), clear_from the last such entry plus 1 (-1 where none is).
struct SegmentBounds {
    float clear_through;  // 4 B
    float clear_from;     // 4 B
};
static_assert(sizeof(SegmentBounds) == 8, "SegmentBounds is two floats");

// Device view of a pre-integrated table: n * n premultiplied RGBA records, row = front entry.
struct SegmentTable {
    const Rgba* rgba;  // n * n records, opacity for the step the table was built for
    int n;
    SegmentBounds clear;

    // True if the segment from table position xf to xb has opacity 0: both below the first
    // non-zero entry's reach, or both above the last one's.
    BVH_HDI_SAMPLE bool clear_at(float xf, float xb) const {
        return max_of(xf, xb) <= clear.clear_through || min_of(xf, xb) >= clear.clear_from;
    }

    // Blended premultiplied RGBA of the segment from table position xf to xb (each in
    // [0, n - 1]): along the back axis in rows i and i + 1, then along the front axis.
    BVH_HDI_SAMPLE SampleColour colour_at(float xf, float xb) const {
        int i = min_of(static_cast<int>(xf), n - 2), j = min_of(static_cast<int>(xb), n - 2);
        float fi = xf - static_cast<float>(i), fj = xb - static_cast<float>(j);
        const Rgba* r0 = rgba + static_cast<int64_t>(i) * n + j;
        const Rgba* r1 = r0 + n;
#if BVH_HOST_SIMD
        __m128 wj = _mm_set1_ps(fj);
        __m128 a = simd::lerp4(_mm_loadu_ps(&r0[0].r), _mm_loadu_ps(&r0[1].r), wj);
        __m128 b = simd::lerp4(_mm_loadu_ps(&r1[0].r), _mm_loadu_ps(&r1[1].r), wj);
        return simd::lerp4(a, b, _mm_set1_ps(fi));
#else
        Rgba a = lerp_rgba(r0[0], r0[1], fj), b = lerp_rgba(r1[0], r1[1], fj);
        return lerp_rgba(a, b, fi);
#endif
    }

    // a + f * (b - a) per channel (the shared form of simd::lerp4).
    BVH_HDI_SAMPLE static Rgba lerp_rgba(const Rgba& a, const Rgba& b, float f) {
        return {a.r + f * (b.r - a.r), a.g + f * (b.g - a.g), a.b + f * (b.b - a.b), a.a + f * (b.a - a.a)};
    }
};

// What march_range classifies with under pre-integration: the point table (value -> table
// position, brick ranges) and the segment table built from the same transfer function.
struct PreintegratedTF {
    TFTable point;
    SegmentTable segments;
};

// Front-to-back compositing of one segment of premultiplied colour c into transmittance T (with
// its Kahan compensation cT, compensated.h) and the colour sums; a segment of opacity 0 leaves them
// unchanged bit for bit.
template <class Sums, class Colour>
BVH_HDI_SAMPLE void composite_segment(float& T, float& cT, Sums& sums, const Colour& c) {
    float a = alpha_of(c);
    if (!(a > 0.0f)) return;
    sums.add(T, c);
    absorb(T, cT, T * a);
}

// Pre-integrated classification as march_range runs it: taking sample k composites the segment
// from sample k - 1 to k (none ends at sample 0), and taking the ray's last sample K - 1 also its
// tail, the segment of constant value from it on (the diagonal record), so that segments cover
// [0, K dt] as point samples do; a front sample that was not taken is interpolated again (its
// value depends on k alone). A sample in an empty brick b may be left out
// only if the segment ending there certainly has opacity 0: sample k - 1 lies in the region of
// an empty brick that touches b (their value ranges share voxels, so every value between the two
// samples lies in one of the two ranges, where the table reads only entries of alpha 0), or k = 0.
struct SegmentClassification {
    static constexpr bool kSegments = true;
    TFTable tf;
    SegmentTable seg;
    SegmentFront front;
    int64_t last;          // the ray's last sample, K - 1
    int64_t clear_k = -2;  // the last sample known to lie in the region of empty brick clear_b
    int clear_b[3] = {0, 0, 0};

    // May sample k, in empty brick b, be left out (with the segment that ends at it)?
    BVH_HDI_SAMPLE bool drops(int64_t k, const int b[3]) const {
        if (k == 0) return true;
        if (clear_k != k - 1) return false;
        for (int a = 0; a < 3; ++a)
            if (b[a] - clear_b[a] > 1 || clear_b[a] - b[a] > 1) return false;
        return true;
    }

    // Samples up to k lie in the region of empty brick b (the last of them is sample k).
    BVH_HDI_SAMPLE void cleared(int64_t k, const int b[3]) {
        clear_k = k;
        for (int a = 0; a < 3; ++a) clear_b[a] = b[a];
    }

    // Writes the ray's segment front back (the next range of the ray continues from it).
    BVH_HDI_SAMPLE void store_front(SegmentFront& out) const { out = front; }

#if !defined(__CUDA_ARCH__)
    // CPU cell map (cell_occupancy.h): sample k lies in a cell whose samples all sit at table
    // positions at most clear_through. It may go uninterpolated if k = 0 or sample k - 1 is known
    // to sit there too (its front position, or kClearFront): the segment ending at k is then clear,
    // and so is the tail. It becomes the front as kClearFront, its value not known; true if skipped.
    BVH_HDI_SAMPLE bool skips_clear(int64_t k) {
        if (k != 0 && !(front.k == k - 1 && front.x <= seg.clear.clear_through)) return false;
        front = {k, kClearFront};
        return true;
    }
#endif

    // Takes sample k at table position x: composites the segment from sample k - 1 (value_at(k - 1)
    // where it was not taken, or was left uninterpolated and x is not clear) to k; true if it changed
    // the state.
    template <class Sums, class ValueAt>
    BVH_HDI_SAMPLE bool take(int64_t k, float x, float& T, float& cT, Sums& sums, const ValueAt& value_at) {
        bool changed = false;
        if (k > 0) {
            float xf = front.x;  // kClearFront with x clear: the segment is clear (clear_at below)
#if !defined(__CUDA_ARCH__)
            if (front.k != k - 1 || (xf < 0.0f && x > seg.clear.clear_through)) xf = tf.table_x(value_at(k - 1));
#else
            if (front.k != k - 1) xf = tf.table_x(value_at(k - 1));
#endif
            if (!seg.clear_at(xf, x)) {
                composite_segment(T, cT, sums, seg.colour_at(xf, x));
                changed = true;
            }
        }
        front = {k, x};
        if (k == last && !seg.clear_at(x, x)) {  // the tail: zero where sample K - 1 is clear as a point
            composite_segment(T, cT, sums, seg.colour_at(x, x));
            changed = true;
        }
        return changed;
    }
};

// The classification march_range uses for a table: a PreintegratedTF classifies the segments of
// a ray of K samples, continuing from the ray's front.
BVH_HDI_SAMPLE SegmentClassification classification_of(const PreintegratedTF& tf, const SegmentFront& front,
                                                       int64_t K) {
    return {tf.point, tf.segments, front, K - 1};
}

// Running integrals of a transfer function over table positions (host, float64): at entry q,
// the integral from position 0 to q of the extinction tau and of tau * rgb, both linear between
// entries; entries of alpha >= 1 (infinite extinction) are counted apart.
struct SegmentIntegrals {
    std::vector<double> tau, ext, r, g, b;  // per entry: extinction; integrals of tau, tau*r, tau*g, tau*b
    std::vector<int> opaque;                // per entry: count of entries of alpha >= 1 below it

    explicit SegmentIntegrals(const std::vector<Rgba>& raw) {
        size_t n = raw.size();
        tau.resize(n);
        ext.assign(n, 0.0), r.assign(n, 0.0), g.assign(n, 0.0), b.assign(n, 0.0);
        opaque.assign(n + 1, 0);
        for (size_t q = 0; q < n; ++q) {
            double a = raw[q].a;
            tau[q] = a >= 1.0 ? 0.0 : -std::log1p(-a);
            opaque[q + 1] = opaque[q] + (a >= 1.0 ? 1 : 0);
        }
        // The integral of (c0 + (c1 - c0) t)(t0 + (t1 - t0) t) over t in [0, 1].
        auto cell = [](double c0, double c1, double t0, double t1) {
            return (2.0 * c0 * t0 + c0 * t1 + c1 * t0 + 2.0 * c1 * t1) / 6.0;
        };
        for (size_t q = 1; q < n; ++q) {
            double t0 = tau[q - 1], t1 = tau[q];
            ext[q] = ext[q - 1] + 0.5 * (t0 + t1);
            r[q] = r[q - 1] + cell(raw[q - 1].r, raw[q].r, t0, t1);
            g[q] = g[q - 1] + cell(raw[q - 1].g, raw[q].g, t0, t1);
            b[q] = b[q - 1] + cell(raw[q - 1].b, raw[q].b, t0, t1);
        }
    }

    // The record of the segment from entry i to entry j over distance dt.
    Rgba segment(const std::vector<Rgba>& raw, int i, int j, double dt) const {
        int lo = i < j ? i : j, hi = i < j ? j : i;
        if (opaque[hi + 1] - opaque[lo] > 0) {  // reaches an entry of alpha 1: opaque, its colour
            int q = i;
            int step = i < j ? 1 : -1;
            while (!(raw[q].a >= 1.0f)) q += step;
            return {raw[q].r, raw[q].g, raw[q].b, 1.0f};
        }
        if (lo == hi) {
            double alpha = -std::expm1(-dt * tau[lo]);
            return {static_cast<float>(alpha * raw[lo].r), static_cast<float>(alpha * raw[lo].g),
                    static_cast<float>(alpha * raw[lo].b), static_cast<float>(alpha)};
        }
        double depth = ext[hi] - ext[lo];
        if (!(depth > 0.0)) return {0.0f, 0.0f, 0.0f, 0.0f};
        double alpha = -std::expm1(-dt * depth / (hi - lo));
        double w = alpha / depth;
        return {static_cast<float>(w * (r[hi] - r[lo])), static_cast<float>(w * (g[hi] - g[lo])),
                static_cast<float>(w * (b[hi] - b[lo])), static_cast<float>(alpha)};
    }
};

// Fills `out` with the n * n segment records of raw table `raw` (alpha per voxel of distance)
// for step dt, and returns the table's clear bounds (host, float64, one source for both backends).
inline SegmentBounds build_segment_table(const std::vector<Rgba>& raw, float dt, std::vector<Rgba>& out) {
    int n = static_cast<int>(raw.size());
    SegmentIntegrals in(raw);
    out.resize(static_cast<size_t>(n) * n);
    for (int i = 0; i < n; ++i) {  // records are symmetric but where a segment reaches an opaque entry
        for (int j = i; j < n; ++j) {
            Rgba rec = in.segment(raw, i, j, dt);
            out[static_cast<size_t>(i) * n + j] = rec;
            out[static_cast<size_t>(j) * n + i] = rec.a >= 1.0f ? in.segment(raw, j, i, dt) : rec;
        }
    }
    int first = 0, last = n - 1;
    while (first < n && !(raw[first].a > 0.0f)) ++first;
    while (last >= 0 && !(raw[last].a > 0.0f)) --last;
    if (first == n) return {static_cast<float>(n), -1.0f};
    return {static_cast<float>(first - 1), static_cast<float>(last + 1)};
}

}  // namespace bvh
