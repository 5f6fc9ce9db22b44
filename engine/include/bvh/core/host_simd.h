// host_simd.h — SSE2 forms of the per-sample arithmetic for the CPU backend: the trilinear
// blend of a cell's eight values and the RGBA blend of two table entries, four lanes at a time.
//
// Each lane performs the very IEEE single-precision operations of the shared scalar code
// (a + f*(b - a), no contraction: the build sets -ffp-contract=off), so results are equal bit
// for bit; tests/engine/test_host_simd.py compiles both forms and compares them. SSE2 is part of
// every x86-64 CPU, so no -march flag or run-time dispatch is needed. Elsewhere (CUDA, or a host
// without SSE2) BVH_HOST_SIMD is 0 and the shared code runs.
#pragma once

#include <cstring>

#include "bvh/core/platform.h"

#if !defined(__CUDACC__) && defined(__SSE2__)
#define BVH_HOST_SIMD 1
#include <emmintrin.h>
#else
#define BVH_HOST_SIMD 0
#endif

#if BVH_HOST_SIMD
namespace bvh {
namespace simd {

// The eight values of a cell as two vectors: lo = values at x (y, z = 00, 10, 01, 11), hi = at x+1.
struct CellPairs {
    __m128 lo, hi;
};

// a + f*(b - a) per lane: the scalar lerp's operations.
inline __attribute__((always_inline)) __m128 lerp4(__m128 a, __m128 b, __m128 f) {
    return _mm_add_ps(a, _mm_mul_ps(f, _mm_sub_ps(b, a)));
}

// Cell pairs from the values v[dx + 2*dy + 4*dz] held as two vectors (dz = 0 and dz = 1).
inline __attribute__((always_inline)) CellPairs pairs_of(__m128 z0, __m128 z1) {
    return {_mm_shuffle_ps(z0, z1, _MM_SHUFFLE(2, 0, 2, 0)), _mm_shuffle_ps(z0, z1, _MM_SHUFFLE(3, 1, 3, 1))};
}

// Cell pairs of an interior cell of a uint8 volume at p (strides sy, sz): four 16-bit loads of
// the x-adjacent byte pairs, widened to floats.
inline __attribute__((always_inline)) CellPairs load_pairs(const uint8_t* p, size_t sy, size_t sz) {
    uint16_t w0, w1, w2, w3;
    std::memcpy(&w0, p, 2);
    std::memcpy(&w1, p + sy, 2);
    std::memcpy(&w2, p + sz, 2);
    std::memcpy(&w3, p + sz + sy, 2);
    __m128i bytes = _mm_cvtsi32_si128(static_cast<int>(w0 | (static_cast<uint32_t>(w1) << 16)));
    bytes = _mm_insert_epi16(bytes, w2, 2);
    bytes = _mm_insert_epi16(bytes, w3, 3);
    __m128i zero = _mm_setzero_si128();
    __m128i words = _mm_unpacklo_epi8(bytes, zero);
    __m128 z0 = _mm_cvtepi32_ps(_mm_unpacklo_epi16(words, zero));
    __m128 z1 = _mm_cvtepi32_ps(_mm_unpackhi_epi16(words, zero));
    return pairs_of(z0, z1);
}

// Cell pairs of eight values already converted to float, v[dx + 2*dy + 4*dz].
inline __attribute__((always_inline)) CellPairs load_pairs(const float v[8]) {
    return pairs_of(_mm_loadu_ps(v), _mm_loadu_ps(v + 4));
}

// floor(u) per lane as ints (finite |u| < 2^31) and the fractions u - floor(u): the scalar
// floor_to_int (platform.h) and the fraction VoxelGrid::cell takes, lane by lane.
inline __attribute__((always_inline)) void floor_parts(__m128 u, __m128i& fl, __m128& frac) {
    __m128i t = _mm_cvttps_epi32(u);
    __m128 below = _mm_cmplt_ps(u, _mm_cvtepi32_ps(t));  // truncation rounded a negative non-integer up
    fl = _mm_add_epi32(t, _mm_castps_si128(below));      // all-ones lanes are -1
    frac = _mm_sub_ps(u, _mm_cvtepi32_ps(fl));
}

// Trilinear blend of cell pairs q with weights w (lanes x, y, z): x on four lanes, y on two,
// z on one, in the scalar order.
inline __attribute__((always_inline)) float trilinear(const CellPairs& q, __m128 w) {
    __m128 x = lerp4(q.lo, q.hi, _mm_shuffle_ps(w, w, _MM_SHUFFLE(0, 0, 0, 0)));  // c00, c10, c01, c11
    __m128 a = _mm_shuffle_ps(x, x, _MM_SHUFFLE(2, 2, 2, 0));                     // c00, c01
    __m128 b = _mm_shuffle_ps(x, x, _MM_SHUFFLE(3, 3, 3, 1));                     // c10, c11
    __m128 y = lerp4(a, b, _mm_shuffle_ps(w, w, _MM_SHUFFLE(1, 1, 1, 1)));        // c0, c1
    __m128 c1 = _mm_shuffle_ps(y, y, _MM_SHUFFLE(1, 1, 1, 1));
    __m128 fz = _mm_shuffle_ps(w, w, _MM_SHUFFLE(2, 2, 2, 2));
    return _mm_cvtss_f32(_mm_add_ss(y, _mm_mul_ss(fz, _mm_sub_ss(c1, y))));
}

}  // namespace simd
}  // namespace bvh
#endif
