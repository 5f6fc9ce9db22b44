// shape.cu — the tree-shaping phase of build_lbvh: merged leaves, depth-first binary order and
// wide nodes derived from the binary LBVH (shape.h). Binary shapes take two passes and a scan;
// wide shapes go level by level, each level two parallel passes and an inclusive scan whose last
// element (the next level's size) is the only value read back per level.
#include <thrust/fill.h>
#include <thrust/for_each.h>
#include <thrust/iterator/counting_iterator.h>
#include <thrust/scan.h>

#include "bvh/backend/parallel_primitives.h"
#include "bvh/build/shape.h"
#include "bvh/core_impl.h"
#include "bvh/render/brick_occupancy.h"
#include "bvh/render/path_cost.h"

#include <utility>
#include <vector>

namespace bvh {
namespace BVH_NS {

// One level: select, scan, link under `policy`; returns the next level's size. On the CPU the
// scan runs on the calling thread (a level's few thousand counts take microseconds).
template <class Policy, class Select, class Link>
static int32_t shape_level(Policy policy, LbvhBuilder& s, int m, Select& select, Link& link) {
    thrust::for_each(policy, thrust::counting_iterator<int>(0), thrust::counting_iterator<int>(m), select);
#if defined(__CUDACC__)
    thrust::inclusive_scan(policy, s.shape_counts.begin(), s.shape_counts.begin() + m, s.shape_scan.begin());
#else
    thrust::inclusive_scan(thrust::seq, s.shape_counts.begin(), s.shape_counts.begin() + m, s.shape_scan.begin());
#endif
    int32_t next = s.shape_scan[m - 1];
    if (next > 0) thrust::for_each(policy, thrust::counting_iterator<int>(0), thrust::counting_iterator<int>(m), link);
    return next;
}

#if !defined(__CUDACC__)
// CPU: levels smaller than this run on the calling thread (a parallel region costs more).
constexpr int kSerialLevel = 4096;
#endif

// Runs select/link level by level from the root (output node 0); returns the node count.
template <class Select, class Link>
static int64_t shape_levels(LbvhBuilder& s, Select select, Link link) {
    int64_t begin = 0, end = 1;
    while (begin < end) {
        int m = static_cast<int>(end - begin);
        select.level_begin = link.level_begin = static_cast<int>(begin);
        link.level_end = static_cast<int>(end);
#if defined(__CUDACC__)
        int32_t next = shape_level(s.async_policy(), s, m, select, link);
#else
        int32_t next = m < kSerialLevel ? shape_level(thrust::seq, s, m, select, link)
                                        : shape_level(s.async_policy(), s, m, select, link);
#endif
        begin = end;
        end += next;
    }
    return end;
}

// The tree's wide nodes of width W, and the build scratch they are written to first.
template <int W>
static thrust::device_vector<WideNode<W>>& wide_nodes(TreeCore::Impl& t);
template <>
thrust::device_vector<WideNode<4>>& wide_nodes<4>(TreeCore::Impl& t) {
    return t.wide4;
}
template <>
thrust::device_vector<WideNode<8>>& wide_nodes<8>(TreeCore::Impl& t) {
    return t.wide8;
}
template <int W>
static thrust::device_vector<WideNode<W>>& wide_scratch(LbvhBuilder& s);
template <>
thrust::device_vector<WideNode<4>>& wide_scratch<4>(LbvhBuilder& s) {
    return s.shape_wide4;
}
template <>
thrust::device_vector<WideNode<8>>& wide_scratch<8>(LbvhBuilder& s) {
    return s.shape_wide8;
}

template <int W>
static void shape_wide(LbvhBuilder& s, TreeCore::Impl& t, const ShapeInput& in) {
    size_t cap = static_cast<size_t>(max_of(in.n - 1, 1));
    auto& wide = wide_scratch<W>(s);
    grow(wide, cap);
    grow(s.shape_wide_leaves, cap * W);
    grow(s.shape_members, cap * W);
    WideShapeSelect<W> select{in,
                              raw(s.shape_leafy),
                              raw(s.shape_src),
                              raw(wide),
                              raw(s.shape_wide_leaves),
                              raw(s.shape_members),
                              raw(s.shape_counts),
                              0};
    WideShapeLink<W> link{
        raw(s.shape_src), raw(wide), raw(s.shape_members), raw(s.shape_counts), raw(s.shape_scan), 0, 0};
    int64_t count = shape_levels(s, select, link);
    wide_nodes<W>(t).assign(wide.begin(), wide.begin() + count);
    t.wide_leaves.assign(s.shape_wide_leaves.begin(), s.shape_wide_leaves.begin() + count * W);
    t.width = W;
}

#if !defined(__CUDACC__)
// CPU: the depth-first binary shape by one sequential pre-order walk over the shaped nodes only
// (linear, where DepthFirstReach walks every node's ancestors); the same tree as the parallel
// passes the CUDA build runs (test_cuda_images_match_cpu compares them). Returns the node count.
static int64_t shape_depth_first_cpu(const ShapeInput& in, const uint8_t* leafy, Node* out) {
    std::vector<std::pair<int32_t, int64_t>> stack;  // (binary node, output node whose right child it is)
    stack.emplace_back(0, -1);
    int64_t w = 0;
    while (!stack.empty()) {
        auto [x, patch] = stack.back();
        stack.pop_back();
        if (patch >= 0) out[patch].right = static_cast<int32_t>(w);
        const Node& nd = in.nodes[x];
        Node& o = out[w];
        for (int a = 0; a < 3; ++a) {
            o.lo[a] = nd.lo[a];
            o.hi[a] = nd.hi[a];
        }
        if (leafy[x]) {
            LeafRange r = in.range(x);
            o.left = r.first;
            o.right = -(r.last - r.first + 1);
        } else {
            o.left = static_cast<int32_t>(w + 1);
            stack.emplace_back(nd.right, w);
            stack.emplace_back(nd.left, -1);
        }
        ++w;
    }
    return w;
}
#endif

LeafCosts default_leaf_costs() {
    PathCost pc = path_cost(2);
    return LeafCosts{pc.leaf, pc.fetch + pc.test, pc.skip};
}

void LbvhBuilder::shape_tree(TreeCore::Impl& t, int n, const BrickGrid& grid, const ShapeOptions& shape) {
    const int brick_size = grid.B;
    int64_t n_nodes = 2 * static_cast<int64_t>(n) - 1;
    if (shape.sparse_leaves()) {
        t.occupancy.resize(static_cast<size_t>(occupancy_words(grid.count())));
        thrust::fill(async_policy(), t.occupancy.begin(), t.occupancy.end(), 0u);
        thrust::for_each(async_policy(), thrust::counting_iterator<int>(0), thrust::counting_iterator<int>(n),
                         MarkOccupied{raw(t.brick_ids), raw(t.occupancy)});
    }
    grow(shape_leafy, n_nodes);
    grow(shape_src, n_nodes);
    grow(shape_counts, n_nodes);
    grow(shape_scan, n_nodes);
    grow(leaf_ranges, static_cast<size_t>(max_of(n - 1, 1)));
    ShapeInput in{raw(t.nodes), raw(leaf_ranges), n, brick_size};
    if (shape.leaves == LeafShape::cost && n > 1) {
        LeafCosts c = shape.given_costs ? shape.costs : default_leaf_costs();
        LeafCostWeights w{static_cast<float>(c.leaf), static_cast<float>(c.node), static_cast<float>(c.skip)};
        grow(shape_cost, n_nodes);
        grow(shape_arrivals, static_cast<size_t>(n - 1));
        thrust::fill_n(async_policy(), shape_arrivals.begin(), n - 1, 0);
        thrust::for_each(
            async_policy(), thrust::counting_iterator<int>(0), thrust::counting_iterator<int>(n),
            CostLeavesBottomUp{in, raw(parent), raw(shape_arrivals), raw(shape_cost), raw(shape_leafy), w});
    } else {
        thrust::for_each(async_policy(), thrust::counting_iterator<int>(0),
                         thrust::counting_iterator<int>(static_cast<int>(n_nodes)),
                         MarkShapeLeaves{in, shape.leaves != LeafShape::brick, shape.min_fill, raw(shape_leafy)});
    }
    if (shape.width == 2) {
        grow(shape_nodes, n_nodes);
#if defined(__CUDACC__)
        // Depth-first: reach and depth, ends per leaf position, their scan, placement.
        thrust::fill_n(async_policy(), shape_counts.begin(), n, 0);
        thrust::for_each(async_policy(), thrust::counting_iterator<int>(0),
                         thrust::counting_iterator<int>(static_cast<int>(n_nodes)),
                         DepthFirstReach{in, raw(parent), raw(shape_leafy), raw(shape_src), raw(shape_counts)});
        thrust::inclusive_scan(async_policy(), shape_counts.begin(), shape_counts.begin() + n, shape_scan.begin());
        thrust::for_each(async_policy(), thrust::counting_iterator<int>(0),
                         thrust::counting_iterator<int>(static_cast<int>(n_nodes)),
                         DepthFirstPlace{in, raw(shape_leafy), raw(shape_src), raw(shape_counts), raw(shape_scan),
                                         raw(shape_nodes)});
        int64_t count = shape_scan[n - 1];
#else
        int64_t count = shape_depth_first_cpu(in, raw(shape_leafy), raw(shape_nodes));
#endif
        t.nodes.assign(shape_nodes.begin(), shape_nodes.begin() + count);
        t.width = 2;
    } else if (shape.width == 4) {
        thrust::fill_n(async_policy(), shape_src.begin(), 1, 0);
        shape_wide<4>(*this, t, in);
    } else {
        thrust::fill_n(async_policy(), shape_src.begin(), 1, 0);
        shape_wide<8>(*this, t, in);
    }
}

}  // namespace BVH_NS
}  // namespace bvh
