// transfer_function.h — RGBA table lookup with linear interpolation, and the conservative
// range query used to classify bricks: "can any value in [vmin, vmax] get alpha > 0?".
//
// Table entry j sits at value lo + j*(hi-lo)/(n-1); a value v maps to table position
// x = (v - lo) * scale, scale = (n-1)/(hi-lo), clamped to [0, n-1]; the lookup blends
// entries floor(x) and floor(x)+1. The range query counts non-zero alphas (prefix sum over
// alpha > 0 of the raw table) in entries floor(xmin)-1 .. floor(xmax)+2, one entry wider on
// each side than interpolation can reach, so float rounding of a sample value cannot
// escape it.
#pragma once

#include "bvh/core/host_simd.h"
#include "bvh/core/records.h"

namespace bvh {

// A classified sample's colour and opacity as the marcher composites it: four SSE lanes
// (r, g, b, a) on the host, an Rgba elsewhere.
#if BVH_HOST_SIMD
using SampleColour = __m128;
BVH_HDI_SAMPLE float alpha_of(__m128 c) { return _mm_cvtss_f32(_mm_shuffle_ps(c, c, _MM_SHUFFLE(3, 3, 3, 3))); }
#else
using SampleColour = Rgba;
#endif
BVH_HDI_SAMPLE float alpha_of(const Rgba& c) { return c.a; }

// Device view of a transfer function.
struct TFTable {
    const Rgba* rgba;        // n entries, opacity-corrected for the step (marching)
    const int32_t* nonzero;  // n+1 prefix counts of raw alpha > 0 (classification)
    int n;
    float lo;
    float scale;
    // Table positions x <= clear_through blend only entries of alpha <= 0 (entry j = the first of
    // alpha > 0 gives j - 1; -1 where entry 0 has alpha > 0): such a sample needs no colour.
    float clear_through = -1.0f;

    // Unclamped table position of value v.
    BVH_HDI float position(float v) const { return (v - lo) * scale; }

    // Interpolated RGBA at value v: entries i and i + 1 blended by f = the fraction of its table position.
    BVH_HDI_SAMPLE Rgba lookup(float v) const {
        int i;
        float f;
        blend_point(v, i, f);
        return blend(i, f);
    }

    // Entries i and i + 1 blended by f: a + f*(b - a) per channel (the shared form of every lookup).
    BVH_HDI_SAMPLE Rgba blend(int i, float f) const {
        const Rgba &a = rgba[i], &b = rgba[i + 1];
        return {a.r + f * (b.r - a.r), a.g + f * (b.g - a.g), a.b + f * (b.b - a.b), a.a + f * (b.a - a.a)};
    }

    // The table position lookup(v) blends at: position(v) clamped to [0, n - 1].
    BVH_HDI_SAMPLE float table_x(float v) const { return clamp_to(position(v), 0.0f, static_cast<float>(n - 1)); }

    // The entries (i, i + 1) and blend weight f of value v's lookup.
    BVH_HDI_SAMPLE void blend_point(float v, int& i, float& f) const { blend_at(table_x(v), i, f); }

    // The entries (i, i + 1) and blend weight f at table position x.
    BVH_HDI_SAMPLE void blend_at(float x, int& i, float& f) const {
        i = min_of(static_cast<int>(x), n - 2);
        f = x - static_cast<float>(i);
    }

    // True if a sample at table position x (table_x) has alpha <= 0: its entries i <= j - 1 and
    // i + 1 <= j both have alpha <= 0 below x = j - 1, and at x = j - 1 the weight of entry j is 0.
    BVH_HDI_SAMPLE bool clear_at(float x) const { return x <= clear_through; }

    // Sets clear_through from the table (rgba must be readable here: a host copy's view).
    BVH_HDI void set_clear_through() {
        int j = 0;
        while (j < n && !(rgba[j].a > 0.0f)) ++j;
        clear_through = j == n ? static_cast<float>(n) : static_cast<float>(j - 1);
    }

    // lookup(v) as the marcher composites it, from v's table position x: on the host four lanes
    // (r, g, b, a) blended at once (host_simd.h), elsewhere an Rgba as `lookup` blends it; the same bits.
    BVH_HDI_SAMPLE SampleColour colour_at(float x) const {
        int i;
        float f;
        blend_at(x, i, f);
#if BVH_HOST_SIMD
        return simd::lerp4(_mm_loadu_ps(&rgba[i].r), _mm_loadu_ps(&rgba[i + 1].r), _mm_set1_ps(f));
#else
        return blend(i, f);
#endif
    }

    // lookup(v) as the marcher composites it (colour_at of v's table position).
    BVH_HDI_SAMPLE SampleColour colour(float v) const { return colour_at(table_x(v)); }

    // First table entry the range query of a range starting at vmin reads.
    BVH_HDI int first_entry(float vmin) const {
        float x0 = clamp_to(position(vmin), -4.0f, static_cast<float>(n + 4));
        return clamp_to(floor_to_int(x0) - 1, 0, n - 1);
    }

    // Last table entry the range query of a range ending at vmax reads.
    BVH_HDI int last_entry(float vmax) const {
        float x1 = clamp_to(position(vmax), -4.0f, static_cast<float>(n + 4));
        return clamp_to(floor_to_int(x1) + 2, 0, n - 1);
    }

    // Prefix count of non-zero alphas below the first entry a value vmin's range query reads.
    BVH_HDI int32_t count_below(float vmin) const { return nonzero[first_entry(vmin)]; }

    // Prefix count of non-zero alphas through the last entry a value vmax's range query reads.
    BVH_HDI int32_t count_through(float vmax) const { return nonzero[last_entry(vmax) + 1]; }

    // True if any value in [vmin, vmax] may map to alpha > 0 (conservative).
    BVH_HDI bool any_alpha(float vmin, float vmax) const { return count_through(vmax) - count_below(vmin) > 0; }
};

}  // namespace bvh
