// traversal.h — stack-based front-to-back BVH traversal (Algorithm 1 of Zellmann, Hellmann
// and Lang 2019): near child first, leaves marched with `march_box`, early termination.
//
// Front-to-back order is exact when the two children of every internal node are separated
// by an axis-aligned plane (Karras trees over bricks always are; `Tree.validate` checks
// it): the child on the side the ray comes from is visited first. Where several planes
// separate them, any axis with a non-zero direction component gives the same order; with
// a zero component on all of them the half-open box rule lets the ray touch one child only.
#pragma once

#include "marcher.h"

namespace bvh {

// Deepest tree the traversal stack holds (validate() rejects deeper trees).
constexpr int kTraversalStackSize = 64;

// Per-ray traversal counters.
struct TraversalCounts {
    int32_t nodes;   // nodes whose box was tested
    int32_t leaves;  // leaves marched
};

// True if child a must be visited before child b on this ray.
BVH_HDI bool visit_first(const RaySegment& r, const Node& a, const Node& b, float ta, float tb) {
    for (int k = 0; k < 3; ++k) {
        float dk = r.d[k];
        if (dk == 0.0f) continue;
        if (a.hi[k] <= b.lo[k]) return dk > 0.0f;
        if (b.hi[k] <= a.lo[k]) return dk < 0.0f;
    }
    return ta <= tb;
}

// Marches one ray through the tree; nodes[0] is the root; n_nodes may be 0.
template <class T>
BVH_HDI void traverse_bvh(const Node* nodes, int64_t n_nodes, const RaySegment& r, const VoxelGrid<T>& grid,
                          const TFTable& tf, float dt, float ert, MarchState& st, TraversalCounts& cnt) {
    if (n_nodes == 0 || r.K == 0) return;
    float t0, t1;
    ++cnt.nodes;
    if (!box_interval(r, nodes[0].lo, nodes[0].hi, t0, t1)) return;
    int stack[kTraversalStackSize];
    int sp = 0;
    int node = 0;
    while (true) {
        const Node& n = nodes[node];
        if (is_leaf(n)) {
            ++cnt.leaves;
            march_box(r, n.lo, n.hi, grid, tf, dt, ert, st);
            if (st.done || sp == 0) return;
            node = stack[--sp];
            continue;
        }
        const Node& a = nodes[n.left];
        const Node& b = nodes[n.right];
        float a0, a1, b0, b1;
        cnt.nodes += 2;
        bool hit_a = box_interval(r, a.lo, a.hi, a0, a1);
        bool hit_b = box_interval(r, b.lo, b.hi, b0, b1);
        if (hit_a && hit_b) {
            bool a_first = visit_first(r, a, b, a0, b0);
            stack[sp++] = a_first ? n.right : n.left;
            node = a_first ? n.left : n.right;
        } else if (hit_a) {
            node = n.left;
        } else if (hit_b) {
            node = n.right;
        } else {
            if (sp == 0) return;
            node = stack[--sp];
        }
    }
}

}  // namespace bvh
