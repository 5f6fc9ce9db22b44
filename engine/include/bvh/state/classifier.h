// classifier.h — the classification stage's state: one flag byte per brick from the last
// classification, the device table of the last classification transfer function, and on the
// cpu backend the slab thresholds and NaN scan derived from them (classify.cu).
#pragma once

#include <thrust/device_vector.h>

#include <cstdint>
#include <memory>

#include "bvh/api.h"
#include "bvh/backend/device_support.h"
#include "bvh/core/platform.h"
#include "bvh/core/transfer_function.h"
#include "bvh/state/device_tf.h"
#include "bvh/state/device_volume.h"

#if !defined(__CUDACC__)
#include "bvh/cpu/cpu_classify.h"
#endif

namespace bvh {
namespace BVH_NS {

#if !defined(__CUDACC__)
// CPU classification thresholds (cpu_classify.h) of one mode, for transfer function version tf_version.
struct CpuThresholdCache {
    uint64_t tf_version = 0;
    ValueThresholds t;
};
#endif

// Classifies the bricks of a DeviceVolume into `flags`, keeping what it derives from the
// transfer function while that is unchanged.
struct Classifier : ScratchPolicies {
    thrust::device_vector<uint8_t> flags;  // one byte per brick, non-zero: non-empty
    // Device copy of the last classification transfer function, reused while it is unchanged.
    TransferFunctionData tf_host;
    std::unique_ptr<DeviceTF> tf_device;
    uint64_t tf_version = 0;  // bumped when tf_device is replaced (caches derived from it compare it)
#if !defined(__CUDACC__)
    CpuThresholdCache cpu_thresholds[2];  // [paper, vote]
    int nan_state = -1;                   // float volumes: -1 unknown, 0 no NaN, 1 some NaN
#endif

    // A classifier of `bricks` bricks drawing temporaries from `s`.
    Classifier(ScratchAllocator& s, int64_t bricks) : ScratchPolicies{s}, flags(bricks) {}

    // Raw (classification) transfer function on the device, uploaded only when it changed.
    const TFTable& classification_tf(const TransferFunctionData& tf);

    // Fills `flags` for volume `v` by the given mode and path (the per-brick functors are the
    // reference the other paths are tested against).
    void classify(const DeviceVolume& v, const TFTable& tf, ClassifyMode mode,
                  ClassifyPath path = ClassifyPath::fastest);

    // classify() under host transfer function `tf` (uploaded when it changed); returns the
    // classification time in ms (phase classify, the upload excluded).
    double classify_timed(const DeviceVolume& v, const TransferFunctionData& tf, ClassifyMode mode,
                          ClassifyPath path = ClassifyPath::fastest);
};

}  // namespace BVH_NS
}  // namespace bvh
