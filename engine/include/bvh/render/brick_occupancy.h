// brick_occupancy.h — one bit per brick of the volume, set for the non-empty bricks of a tree,
// which lets a leaf whose box holds empty bricks (merged leaves with min_fill < 1, cost leaves)
// skip the samples that fall in them instead of interpolating and classifying them.
//
// The test is exact by the classification's guarantee (docs/ARCHITECTURE.md, rule 5): a brick is
// empty only if every trilinear cell from brick - 1 to brick on each axis (its voxels and their
// one-voxel apron) gives alpha 0 for any value interpolated in it. A sample interpolates in cell
// c (lower corner, unclamped, `VoxelGrid::cell`); brick floor((c + 1) / B) holds c among those
// cells on each axis (clamped to the grid at the volume's faces, where lookups clamp too). So a
// sample whose cell maps to an empty brick has alpha 0 and leaves the ray's state unchanged bit
// for bit: skipping it changes nothing but the sample count. The mapping uses the very cell the
// interpolation would use, so no rounding of positions or box intervals enters the decision.
#pragma once

#include <cuda/atomic>

#include "bvh/core/bricks.h"
#include "bvh/core/grid.h"
#include "bvh/core/transfer_function.h"

namespace bvh {

// Words of an occupancy bitmap over `bricks` bricks.
BVH_HDI int64_t occupancy_words(int64_t bricks) { return (bricks + 31) / 32; }

// Read-only view of a tree's brick occupancy bitmap (bit id % 32 of word id / 32 for brick id,
// x fastest); `words` null means the tree has none (every leaf box is exact).
struct BrickOccupancy {
    static constexpr float kEmptyEdgeMargin = 1.0e-3f;  // voxels an empty run stops short of its region's edge
    static constexpr bool kFilters = true;              // march_range tests bricks
    static constexpr bool kJumps = true;                // and jumps over the samples of an empty one
    const uint32_t* words;
    int bnx, bny, bnz;  // bricks per axis
    int log2_b;         // log2 of the brick edge (a power of two)

    // Brick coordinates that cell c maps to: floor((c + 1) / B) per axis, clamped to the grid.
    BVH_HDI_SAMPLE void brick_of(const TrilinearCell& c, int b[3]) const {
        b[0] = clamp_to((c.i + 1) >> log2_b, 0, bnx - 1);
        b[1] = clamp_to((c.j + 1) >> log2_b, 0, bny - 1);
        b[2] = clamp_to((c.k + 1) >> log2_b, 0, bnz - 1);
    }

#if BVH_HOST_SIMD
    // brick_of on SSE lanes i, j, k: the same shift, and the clamps in 16-bit halves, exact for
    // lanes in -32768 .. 32767 (a cell lies in -1 .. n - 1, and n < 2^15 on every axis).
    BVH_HDI_SAMPLE __m128i brick_lanes(__m128i ijk) const {
        __m128i b = _mm_sra_epi32(_mm_add_epi32(ijk, _mm_set1_epi32(1)), _mm_cvtsi32_si128(log2_b));
        b = _mm_max_epi16(b, _mm_setzero_si128());  // a negative lane's halves are both negative
        return _mm_min_epi16(b, _mm_setr_epi32(bnx - 1, bny - 1, bnz - 1, 0));
    }
#endif

    // True if a sample interpolating in cell c may have a non-zero alpha (its brick is non-empty).
    BVH_HDI_SAMPLE bool keeps(const TrilinearCell& c) const {
#if BVH_HOST_SIMD
        __m128i b4 = brick_lanes(c.ijk);
        int b[3] = {_mm_cvtsi128_si32(b4), _mm_cvtsi128_si32(_mm_shuffle_epi32(b4, _MM_SHUFFLE(1, 1, 1, 1))),
                    _mm_cvtsi128_si32(_mm_shuffle_epi32(b4, _MM_SHUFFLE(2, 2, 2, 2)))};
#else
        int b[3];
        brick_of(c, b);
#endif
        int64_t id = (static_cast<int64_t>(b[2]) * bny + b[1]) * bnx + b[0];
        return (words[id >> 5] >> (id & 31)) & 1u;
    }

    // Of the samples after one at position base + rel (step dt along d), how many certainly
    // stay in the region [b*B + lo, b*B + B + hi) of brick b on every axis, `margin` voxels
    // short of its edges; at most `cap`.
    BVH_HDI_SAMPLE int64_t run_inside(const int b[3], float lo, float hi, float margin, const int base[3], V3f rel,
                                      V3f d, float dt, int64_t cap) const {
        float steps = static_cast<float>(cap);
        const float p[3] = {rel.x, rel.y, rel.z}, dv[3] = {d.x, d.y, d.z};
        for (int a = 0; a < 3; ++a) {
            if (dv[a] == 0.0f) continue;
            float edge = dv[a] > 0.0f ? static_cast<float>(((b[a] + 1) << log2_b) - base[a]) + hi
                                      : static_cast<float>((b[a] << log2_b) - base[a]) + lo;
            float room = fabsf(edge - p[a]) - margin;
            steps = min_of(steps, room / (dt * fabsf(dv[a])));
        }
        return steps > 0.0f ? static_cast<int64_t>(steps) : 0;
    }

#if BVH_HOST_SIMD
    // The host's form of run_inside, the position (base + rel), the direction and the axes on SSE
    // lanes x, y, z (lane 3 zero): each lane does the shared form's operations, an axis with a
    // zero direction component gives no bound, and the bounds' minimum with the cap is order-free
    // (no NaN, and a zero's sign does not change the count); the same count
    // (tests/engine/host_simd_check.cpp).
    BVH_HDI_SAMPLE int64_t run_inside(const int b[3], float lo, float hi, float margin, __m128i base, __m128 rel,
                                      __m128 d, float dt, int64_t cap) const {
        return run_inside(_mm_setr_epi32(b[0], b[1], b[2], 0), lo, hi, margin, base, rel, d, dt, cap);
    }

    // run_inside with brick b on SSE lanes x, y, z as well.
    BVH_HDI_SAMPLE int64_t run_inside(__m128i b, float lo, float hi, float margin, __m128i base, __m128 rel, __m128 d,
                                      float dt, int64_t cap) const {
        __m128i first = _mm_sll_epi32(b, _mm_cvtsi32_si128(log2_b));
        __m128i last = _mm_sll_epi32(_mm_add_epi32(b, _mm_set1_epi32(1)), _mm_cvtsi32_si128(log2_b));
        __m128 edge_lo = _mm_add_ps(_mm_cvtepi32_ps(_mm_sub_epi32(first, base)), _mm_set1_ps(lo));
        __m128 edge_hi = _mm_add_ps(_mm_cvtepi32_ps(_mm_sub_epi32(last, base)), _mm_set1_ps(hi));
        __m128 zero = _mm_setzero_ps(), ahead = _mm_cmpgt_ps(d, zero);
        __m128 edge = _mm_or_ps(_mm_and_ps(ahead, edge_hi), _mm_andnot_ps(ahead, edge_lo));
        __m128 magnitude = _mm_castsi128_ps(_mm_set1_epi32(0x7fffffff));
        __m128 room = _mm_sub_ps(_mm_and_ps(_mm_sub_ps(edge, rel), magnitude), _mm_set1_ps(margin));
        __m128 steps = _mm_div_ps(room, _mm_mul_ps(_mm_set1_ps(dt), _mm_and_ps(d, magnitude)));
        __m128 still = _mm_cmpeq_ps(d, zero);  // no bound on this axis
        steps = _mm_or_ps(_mm_and_ps(still, _mm_set1_ps(static_cast<float>(cap))), _mm_andnot_ps(still, steps));
        steps = _mm_min_ps(steps, _mm_shuffle_ps(steps, steps, _MM_SHUFFLE(2, 3, 0, 1)));
        steps = _mm_min_ps(steps, _mm_shuffle_ps(steps, steps, _MM_SHUFFLE(1, 0, 3, 2)));
        float n = min_of(static_cast<float>(cap), _mm_cvtss_f32(steps));
        return n > 0.0f ? static_cast<int64_t>(n) : 0;
    }
#endif

    // For a sample whose cell c maps to an empty brick b: how many of the next samples certainly
    // still have alpha 0, at most `cap`. Brick b covers the cells b*B - 1 .. b*B + B - 1 on each
    // axis, i.e. every position p with b*B - 1/2 <= p < b*B + B + 1/2; the count stops
    // kEmptyEdgeMargin voxels short of that region's edge, far more than the ~1e-6 voxel by which
    // marched positions can stray from the line.
    // The position and direction come as run_inside takes them: int[3] and V3f, or on the host SSE lanes.
    template <class Base, class Vec>
    BVH_HDI_SAMPLE int64_t empty_run(const TrilinearCell& c, Base base, Vec rel, Vec d, float dt, int64_t cap) const {
        return run_inside(brick_for_run(c, base), -0.5f, 0.5f, kEmptyEdgeMargin, base, rel, d, dt, cap);
    }

    // For a sample whose cell c maps to a non-empty brick b: about how many of the next samples
    // map to b as well (cells b*B - 1 .. b*B + B - 2, positions b*B - 1/2 <= p < b*B + B - 1/2),
    // so that they are taken without testing their brick. Taking a sample is always exact, so
    // the count need not be conservative: an overshoot only samples a little into the next brick.
    template <class Base, class Vec>
    BVH_HDI_SAMPLE int64_t full_run(const TrilinearCell& c, Base base, Vec rel, Vec d, float dt, int64_t cap) const {
        return run_inside(brick_for_run(c, base), -0.5f, -0.5f, 0.0f, base, rel, d, dt, cap);
    }

    // Brick of cell c in the form run_inside takes with a position of type Base: int[3] with
    // int[3], SSE lanes with SSE lanes (brick_lanes, the same values).
    struct BrickCoords {
        int b[3];
        BVH_HDI_SAMPLE operator const int*() const { return b; }
    };
    template <class Base>
    BVH_HDI_SAMPLE auto brick_for_run(const TrilinearCell& c, Base) const {
#if BVH_HOST_SIMD
        if constexpr (std::is_same<Base, __m128i>::value)
            return brick_lanes(c.ijk);
        else
#endif
        {
            BrickCoords r;
            brick_of(c, r.b);
            return r;
        }
    }

    // True if this tree has a bitmap and a leaf of `count` bricks with voxel box [lo, hi] (on
    // the brick grid) holds empty bricks, so that its samples are worth filtering.
    BVH_HDI bool filters(const float lo[3], const float hi[3], int64_t count) const {
        if (!words) return false;
        // brick_range and brick_range_volume by shifts, in one loop: calling them cost the 3-block
        // CUDA binary kernel 8 bytes of spill stores (ptxas, sm_90).
        int64_t bricks = 1;
        for (int a = 0; a < 3; ++a) {
            int l = static_cast<int>(lo[a]) >> log2_b;
            int h = (static_cast<int>(hi[a]) + (1 << log2_b) - 1) >> log2_b;
            bricks *= h - l;
        }
        return bricks > count;
    }
};

// The sample filter of the naive marcher: the same brick test, as VTK's fixed-point ray caster
// tests its block flags at every sample position (vtkFixedPointVolumeRayCastHelper.h,
// VTKKWRCHelper_SpaceLeapCheck), but every sample position counts as visited: those of an empty
// brick are counted, neither interpolated nor classified, a run of them at once where they
// certainly share the brick's alpha-0 region, so counts and images are those of testing each.
struct VisitEmpty : BrickOccupancy {
    static constexpr bool kJumps = false;
};

// The sample filter of exact leaves: every sample is taken, no brick is tested.
struct KeepAll {
    static constexpr bool kFilters = false;
    static constexpr bool kJumps = false;
};

// Word w of the occupancy bitmap of a volume's range-mode classification: bit b set where
// brick 32*w + b may give a sample alpha > 0 (TFTable::any_alpha over its range, brick + apron),
// which is rule 5's guarantee for the bricks left clear. One thread per word, no atomics.
struct OccupancyOfRanges {
    const BrickRange* ranges;
    TFTable tf;
    int64_t bricks;
    uint32_t* words;

    BVH_HD void operator()(int64_t w) const {
        uint32_t bits = 0;
        int64_t first = w * 32;
        int n = static_cast<int>(min_of<int64_t>(32, bricks - first));
        for (int b = 0; b < n; ++b) {
            if (tf.any_alpha(ranges[first + b].vmin, ranges[first + b].vmax)) bits |= 1u << b;
        }
        words[w] = bits;
    }
};

// log2 of a power-of-two brick edge.
BVH_HDI int log2_pow2(int b) {
    int l = 0;
    while ((1 << l) < b) ++l;
    return l;
}

// Sets the bit of the brick of prim i (one thread per non-empty brick; words zero on entry).
struct MarkOccupied {
    const int32_t* brick_ids;  // linear brick id per prim
    uint32_t* words;

    BVH_HD void operator()(int i) const {
        int64_t id = brick_ids[i];
        cuda::atomic_ref<uint32_t, cuda::thread_scope_device> word(words[id >> 5]);
        word.fetch_or(1u << (id & 31), cuda::memory_order_relaxed);
    }
};

}  // namespace bvh
