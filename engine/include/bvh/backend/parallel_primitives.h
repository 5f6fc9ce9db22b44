// parallel_primitives.h — the backend primitives the builders run on (build.cu, shape.cu,
// classify.cu), one entry point each, as Embree's common/algorithms/parallel_{for,sort,reduce}.h
// serve its builders: a parallel loop over indices, a radix sort of (key, value) pairs, the
// compaction of brick flags into ids, and growing a reused buffer. CUDA runs Thrust and CUB; the
// cpu backend runs its own OpenMP passes (cpu/build_cpu.h) where Thrust's generic algorithms (one
// fork/join per call) cost more than the work. Included only from .cu files.
#pragma once

#include <thrust/copy.h>
#include <thrust/device_vector.h>
#include <thrust/for_each.h>
#include <thrust/iterator/counting_iterator.h>

#include <cstddef>
#include <cstdint>
#include <utility>

#include "bvh/backend/device_support.h"
#include "bvh/backend/omp_levels.h"
#include "bvh/core/platform.h"

#if defined(__CUDACC__)
#include <cub/device/device_radix_sort.cuh>
#else
#include "bvh/cpu/build_cpu.h"
#endif

namespace bvh {
namespace BVH_NS {

// Predicate of a classification flag (one byte per brick): the brick is non-empty.
struct FlagIsSet {
    BVH_HD bool operator()(uint8_t f) const { return f != 0; }
};

// Grows v to at least n elements (a reused buffer never shrinks).
template <class T>
void grow(thrust::device_vector<T>& v, size_t n) {
    if (v.size() < n) v.resize(n);
}

// Calls f(i) for i in [0, n): Thrust (asynchronous) on CUDA, one OpenMP loop on the CPU.
template <class F>
void for_each_index(ScratchPolicies& s, int64_t n, const F& f) {
#if defined(__CUDACC__)
    thrust::for_each(s.async_policy(), thrust::counting_iterator<int64_t>(0), thrust::counting_iterator<int64_t>(n), f);
#else
    (void)s;
    for_n_cpu(n, f);
#endif
}

// Sorts (keys, values) by key over bits [0, end_bit) after fill(i) wrote pair i (the keys are
// unique: Morton codes of distinct bricks); both buffers hold 2n elements, and the sorted pairs
// are returned where they are (the first or the second halves). CUDA: CUB radix sort over the
// used bits only (fill ran before); CPU (build_cpu.h): a rank sort in a bitmap of the key space
// where it is dense, else the OpenMP LSD radix sort over the same bits, either running fill in
// its first pass.
template <class Key, class Fill>
std::pair<Key*, int32_t*> sort_pairs(ScratchPolicies& s, Key* keys, int32_t* values, int n, int end_bit,
                                     const Fill& fill) {
#if defined(__CUDACC__)
    (void)fill;
    cub::DoubleBuffer<Key> k(keys, keys + n);
    cub::DoubleBuffer<int32_t> v(values, values + n);
    size_t bytes = 0;
    cuda_check(cub::DeviceRadixSort::SortPairs(nullptr, bytes, k, v, n, 0, end_bit), "radix sort (size)");
    char* temp = s.scratch.allocate(static_cast<std::ptrdiff_t>(bytes));
    cudaError_t e = cub::DeviceRadixSort::SortPairs(temp, bytes, k, v, n, 0, end_bit);
    s.scratch.deallocate(temp, bytes);
    cuda_check(e, "radix sort");
    return {k.Current(), v.Current()};
#else
    (void)s;
    SingleLevelOpenMP single_level;
    if (rank_sort_fits(n, end_bit)) return rank_sort_unique_cpu(keys, values, keys + n, values + n, n, end_bit, fill);
    return radix_sort_pairs_cpu(keys, values, keys + n, values + n, n, end_bit, fill);
#endif
}

// Writes the linear ids of the bricks whose flag is set, ascending, into `ids` (resized to their
// number); returns how many. CUDA selects them into `buffer` (grown to flags.size()) and copies
// them; the CPU (build_cpu.h) writes them into `ids` in place and leaves `buffer` alone.
inline int64_t compact_flags(ScratchPolicies& s, const thrust::device_vector<uint8_t>& flags,
                             thrust::device_vector<int32_t>& buffer, thrust::device_vector<int32_t>& ids) {
#if defined(__CUDACC__)
    grow(buffer, flags.size());
    auto first = thrust::counting_iterator<int32_t>(0);
    auto end = thrust::copy_if(s.policy(), first, first + static_cast<int32_t>(flags.size()), flags.begin(),
                               buffer.begin(), FlagIsSet{});
    int64_t n = static_cast<int64_t>(end - buffer.begin());
    ids.assign(buffer.begin(), buffer.begin() + n);
    return n;
#else
    (void)s;
    (void)buffer;
    return compact_flags_cpu(raw(flags), static_cast<int64_t>(flags.size()), [&](int64_t total) {
        ids.resize(total);
        return raw(ids);
    });
#endif
}

}  // namespace BVH_NS
}  // namespace bvh
