// ceilings.cu — the two reference speeds the GPU targets are measured against, in the same
// run: device-to-device copy bandwidth (bytes read + written per second) and a bare radix
// sort of n 32-bit key/value pairs (CUB on CUDA, the build's build_cpu.h on the CPU).
#include <thrust/for_each.h>
#include <thrust/iterator/counting_iterator.h>
#include <thrust/sort.h>

#include <algorithm>
#include <vector>

#include "bvh/backend/omp_levels.h"
#include "bvh/core_impl.h"

#if defined(__CUDACC__)
#include <cub/device/device_radix_sort.cuh>
#else
#include "bvh/cpu/build_cpu.h"
#endif

namespace bvh {
namespace BVH_NS {

// Fills keys with a hash of the index (splitmix-style) and values with the index.
struct HashFill {
    uint32_t* keys;
    int32_t* values;
    uint32_t seed;
    BVH_HD void operator()(int64_t i) const {
        uint64_t z = static_cast<uint64_t>(i) + 0x9E3779B97F4A7C15ull * (seed + 1);
        z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
        z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
        keys[i] = static_cast<uint32_t>(z ^ (z >> 31));
        values[i] = static_cast<int32_t>(i);
    }
};

static double median(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v.empty() ? 0.0 : v[v.size() / 2];
}

double copy_bandwidth_gbs(int64_t bytes, int repeats) {
    thrust::device_vector<uint8_t> src(bytes, 1), dst(bytes, 0);
    PhaseTimer timer;
    std::vector<double> ms;
    for (int r = 0; r <= repeats; ++r) {
        timer.start();
#if defined(__CUDACC__)
        cuda_check(cudaMemcpyAsync(raw(dst), raw(src), bytes, cudaMemcpyDeviceToDevice), "copy");
#else
        const uint8_t* s = raw(src);
        uint8_t* d = raw(dst);
        int64_t chunk = 1 << 22, chunks = (bytes + chunk - 1) / chunk;
#pragma omp parallel for schedule(static)
        for (int64_t c = 0; c < chunks; ++c)
            std::copy(s + c * chunk, s + std::min(bytes, (c + 1) * chunk), d + c * chunk);
#endif
        double t = timer.stop();
        if (r > 0) ms.push_back(t);
    }
    return 2.0 * static_cast<double>(bytes) / (median(ms) * 1e6);
}

double sort_pairs_ms(int64_t n, int repeats) {
    thrust::device_vector<uint32_t> keys(n), keys_alt(n);
    thrust::device_vector<int32_t> values(n), values_alt(n);
    PhaseTimer timer;
    std::vector<double> ms;
    ScratchAllocator scratch;
    SingleLevelOpenMP single_level;
    for (int r = 0; r <= repeats; ++r) {
        thrust::for_each(thrust::device, thrust::counting_iterator<int64_t>(0), thrust::counting_iterator<int64_t>(n),
                         HashFill{raw(keys), raw(values), static_cast<uint32_t>(r)});
        timer.start();
#if defined(__CUDACC__)
        cub::DoubleBuffer<uint32_t> k(raw(keys), raw(keys_alt));
        cub::DoubleBuffer<int32_t> v(raw(values), raw(values_alt));
        size_t bytes = 0;
        cuda_check(cub::DeviceRadixSort::SortPairs(nullptr, bytes, k, v, static_cast<int>(n)), "sort (size)");
        char* temp = scratch.allocate(static_cast<std::ptrdiff_t>(bytes));
        cudaError_t e = cub::DeviceRadixSort::SortPairs(temp, bytes, k, v, static_cast<int>(n));
        scratch.deallocate(temp, bytes);
        cuda_check(e, "sort");
#else
        radix_sort_pairs_cpu(raw(keys), raw(values), raw(keys_alt), raw(values_alt), n, 32);
#endif
        double t = timer.stop();
        if (r > 0) ms.push_back(t);
    }
    return median(ms);
}

}  // namespace BVH_NS
}  // namespace bvh
