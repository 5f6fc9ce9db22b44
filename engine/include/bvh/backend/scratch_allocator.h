// scratch_allocator.h — a caching allocator for Thrust's temporary storage (sort, select,
// reduce), so that repeated builds and renders reuse device memory instead of paying a
// cudaMalloc/cudaFree per algorithm call. Passed as `thrust::device(allocator)`.
// Thread-safe: Thrust's OpenMP backend allocates from inside parallel regions (its sort).
// Host-side code, included from .cu files only.
#pragma once

#include <cstddef>
#include <cstdlib>
#include <map>
#include <mutex>
#include <new>
#include <stdexcept>
#include <string>

#if defined(__CUDACC__)
#include <cuda_runtime.h>
#endif

namespace bvh {

// Keeps freed blocks by size and hands the smallest fitting one out again.
class ScratchAllocator {
public:
    using value_type = char;

    ScratchAllocator() = default;
    ScratchAllocator(const ScratchAllocator&) = delete;
    ScratchAllocator& operator=(const ScratchAllocator&) = delete;
    ~ScratchAllocator() { release(); }

    char* allocate(std::ptrdiff_t n) {
        std::lock_guard<std::mutex> lock(mutex_);
        size_t bytes = static_cast<size_t>(n);
        auto it = free_.lower_bound(bytes);
        if (it != free_.end()) {
            char* p = it->second;
            size_t size = it->first;
            free_.erase(it);
            used_[p] = size;
            return p;
        }
        char* p = raw_alloc(bytes);
        used_[p] = bytes;
        return p;
    }

    void deallocate(char* p, size_t) {
        std::lock_guard<std::mutex> lock(mutex_);
        auto it = used_.find(p);
        if (it == used_.end()) throw std::logic_error("ScratchAllocator: unknown block");
        free_.emplace(it->second, p);
        used_.erase(it);
    }

    // Returns every cached block to the system (blocks in use stay).
    void release() {
        std::lock_guard<std::mutex> lock(mutex_);
        for (auto& kv : free_) raw_free(kv.second);
        free_.clear();
    }

private:
    static char* raw_alloc(size_t bytes) {
        void* p = nullptr;
#if defined(__CUDACC__)
        cudaError_t e = cudaMalloc(&p, bytes == 0 ? 1 : bytes);
        if (e != cudaSuccess) {
            cudaGetLastError();
            throw std::bad_alloc();
        }
#else
        p = std::malloc(bytes == 0 ? 1 : bytes);
        if (!p) throw std::bad_alloc();
#endif
        return static_cast<char*>(p);
    }

    static void raw_free(char* p) {
#if defined(__CUDACC__)
        cudaFree(p);
#else
        std::free(p);
#endif
    }

    std::mutex mutex_;
    std::multimap<size_t, char*> free_;
    std::map<char*, size_t> used_;
};

}  // namespace bvh
