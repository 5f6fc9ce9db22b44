// device_support.h — what every stage's state uses on one backend: raw pointers of Thrust
// vectors, CUDA error checks, the phase timer and the Thrust policies over the shared scratch
// allocator. Included only from .cu files (through core_impl.h).
#pragma once

#include <thrust/device_vector.h>
#include <thrust/execution_policy.h>
#include <thrust/host_vector.h>

#include <chrono>
#include <stdexcept>
#include <string>

#include "bvh/backend/scratch_allocator.h"
#include "bvh/core/platform.h"

#if defined(__CUDACC__)
#include <cuda_runtime.h>
#endif

namespace bvh {
namespace BVH_NS {

// Raw pointer to the elements of a Thrust vector.
template <class T>
T* raw(thrust::device_vector<T>& v) {
    return thrust::raw_pointer_cast(v.data());
}
// Raw pointer to the elements of a const Thrust vector.
template <class T>
const T* raw(const thrust::device_vector<T>& v) {
    return thrust::raw_pointer_cast(v.data());
}

#if defined(__CUDACC__)
// Throws std::runtime_error naming `what` when a CUDA call failed.
inline void cuda_check(cudaError_t e, const char* what) {
    if (e != cudaSuccess) throw std::runtime_error(std::string(what) + ": " + cudaGetErrorString(e));
}
#endif

// Wall time of one pipeline phase: device events on CUDA, steady clock on the CPU.
class PhaseTimer {
public:
    PhaseTimer() {
#if defined(__CUDACC__)
        cuda_check(cudaEventCreate(&a_), "cudaEventCreate");
        cuda_check(cudaEventCreate(&b_), "cudaEventCreate");
#endif
    }
    ~PhaseTimer() {
#if defined(__CUDACC__)
        cudaEventDestroy(a_);
        cudaEventDestroy(b_);
#endif
    }
    PhaseTimer(const PhaseTimer&) = delete;
    PhaseTimer& operator=(const PhaseTimer&) = delete;

    void start() {
#if defined(__CUDACC__)
        cuda_check(cudaEventRecord(a_), "cudaEventRecord");
#else
        t0_ = std::chrono::steady_clock::now();
#endif
    }
    // Milliseconds since start(); waits for the device.
    double stop() {
#if defined(__CUDACC__)
        cuda_check(cudaEventRecord(b_), "cudaEventRecord");
        cuda_check(cudaEventSynchronize(b_), "cudaEventSynchronize");
        cuda_check(cudaGetLastError(), "kernel");
        float ms = 0.0f;
        cuda_check(cudaEventElapsedTime(&ms, a_, b_), "cudaEventElapsedTime");
        return ms;
#else
        return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0_).count();
#endif
    }

private:
#if defined(__CUDACC__)
    cudaEvent_t a_, b_;
#else
    std::chrono::steady_clock::time_point t0_;
#endif
};

// Thrust policies whose temporaries come from one scratch allocator, shared by the stages of a
// volume (each stage that runs Thrust algorithms derives from this).
struct ScratchPolicies {
    ScratchAllocator& scratch;

    // Execution policy whose temporaries come from `scratch`.
    auto policy() { return thrust::device(scratch); }

    // Like policy(), but on CUDA an algorithm returns without waiting for its kernels (stream
    // order still holds; phase timers and copies to the host synchronise). Saves a device
    // round trip per launch in the build.
#if defined(__CUDACC__)
    auto async_policy() { return thrust::cuda::par_nosync(scratch); }
#else
    auto async_policy() { return thrust::device(scratch); }
#endif
};

}  // namespace BVH_NS
}  // namespace bvh
