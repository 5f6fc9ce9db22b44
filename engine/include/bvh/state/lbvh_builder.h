// lbvh_builder.h — the build stage's state: the LBVH (and PLOC) builder's reused buffers, the
// pool of released tree storage and the rebuild cache, the engine's only one (build.cu,
// shape.cu).
#pragma once

#include <thrust/device_vector.h>

#include <cstdint>
#include <memory>

#include "bvh/api.h"
#include "bvh/backend/device_support.h"
#include "bvh/build/karras.h"
#include "bvh/core/bricks.h"
#include "bvh/core/records.h"
#include "bvh/state/tree_storage.h"

namespace bvh {
namespace BVH_NS {

// One rebuild-cache slot: the classification and shape a tree was built from.
struct BuildCacheEntry {
    thrust::device_vector<uint8_t> flags;
    std::shared_ptr<TreeCore> tree;
    ShapeOptions shape;
};

// The rebuild cache: per classification mode and refit variant, the last tree built with
// use_cache, returned again while the classification flags and the shape are unchanged.
// Python keeps no cache of its own: a cache hit returns the same TreeCore object.
struct RebuildCache {
    BuildCacheEntry slots[3][2];  // [ClassifyMode][RefitMode]

    // The slot of one mode and refit variant.
    BuildCacheEntry& slot(ClassifyMode mode, RefitMode refit) {
        return slots[static_cast<int>(mode)][static_cast<int>(refit)];
    }
    // Forgets every kept tree.
    void clear() {
        for (auto& row : slots)
            for (auto& e : row) e = BuildCacheEntry{};
    }
};

// The LBVH and PLOC builder of one volume: buffers reused from build to build (grown, never
// shrunk), the tree storage pool and the rebuild cache.
struct LbvhBuilder : ScratchPolicies {
    thrust::device_vector<uint32_t> keys32;
    thrust::device_vector<uint64_t> keys64;
    thrust::device_vector<int32_t> order, parent, arrivals;
    thrust::device_vector<int32_t> split_work;  // CPU: karras_split_cpu's stack and tables (build_cpu.h)
    thrust::device_vector<int32_t> compacted;   // CUDA compaction output, one slot per brick
    // Tree shaping scratch (shape.cu).
    thrust::device_vector<LeafRange> leaf_ranges;
    thrust::device_vector<uint8_t> shape_leafy;
    thrust::device_vector<float> shape_cost;
    thrust::device_vector<int32_t> shape_arrivals;
    thrust::device_vector<int32_t> shape_src, shape_counts, shape_scan, shape_members;
    thrust::device_vector<Node> shape_nodes;  // outputs, copied to the tree at their final size
    thrust::device_vector<WideNode<4>> shape_wide4;
    thrust::device_vector<WideNode<8>> shape_wide8;
    thrust::device_vector<WideLeaf> shape_wide_leaves;
    // PLOC clustering buffers (build.cu, ploc.h): cluster lists, nearest neighbours, the two
    // survivor counts an iteration reads and writes, packed per-cluster and per-tile counts.
    thrust::device_vector<int32_t> ploc_clusters, ploc_next, ploc_nn, ploc_count;
    thrust::device_vector<uint64_t> ploc_flags, ploc_sums;  // PlocCount (ploc.h)
    std::shared_ptr<TreeStoragePool> tree_pool = std::make_shared<TreeStoragePool>();
    RebuildCache cache;

    // A builder drawing Thrust temporaries from `s`.
    explicit LbvhBuilder(ScratchAllocator& s) : ScratchPolicies{s} {}

    // Derives the shaped tree (merged leaves, level order, wide nodes) from the binary LBVH in
    // `tree` (Karras layout, boxes refit, leaf ranges in `leaf_ranges`, parents in `parent`)
    // over the bricks of `grid`; shape.cu.
    void shape_tree(TreeCore::Impl& tree, int n, const BrickGrid& grid, const ShapeOptions& shape);
};

}  // namespace BVH_NS
}  // namespace bvh
