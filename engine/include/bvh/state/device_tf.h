// device_tf.h — a transfer function's tables on the backend (volume.cu builds them): the raw
// table the classifier keeps, or the opacity-corrected one of a render.
#pragma once

#include <thrust/device_vector.h>

#include <cstdint>

#include "bvh/api.h"
#include "bvh/backend/device_support.h"
#include "bvh/core/transfer_function.h"

namespace bvh {
namespace BVH_NS {

// Device copy of a transfer function: table (raw or opacity-corrected) and alpha prefix.
struct DeviceTF {
    thrust::device_vector<Rgba> rgba;
    thrust::device_vector<int32_t> nonzero;
    TFTable view;

    // step <= 0: raw table (classification); step > 0: opacity-corrected for that step.
    DeviceTF(const TransferFunctionData& tf, float step);
};

}  // namespace BVH_NS
}  // namespace bvh
