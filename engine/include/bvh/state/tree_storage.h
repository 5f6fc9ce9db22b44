// tree_storage.h — a built tree's storage on the backend (TreeCore::Impl), and the pool that
// hands a released tree's storage to the next build of its volume.
#pragma once

#include <thrust/device_vector.h>

#include <cstdint>
#include <memory>
#include <mutex>

#include "bvh/api.h"
#include "bvh/core/records.h"

namespace bvh {
namespace BVH_NS {

// Nodes, prims, brick ids and world boxes of one tree, and its wide nodes when it has them.
struct TreeCore::Impl {
    thrust::device_vector<Node> nodes;
    thrust::device_vector<int32_t> prims;
    thrust::device_vector<int32_t> brick_ids;
    thrust::device_vector<float> world;
    // Wide trees (width 4 or 8): the traversed nodes, collapsed from `nodes`.
    int width = 2;
    thrust::device_vector<WideNode<4>> wide4;
    thrust::device_vector<WideNode<8>> wide8;
    thrust::device_vector<WideLeaf> wide_leaves;  // width per wide node
    // Trees whose leaves may hold empty bricks (merged with min_fill < 1, cost leaves): one bit
    // per brick of the volume, set for the tree's bricks (brick_occupancy.h); empty otherwise.
    thrust::device_vector<uint32_t> occupancy;
};

// Storage of a released built tree, handed to the next build of its volume, so that a rebuild
// neither allocates nor first-touches new tree memory (page faults cost more than the build
// on the CPU); at most one spare is kept.
struct TreeStoragePool {
    std::mutex mutex;
    std::unique_ptr<TreeCore::Impl> spare;
};

}  // namespace BVH_NS
}  // namespace bvh
