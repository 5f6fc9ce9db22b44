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

#include "records.h"

namespace bvh {

// Device view of a transfer function.
struct TFTable {
    const Rgba* rgba;        // n entries, opacity-corrected for the step (marching)
    const int32_t* nonzero;  // n+1 prefix counts of raw alpha > 0 (classification)
    int n;
    float lo;
    float scale;

    // Unclamped table position of value v.
    BVH_HDI float position(float v) const { return (v - lo) * scale; }

    // Interpolated RGBA at value v.
    BVH_HDI_SAMPLE Rgba lookup(float v) const {
        float x = clamp_to(position(v), 0.0f, static_cast<float>(n - 1));
        int i = min_of(static_cast<int>(x), n - 2);
        float f = x - static_cast<float>(i);
        Rgba a = rgba[i], b = rgba[i + 1];
        return {a.r + f * (b.r - a.r), a.g + f * (b.g - a.g), a.b + f * (b.b - a.b), a.a + f * (b.a - a.a)};
    }

    // First table entry the range query of a range starting at vmin reads.
    BVH_HDI int first_entry(float vmin) const {
        float x0 = clamp_to(position(vmin), -4.0f, static_cast<float>(n + 4));
        return clamp_to(static_cast<int>(floorf(x0)) - 1, 0, n - 1);
    }

    // Last table entry the range query of a range ending at vmax reads.
    BVH_HDI int last_entry(float vmax) const {
        float x1 = clamp_to(position(vmax), -4.0f, static_cast<float>(n + 4));
        return clamp_to(static_cast<int>(floorf(x1)) + 2, 0, n - 1);
    }

    // Prefix count of non-zero alphas below the first entry a value vmin's range query reads.
    BVH_HDI int32_t count_below(float vmin) const { return nonzero[first_entry(vmin)]; }

    // Prefix count of non-zero alphas through the last entry a value vmax's range query reads.
    BVH_HDI int32_t count_through(float vmax) const { return nonzero[last_entry(vmax) + 1]; }

    // True if any value in [vmin, vmax] may map to alpha > 0 (conservative).
    BVH_HDI bool any_alpha(float vmin, float vmax) const { return count_through(vmax) - count_below(vmin) > 0; }
};

}  // namespace bvh
