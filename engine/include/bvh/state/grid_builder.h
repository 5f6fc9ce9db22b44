// grid_builder.h — the cell-grid stage: a built grid's storage (GridCore::Impl) and the
// builder's scratch (grid.cu).
#pragma once

#include <thrust/device_vector.h>

#include <cstdint>

#include "bvh/api.h"

namespace bvh {
namespace BVH_NS {

// The cell bytes of one grid and the radius they are capped at.
struct GridCore::Impl {
    thrust::device_vector<uint8_t> cells;
    int max_radius = 1;
};

// The cell-grid builder of one volume: the distance-field passes' second buffer (grown, never
// shrunk).
struct GridBuilder {
    thrust::device_vector<uint8_t> distance_scratch;
};

}  // namespace BVH_NS
}  // namespace bvh
