// shape.h — tree shapes derived from a binary LBVH: merged leaves, depth-first node order, and
// wide (4- or 8-ary) nodes.
//
// Merged leaves: a subtree whose bricks fill at least `min_fill` of its box (1: exactly, e.g.
// a full Morton block) becomes one leaf, marched as one box. Cost leaves decide the same
// bottom-up by the render cost model (path_cost.h), as a SAH leaf collapse does: a subtree
// becomes a leaf where entering it as one box plus jumping over its empty bricks (expected
// per ray through the box: empty share x bricks a mean chord 4V/S crosses) costs less than
// visiting its children (each with probability area ratio, a node fetch and test each). Every
// sample that lands in an empty brick has alpha 0 (the classification's guarantee,
// docs/ARCHITECTURE.md rule 5) and leaves the ray state unchanged bit for bit, so images do not
// change; a leaf holding empty bricks skips their samples by the tree's occupancy bitmap
// (brick_occupancy.h), one jump per empty brick a ray crosses.
//
// Wide nodes: the greedy top-down collapse used for BVH4/BVH8 (Embree's BVHN builders; Ylitie,
// Karras and Laine, "Efficient Incoherent Ray Traversal on GPUs Through Compressed Wide BVHs",
// HPG 2017): a wide node starts from the two children of its binary root and opens the child
// of largest surface area until it has W children. The children of one wide node are pairwise
// separated by split planes of the binary tree (a Karras tree's siblings always are), so their
// front-to-back order along a ray depends only on the sign of the ray's direction along those
// planes. It is precomputed for the 8 direction octants (a zero component counts as positive:
// along such an axis a ray lies in at most one side of a split plane, by the half-open box
// rule of ray.h, so the order of the children it can hit does not depend on it).
//
// Binary shapes are written in depth-first pre-order (left child right after its parent) by
// two parallel passes and one scan, with no per-level steps (DepthFirstReach/Place). Wide
// nodes are written level by level: one parallel pass over the level's nodes picks their
// children, an inclusive scan of the child counts places the next level, and a second pass
// links the children; wide siblings are adjacent. Node indices are deterministic either way.
#pragma once

#include <cuda/atomic>

#include "bvh/build/karras.h"
#include "bvh/core/bricks.h"
#include "bvh/core/records.h"

namespace bvh {

// The binary LBVH a shape is derived from: Karras layout (internal nodes 0..n-2, leaf m at
// n-1+m), boxes refit, leaf ranges of internal nodes.
struct ShapeInput {
    const Node* nodes;
    const LeafRange* ranges;  // n-1 entries
    int n;                    // leaves (bricks)
    int B;                    // brick edge in voxels

    // Sorted leaf positions under binary node x.
    BVH_HDI LeafRange range(int x) const {
        if (x >= n - 1) return {x - (n - 1), x - (n - 1)};
        return ranges[x];
    }
    BVH_HDI bool is_brick(int x) const { return x >= n - 1; }
};

// Surface area of a node box (voxel units), the greedy collapse's opening priority.
BVH_HDI float box_area(const Node& nd) {
    float ex = nd.hi[0] - nd.lo[0], ey = nd.hi[1] - nd.lo[1], ez = nd.hi[2] - nd.lo[2];
    return ex * ey + ey * ez + ez * ex;
}

// Marks the binary nodes that are leaves of the shaped tree: bricks, and with `merge` the
// internal nodes whose bricks fill at least min_fill of their box.
struct MarkShapeLeaves {
    ShapeInput in;
    bool merge;
    double min_fill;
    uint8_t* leafy;  // 2n-1 entries

    BVH_HD void operator()(int x) const {
        if (in.is_brick(x)) {
            leafy[x] = 1;
            return;
        }
        if (!merge) {
            leafy[x] = 0;
            return;
        }
        int lo[3], hi[3];
        brick_range(in.nodes[x].lo, in.nodes[x].hi, in.B, lo, hi);
        double volume = static_cast<double>(brick_range_volume(lo, hi));
        LeafRange r = in.ranges[x];
        double count = static_cast<double>(r.last - r.first + 1);
        leafy[x] = count >= min_fill * volume ? 1 : 0;
    }
};

// Weights of the cost leaves, in naive-sample units (path_cost.h).
struct LeafCostWeights {
    float leaf;  // entering a leaf
    float node;  // fetching and testing one child box
    float skip;  // one jump over an empty brick inside a leaf (brick_occupancy.h)
};

// Cost leaves, bottom up (one thread per brick, the second child to arrive goes on, as in
// RefitBottomUp): cost[x] = min(leaf cost, tree cost), leafy[x] = 1 where the leaf wins.
struct CostLeavesBottomUp {
    ShapeInput in;
    const int32_t* parent;
    int32_t* arrivals;  // n-1 counters, zero on entry
    float* cost;        // 2n-1 entries
    uint8_t* leafy;     // 2n-1 entries
    LeafCostWeights w;

    BVH_HD void operator()(int m) const {
        int x = in.n - 1 + m;
        cost[x] = w.leaf;
        leafy[x] = 1;
        int node = parent[x];
        while (node >= 0) {
            cuda::atomic_ref<int32_t, cuda::thread_scope_device> counter(arrivals[node]);
            if (counter.fetch_add(1, cuda::memory_order_acq_rel) == 0) return;
            const Node& nd = in.nodes[node];
            float area = box_area(nd);
            float tree = 0.0f;
            for (int c = 0; c < 2; ++c) {
                int child = c == 0 ? nd.left : nd.right;
                float p = area > 0.0f ? box_area(in.nodes[child]) / area : 1.0f;
                tree += p * (w.node + cost[child]);
            }
            int lo[3], hi[3];
            brick_range(nd.lo, nd.hi, in.B, lo, hi);
            float volume_bricks = static_cast<float>(brick_range_volume(lo, hi));
            LeafRange r = in.ranges[node];
            float empty = 1.0f - static_cast<float>(r.last - r.first + 1) / volume_bricks;
            float ex = nd.hi[0] - nd.lo[0], ey = nd.hi[1] - nd.lo[1], ez = nd.hi[2] - nd.lo[2];
            float chord = area > 0.0f ? 2.0f * ex * ey * ez / area : 0.0f;  // 4V/S with S = 2 * area
            // Bricks a chord crosses: its length over a brick's mean chord (2B/3); a leaf jumps
            // over the empty ones among them and marches the rest as its children would.
            float leaf = w.leaf + w.skip * empty * 1.5f * chord / static_cast<float>(in.B);
            bool merge = leaf <= tree;
            cost[node] = merge ? leaf : tree;
            leafy[node] = merge ? 1 : 0;
            cuda::atomic_thread_fence(cuda::memory_order_release, cuda::thread_scope_device);
            node = parent[node];
        }
    }
};

// Axis of a plane that separates the boxes of a and b, and whether a lies on its low side.
BVH_HDI void split_plane(const Node& a, const Node& b, int& axis, bool& a_low) {
    for (int k = 0; k < 3; ++k) {
        if (a.hi[k] <= b.lo[k]) {
            axis = k;
            a_low = true;
            return;
        }
        if (b.hi[k] <= a.lo[k]) {
            axis = k;
            a_low = false;
            return;
        }
    }
    axis = 0;  // overlapping siblings (not produced by a Karras tree; validate() rejects them)
    a_low = a.lo[0] <= b.lo[0];
}

// Depth-first binary shape, pass 1 (one thread per binary node x): x belongs to the shaped
// tree when no proper ancestor is a shaped leaf; then depth[x] is its number of ancestors and
// ends[p] counts the shaped nodes whose sorted leaf range ends at position p. Otherwise
// depth[x] = -1. In pre-order, the nodes before x are its ancestors and the nodes whose ranges
// end before x's begins, so pre-order position = depth + (shaped nodes ending before first(x)).
struct DepthFirstReach {
    ShapeInput in;
    const int32_t* parent;  // 2n-1 entries, -1 at the root
    const uint8_t* leafy;
    int32_t* depth;  // 2n-1 entries
    int32_t* ends;   // n counters, zero on entry

    BVH_HD void operator()(int x) const {
        int d = 0;
        for (int a = parent[x]; a >= 0; a = parent[a]) {
            if (leafy[a]) {
                depth[x] = -1;
                return;
            }
            ++d;
        }
        depth[x] = d;
        cuda::atomic_ref<int32_t, cuda::thread_scope_device> counter(ends[in.range(x).last]);
        counter.fetch_add(1, cuda::memory_order_relaxed);
    }
};

// Depth-first binary shape, pass 2: shaped node x goes to its pre-order position; a shaped
// leaf gets its prim range, an internal node its children (the left one right after it).
struct DepthFirstPlace {
    ShapeInput in;
    const uint8_t* leafy;
    const int32_t* depth;
    const int32_t* ends;
    const int32_t* ends_scan;  // inclusive scan of ends
    Node* out;

    // Shaped nodes whose leaf ranges end before position p.
    BVH_HDI int32_t before(int p) const { return ends_scan[p] - ends[p]; }

    BVH_HD void operator()(int x) const {
        int d = depth[x];
        if (d < 0) return;
        LeafRange r = in.range(x);
        int w = d + before(r.first);
        const Node& nd = in.nodes[x];
        Node o;
        for (int a = 0; a < 3; ++a) {
            o.lo[a] = nd.lo[a];
            o.hi[a] = nd.hi[a];
        }
        if (leafy[x]) {
            o.left = r.first;
            o.right = -(r.last - r.first + 1);
        } else {
            o.left = w + 1;
            o.right = d + 1 + before(in.range(nd.right).first);
        }
        out[w] = o;
    }
};

// Wide level, pass 1: wide node w = level_begin + i collapses the binary subtree under
// src[w]: greedy opening, child boxes, leaf ranges, per-octant order; members[i*W + s] is
// the binary node in slot s; counts[i] the number of internal children.
template <int W>
struct WideShapeSelect {
    ShapeInput in;
    const uint8_t* leafy;
    const int32_t* src;  // wide node -> binary node
    WideNode<W>* out;
    WideLeaf* leaves;  // W per wide node
    int32_t* members;  // W per level position
    int32_t* counts;
    int level_begin;

    BVH_HD void operator()(int i) const {
        constexpr int kMax = 2 * W - 1;  // treelet entries: W leaves, W-1 opened nodes
        int w = level_begin + i;
        int node[kMax], kid[kMax], axis[kMax];
        float area[kMax];  // opening priority; -1 for entries that cannot be opened
        bool low[kMax];
        int size = 1, open_leaves = 1;
        node[0] = src[w];
        kid[0] = -1;
        int pick = leafy[node[0]] ? -1 : 0;
        while (pick >= 0) {
            const Node& nd = in.nodes[node[pick]];
            kid[pick] = size;
            area[pick] = -1.0f;
            for (int c = 0; c < 2; ++c) {
                int x = c == 0 ? nd.left : nd.right;
                node[size + c] = x;
                kid[size + c] = -1;
                area[size + c] = leafy[x] ? -1.0f : box_area(in.nodes[x]);
            }
            split_plane(in.nodes[nd.left], in.nodes[nd.right], axis[pick], low[pick]);
            size += 2;
            ++open_leaves;
            pick = -1;
            if (open_leaves == W) break;
            float best = -1.0f;
            for (int e = 0; e < size; ++e) {
                if (area[e] > best) {
                    best = area[e];
                    pick = e;
                }
            }
        }
        WideNode<W> o;
        int slot_of[kMax];
        int count = 0, internal = 0;
        uint32_t mask = 0, sparse = 0;
        for (int e = 0; e < size; ++e) {
            if (kid[e] >= 0) continue;
            int s = count++;
            slot_of[e] = s;
            int x = node[e];
            int lo[3], hi[3];
            brick_range(in.nodes[x].lo, in.nodes[x].hi, in.B, lo, hi);
            for (int a = 0; a < 3; ++a) {
                o.lo[a][s] = static_cast<uint16_t>(lo[a]);
                o.hi[a][s] = static_cast<uint16_t>(hi[a]);
            }
            members[static_cast<int64_t>(i) * W + s] = x;
            WideLeaf leaf{0, 0};
            if (leafy[x]) {
                LeafRange r = in.range(x);
                leaf = {r.first, r.last - r.first + 1};
                if (brick_range_volume(lo, hi) > leaf.count) sparse |= 1u << s;
            } else {
                mask |= 1u << s;
                ++internal;
            }
            leaves[static_cast<int64_t>(w) * W + s] = leaf;
        }
        for (int s = count; s < W; ++s) {
            for (int a = 0; a < 3; ++a) o.lo[a][s] = o.hi[a][s] = 0;
            leaves[static_cast<int64_t>(w) * W + s] = {0, 0};
        }
        for (int oct = 0; oct < 8; ++oct) {
            int stack[kMax];
            int sp = 0, pos = 0;
            uint32_t packed = 0;
            stack[sp++] = 0;
            while (sp > 0) {
                int e = stack[--sp];
                if (kid[e] < 0) {
                    packed |= static_cast<uint32_t>(slot_of[e]) << (pos++ * WideNode<W>::kOrderBits);
                    continue;
                }
                bool negative = (oct >> axis[e]) & 1;
                bool left_first = low[e] != negative;  // d >= 0: the low side comes first
                int first = left_first ? kid[e] : kid[e] + 1;
                int second = left_first ? kid[e] + 1 : kid[e];
                stack[sp++] = second;
                stack[sp++] = first;
            }
            for (int b = 0; b < WideNode<W>::kOrderBytes; ++b)
                o.order[oct][b] = static_cast<uint8_t>(packed >> (8 * b));
        }
        o.first_child = -1;
        o.count = static_cast<uint8_t>(count);
        o.internal_mask = static_cast<uint8_t>(mask);
        o.sparse_mask = static_cast<uint8_t>(sparse);
        o.pad = 0;
        out[w] = o;
        counts[i] = internal;
    }
};

// Wide level, pass 2: the internal children of wide node w become wide nodes
// level_end + (scan - count) onwards, in slot order.
template <int W>
struct WideShapeLink {
    int32_t* src;
    WideNode<W>* out;
    const int32_t* members;
    const int32_t* counts;
    const int32_t* scan;
    int level_begin, level_end;

    BVH_HD void operator()(int i) const {
        if (counts[i] == 0) return;
        int w = level_begin + i;
        int c = level_end + scan[i] - counts[i];
        out[w].first_child = c;
        uint32_t mask = out[w].internal_mask;
        int k = 0;
        for (int s = 0; s < W; ++s)
            if ((mask >> s) & 1u) src[c + k++] = members[static_cast<int64_t>(i) * W + s];
    }
};

}  // namespace bvh
