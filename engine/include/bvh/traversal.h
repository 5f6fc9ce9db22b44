// traversal.h — front-to-back BVH traversals that march leaves with `march_box`.
//
// `traverse_bvh`: stack-based, near child first (Algorithm 1 of Zellmann, Hellmann and
// Lang 2019), early termination.
// `traverse_wide`: the same over 4-/8-ary nodes (shape.h): a node's child boxes are tested
// together and its hit children are taken in the node's precomputed order for the ray's
// direction octant; one stack entry (node, remaining hit positions) per level, as in CWBVH
// traversal (Ylitie, Karras and Laine 2017).
//
// Front-to-back order is exact when the two children of every internal node are separated
// by an axis-aligned plane (Karras trees over bricks always are; `Tree.validate` checks
// it): the child on the side the ray comes from is visited first. Where several planes
// separate them, any axis with a non-zero direction component gives the same order; with
// a zero component on all of them the half-open box rule lets the ray touch one child only.
#pragma once

#include "marcher.h"
#include "shape.h"

namespace bvh {

// Deepest tree the traversal stack holds (validate() rejects deeper trees).
constexpr int kTraversalStackSize = 64;

// Per-ray traversal counters, the same on every backend.
struct TraversalCounts {
    int32_t fetches;  // node records loaded to test boxes: binary, one per box tested (a box
                      // lives in its node's record); wide, one per wide node entered
    int32_t tests;    // ray/box slab tests
    int32_t leaves;   // leaves entered (marched)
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
                          const TFTable& tf, float dt, float t_stop, MarchState& st, TraversalCounts& cnt) {
    if (n_nodes == 0 || r.K == 0) return;
    float t0, t1;
    ++cnt.fetches;
    ++cnt.tests;
    if (!box_interval(r, nodes[0].lo, nodes[0].hi, t0, t1)) return;
    int stack[kTraversalStackSize];
    int sp = 0;
    int node = 0;
    // "While-while" form (Aila and Laine 2009): descend to the next leaf in an inner loop, then
    // march it, so that the lanes of a warp march their leaves together instead of waiting on
    // each other's descents one step at a time. The visit order is that of the plain loop.
    while (true) {
        while (!is_leaf(nodes[node])) {
            const Node& n = nodes[node];
            const Node& a = nodes[n.left];
            const Node& b = nodes[n.right];
            float a0, a1, b0, b1;
            cnt.fetches += 2;
            cnt.tests += 2;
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
        const Node& leaf = nodes[node];
        ++cnt.leaves;
        march_box(r, leaf.lo, leaf.hi, grid, tf, dt, t_stop, st);
        if (st.done || sp == 0) return;
        node = stack[--sp];
    }
}

// Direction octant of a ray: bit a set when d[a] < 0 (zero counts as positive).
BVH_HDI int ray_octant(const RaySegment& r) {
    return (r.d.x < 0.0f ? 1 : 0) | (r.d.y < 0.0f ? 2 : 0) | (r.d.z < 0.0f ? 4 : 0);
}

// Voxel-space bounds on axis a of child slot s of a wide node (brick size B, clamped to ext).
template <int W>
BVH_HDI void wide_slot_bounds(const WideNode<W>& nd, int a, int s, int B, float ext, float& lo, float& hi) {
    lo = static_cast<float>(static_cast<int>(nd.lo[a][s]) * B);
    hi = min_of(static_cast<float>(static_cast<int>(nd.hi[a][s]) * B), ext);
}

// Voxel-space box of child slot s of a wide node (brick size B, clamped to the volume).
template <int W>
BVH_HDI void wide_child_box(const WideNode<W>& nd, int s, int B, const RaySegment& r, float lo[3], float hi[3]) {
    for (int a = 0; a < 3; ++a) wide_slot_bounds(nd, a, s, B, r.ext[a], lo[a], hi[a]);
}

// Tests the children of a wide node; bit p of the result is set when the child at order
// position p (octant `oct`) is hit. Axis by axis over all W slots (loops the compiler can
// vectorise), with the arithmetic of box_interval in its order, so each slot gets exactly
// box_interval's answer; the hits are then mapped to order positions.
template <int W>
BVH_HDI uint32_t wide_hits(const WideNode<W>& nd, int oct, int B, const RaySegment& r, TraversalCounts& cnt) {
    ++cnt.fetches;
    int count = nd.count;
    cnt.tests += count;
    float t0[W], t1[W];
    bool inside[W];
    BVH_UNROLL
    for (int s = 0; s < W; ++s) {
        t0[s] = 0.0f;
        t1[s] = r.L;
        inside[s] = true;
    }
    BVH_UNROLL
    for (int a = 0; a < 3; ++a) {
        float e = r.e[a], inv = r.inv[a], ext = r.ext[a];
        if (r.d[a] == 0.0f) {
            BVH_UNROLL
            for (int s = 0; s < W; ++s) {
                float lo, hi;
                wide_slot_bounds(nd, a, s, B, ext, lo, hi);
                inside[s] = inside[s] && lo <= e && (e < hi || (e == hi && hi == ext));
            }
        } else {
            BVH_UNROLL
            for (int s = 0; s < W; ++s) {
                float lo, hi;
                wide_slot_bounds(nd, a, s, B, ext, lo, hi);
                float ta = (lo - e) * inv;
                float tb = (hi - e) * inv;
                float tn = min_of(ta, tb), tf = max_of(ta, tb);
                tn -= fabsf(tn) * 1e-6f;
                tf += fabsf(tf) * 1e-6f;
                t0[s] = max_of(t0[s], tn);
                t1[s] = min_of(t1[s], tf);
            }
        }
    }
    uint32_t slot_hits = 0;
    BVH_UNROLL
    for (int s = 0; s < W; ++s)
        if (s < count && inside[s] && t0[s] <= t1[s]) slot_hits |= 1u << s;
    if (slot_hits == 0) return 0;
    uint32_t order = order_word(nd, oct), mask = 0;
    for (int p = 0; p < count; ++p)
        if ((slot_hits >> order_slot<W>(order, p)) & 1u) mask |= 1u << p;
    return mask;
}

// Marches one ray through a wide tree (node 0 is the root; n_nodes may be 0). Children of a
// node are taken front to back by the node's order table, so samples stay in increasing k.
template <class T, int W>
BVH_HDI void traverse_wide(const WideNode<W>* nodes, int64_t n_nodes, int B, const RaySegment& r,
                           const VoxelGrid<T>& grid, const TFTable& tf, float dt, float t_stop, MarchState& st,
                           TraversalCounts& cnt) {
    if (n_nodes == 0 || r.K == 0) return;
    int oct = ray_octant(r);
    int stack_node[kTraversalStackSize];
    uint32_t stack_mask[kTraversalStackSize];
    int sp = 0;
    int node = 0;
    uint32_t mask = wide_hits(nodes[0], oct, B, r, cnt);
    while (true) {
        while (mask == 0) {
            if (sp == 0) return;
            --sp;
            node = stack_node[sp];
            mask = stack_mask[sp];
        }
        int p = ctz32(mask);
        mask &= mask - 1;
        const WideNode<W>& nd = nodes[node];
        int s = order_slot<W>(order_word(nd, oct), p);
        uint32_t internal = nd.internal_mask;
        if ((internal >> s) & 1u) {
            int child = nd.first_child + popc32(internal & ((1u << s) - 1u));
            if (mask != 0) {
                stack_node[sp] = node;
                stack_mask[sp] = mask;
                ++sp;
            }
            node = child;
            mask = wide_hits(nodes[child], oct, B, r, cnt);
        } else {
            float lo[3], hi[3];
            wide_child_box(nd, s, B, r, lo, hi);
            ++cnt.leaves;
            march_box(r, lo, hi, grid, tf, dt, t_stop, st);
            if (st.done) return;
        }
    }
}

// Capacity of the ordered traversal's priority queue.
constexpr int kOrderedQueueSize = 128;

// Best-first traversal for trees whose siblings may overlap (e.g. PLOC/obvhs trees): a
// binary min-heap keyed by the conservative entry distance pops leaves in entry order, and
// leaf boxes are disjoint bricks, so samples are still taken front to back. Nodes whose
// samples all precede k_next are dropped. Returns false if the queue overflowed (the image
// is then incomplete and the caller reports it).
template <class T>
BVH_HDI bool traverse_bvh_ordered(const Node* nodes, int64_t n_nodes, const RaySegment& r, const VoxelGrid<T>& grid,
                                  const TFTable& tf, float dt, float t_stop, MarchState& st, TraversalCounts& cnt) {
    if (n_nodes == 0 || r.K == 0) return true;
    float key[kOrderedQueueSize];
    int val[kOrderedQueueSize];
    int size = 0;
    float t0, t1;
    ++cnt.fetches;
    ++cnt.tests;
    if (!box_interval(r, nodes[0].lo, nodes[0].hi, t0, t1)) return true;
    key[0] = t0;
    val[0] = 0;
    size = 1;
    while (size > 0) {
        int node = val[0];
        --size;
        float kl = key[size];
        int vl = val[size];
        int i = 0;
        while (true) {  // sift the last entry down from the root
            int c = 2 * i + 1;
            if (c >= size) break;
            if (c + 1 < size && key[c + 1] < key[c]) ++c;
            if (!(key[c] < kl)) break;
            key[i] = key[c];
            val[i] = val[c];
            i = c;
        }
        key[i] = kl;
        val[i] = vl;
        const Node& n = nodes[node];
        if (is_leaf(n)) {
            ++cnt.leaves;
            march_box(r, n.lo, n.hi, grid, tf, dt, t_stop, st);
            if (st.done) return true;
            continue;
        }
        for (int side = 0; side < 2; ++side) {
            int child = side == 0 ? n.left : n.right;
            ++cnt.fetches;
            ++cnt.tests;
            if (!box_interval(r, nodes[child].lo, nodes[child].hi, t0, t1)) continue;
            int64_t k0, k1;
            box_sample_range(r, t0, t1, dt, st.k_next, k0, k1);
            if (k1 <= st.k_next) continue;
            if (size == kOrderedQueueSize) return false;
            int j = size++;
            while (j > 0 && t0 < key[(j - 1) / 2]) {  // sift up
                key[j] = key[(j - 1) / 2];
                val[j] = val[(j - 1) / 2];
                j = (j - 1) / 2;
            }
            key[j] = t0;
            val[j] = child;
        }
    }
    return true;
}

}  // namespace bvh
