// platform.h — the one place that knows whether a translation unit is built for CUDA or
// for the Thrust CPU (OpenMP) backend: host/device qualifiers, the backend namespace and
// a few portable intrinsics.
#pragma once

#include <cmath>
#include <cstdint>
#include <type_traits>

#if defined(__CUDACC__)
#define BVH_HD __host__ __device__
#else
#define BVH_HD
#endif

// Host/device inline function qualifier used by every shared functor and helper.
#define BVH_HDI BVH_HD inline

// The same for the per-sample functions (interpolation, table lookup, compositing, the empty-brick
// test): the host compiler must inline them too (GCC at -O3 called interpolate and lookup out of
// line from the marching loop). nvcc inlines device functions of this size on its own.
#if defined(__CUDACC__)
#define BVH_HDI_SAMPLE BVH_HDI
#else
#define BVH_HDI_SAMPLE inline __attribute__((always_inline))
#endif

// Full unrolling of a fixed-count loop on CUDA (keeps small arrays in registers).
#if defined(__CUDACC__)
#define BVH_UNROLL _Pragma("unroll")
#else
#define BVH_UNROLL
#endif

// A condition that is rarely true, for the host compiler's block layout (the marching loop's
// interpolation of a sample the cell map does not clear: 6 % of them on n-body 256^3 sparse).
#if defined(__GNUC__) || defined(__clang__)
#define BVH_UNLIKELY(c) __builtin_expect(!!(c), 0)
#else
#define BVH_UNLIKELY(c) (c)
#endif

// Each backend gets its own namespace so the cpu and cuda extension modules never share a
// C++ type name (nanobind registers types by their typeid).
#if defined(BVH_BACKEND_CUDA)
#define BVH_NS cuda_backend
#define BVH_BACKEND_NAME "cuda"
#else
#define BVH_NS cpu_backend
#define BVH_BACKEND_NAME "cpu"
#endif

namespace bvh {

// Index of the lowest set bit of a non-zero 32-bit word.
BVH_HDI int ctz32(uint32_t x) {
#if defined(__CUDA_ARCH__)
    return __ffs(static_cast<int>(x)) - 1;
#else
    return __builtin_ctz(x);
#endif
}

// Number of set bits of a 32-bit word.
BVH_HDI int popc32(uint32_t x) {
#if defined(__CUDA_ARCH__)
    return __popc(x);
#else
    return __builtin_popcount(x);
#endif
}

// Count of leading zero bits of a 32-bit key (32 for zero).
BVH_HDI int clz_key(uint32_t x) {
#if defined(__CUDA_ARCH__)
    return __clz(x);
#else
    return x ? __builtin_clz(x) : 32;
#endif
}

// Count of leading zero bits of a 64-bit key (64 for zero).
BVH_HDI int clz_key(uint64_t x) {
#if defined(__CUDA_ARCH__)
    return __clzll(static_cast<long long>(x));
#else
    return x ? __builtin_clzll(x) : 64;
#endif
}

template <class T>
BVH_HDI T min_of(T a, T b) {
    return b < a ? b : a;
}

template <class T>
BVH_HDI T max_of(T a, T b) {
    return a < b ? b : a;
}

template <class T>
BVH_HDI T clamp_to(T v, T lo, T hi) {
    return v < lo ? lo : (hi < v ? hi : v);
}

// floor(x) as an int, for a finite float or double |x| < 2^31: equal to static_cast<int>(floor(x)),
// and for a float static_cast<float>(floor_to_int(x)) == floorf(x) bit for bit except at x = -0
// (+0, not -0; VoxelGrid::cell floors rel - 0.5f, which is never -0). On the host it is a
// truncation and a compare (no SSE4.1 roundss or roundsd without -march: GCC's inline floorf
// branches and floor is a library call); on CUDA floor is one instruction.
template <class F>
BVH_HDI int floor_to_int(F x) {
    static_assert(std::is_floating_point<F>::value, "floor_to_int takes a float or a double");
#if defined(__CUDA_ARCH__)
    if constexpr (std::is_same<F, float>::value)
        return static_cast<int>(floorf(x));
    else
        return static_cast<int>(floor(x));
#else
    int i = static_cast<int>(x);
    return i - (x < static_cast<F>(i) ? 1 : 0);
#endif
}

}  // namespace bvh
