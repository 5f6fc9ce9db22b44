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

#include "bvh/core/records.h"
#include "bvh/render/marcher.h"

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

// Node record i, read into registers. CUDA: two 16-byte read-only loads (a tree's records lie
// in a device buffer, so every 32-byte record is 16-byte aligned); elsewhere a plain copy.
BVH_HDI Node load_node(const Node* nodes, int i) {
#if defined(__CUDA_ARCH__)
    const float4* p = reinterpret_cast<const float4*>(nodes + i);
    float4 a = __ldg(p), b = __ldg(p + 1);
    Node n;
    n.lo[0] = a.x;
    n.lo[1] = a.y;
    n.lo[2] = a.z;
    n.hi[0] = a.w;
    n.hi[1] = b.x;
    n.hi[2] = b.y;
    n.left = __float_as_int(b.z);
    n.right = __float_as_int(b.w);
    return n;
#else
    return nodes[i];
#endif
}

// A node record as traversal holds it. CUDA: a copy in registers (load_node). Host: a pointer into
// the tree, whose record stays in L1: a copy went through the stack, and node_interval's four-lane
// reloads of its box then straddled the copy's stores.
#if defined(__CUDA_ARCH__)
struct NodeHandle {
    Node n;
    BVH_HDI const Node& operator*() const { return n; }
    BVH_HDI const Node* operator->() const { return &n; }
};
BVH_HDI NodeHandle node_at(const Node* nodes, int i) { return {load_node(nodes, i)}; }
#else
struct NodeHandle {
    const Node* p;
    const Node& operator*() const { return *p; }
    const Node* operator->() const { return p; }
};
inline NodeHandle node_at(const Node* nodes, int i) { return {nodes + i}; }
#endif

// box_interval of node n's box; on the host, for a ray with no zero direction component, the SSE
// form reads the box as two four-lane loads (lane 3 holds the next field and is ignored).
BVH_HDI_SAMPLE bool node_interval(const RaySegment& r, const Node& n, float& t0, float& t1) {
#if BVH_HOST_SIMD
    if (simd_box_ray(r)) return box_interval_simd(r, _mm_loadu_ps(n.lo), _mm_loadu_ps(n.hi), t0, t1);
#endif
    return box_interval(r, n.lo, n.hi, t0, t1);
}

// Marches one ray through the tree; nodes[0] is the root; n_nodes may be 0.
// Leaves that hold empty bricks skip the samples in them by `occ` (brick_occupancy.h).
template <class T, class Table>
BVH_HDI void traverse_bvh(const Node* nodes, int64_t n_nodes, const BrickOccupancy& occ, const RaySegment& r,
                          const Sampler<T, Table>& smp, MarchState& st, TraversalCounts& cnt) {
    if (n_nodes == 0 || r.K == 0) return;
    float t0, t1;
    ++cnt.fetches;
    ++cnt.tests;
    NodeHandle cur = node_at(nodes, 0);
    if (!node_interval(r, *cur, t0, t1)) return;
    int stack[kTraversalStackSize];
    int sp = 0;
    // "While-while" form (Aila and Laine 2009): descend to the next leaf in an inner loop, then
    // march it, so that the lanes of a warp march their leaves together instead of waiting on
    // each other's descents one step at a time. The visit order is that of the plain loop.
    // The record of the node being entered was loaded when its box was tested, so a descent
    // step costs one dependent round of loads (the two children), not two.
    while (true) {
        while (!is_leaf(*cur)) {
            NodeHandle a = node_at(nodes, cur->left);
            NodeHandle b = node_at(nodes, cur->right);
            float a0, a1, b0, b1;
            cnt.fetches += 2;
            cnt.tests += 2;
            bool hit_a = node_interval(r, *a, a0, a1);
            bool hit_b = node_interval(r, *b, b0, b1);
            if (hit_a && hit_b) {
                bool a_first = visit_first(r, *a, *b, a0, b0);
                stack[sp++] = a_first ? cur->right : cur->left;
                cur = a_first ? a : b;
            } else if (hit_a) {
                cur = a;
            } else if (hit_b) {
                cur = b;
            } else {
                if (sp == 0) return;
                cur = node_at(nodes, stack[--sp]);
            }
        }
        ++cnt.leaves;
        if (occ.filters(cur->lo, cur->hi, -cur->right))
            march_box(r, cur->lo, cur->hi, smp, st, occ);
        else
            march_box(r, cur->lo, cur->hi, smp, st);
        if (st.done || sp == 0) return;
        cur = node_at(nodes, stack[--sp]);
    }
}

// Direction octant of a ray: bit a set when d[a] < 0 (zero counts as positive).
BVH_HDI int ray_octant(const RaySegment& r) {
    return (r.d.x < 0.0f ? 1 : 0) | (r.d.y < 0.0f ? 2 : 0) | (r.d.z < 0.0f ? 4 : 0);
}

#if defined(__CUDA_ARCH__)
// CUDA: one axis row of a wide node's child bounds (W brick coordinates) in registers, read by
// one 16-byte (W = 8) or 8-byte (W = 4) read-only load; rows sit at multiples of 2W bytes in
// records of 16W bytes, so the load is aligned.
template <int W>
struct SlotRow {
    uint32_t word[W / 2];  // slot s in bits [16 (s & 1), 16 (s & 1) + 16) of word s / 2

    __device__ explicit SlotRow(const uint16_t (&row)[W]) {
        if constexpr (W == 8) {
            uint4 q = __ldg(reinterpret_cast<const uint4*>(row));
            word[0] = q.x;
            word[1] = q.y;
            word[2] = q.z;
            word[3] = q.w;
        } else {
            uint2 q = __ldg(reinterpret_cast<const uint2*>(row));
            word[0] = q.x;
            word[1] = q.y;
        }
    }
    __device__ int operator[](int s) const { return static_cast<int>((word[s >> 1] >> (16 * (s & 1))) & 0xffffu); }
};
#else
// Elsewhere the row is read in place (the loops over it vectorise as they are).
template <int W>
struct SlotRow {
    const uint16_t* row;

    explicit SlotRow(const uint16_t (&r)[W]) : row(r) {}
    int operator[](int s) const { return static_cast<int>(row[s]); }
};
#endif

// What traversal needs of a wide node besides its boxes: children and their order.
struct WideMeta {
    int32_t first_child;     // wide index of the first internal child
    uint32_t count;          // children (1..W)
    uint32_t internal_mask;  // bit s: slot s is a wide node
    uint32_t sparse_mask;    // bit s: slot s is a leaf holding empty bricks
    uint32_t order;          // packed front-to-back slots for the ray's octant (order_word)
};

// Loads the child fields and the octant's order of a wide node (CUDA: one 8-byte load for
// first_child, count, internal_mask and sparse_mask, at byte 12W + 8 kOrderBytes, a multiple of 8).
template <int W>
BVH_HDI WideMeta load_meta(const WideNode<W>& nd, int oct) {
    WideMeta m;
#if defined(__CUDA_ARCH__)
    int2 q = __ldg(reinterpret_cast<const int2*>(&nd.first_child));
    m.first_child = q.x;
    m.count = static_cast<uint32_t>(q.y) & 0xffu;
    m.internal_mask = (static_cast<uint32_t>(q.y) >> 8) & 0xffu;
    m.sparse_mask = (static_cast<uint32_t>(q.y) >> 16) & 0xffu;
#else
    m.first_child = nd.first_child;
    m.count = nd.count;
    m.internal_mask = nd.internal_mask;
    m.sparse_mask = nd.sparse_mask;
#endif
    m.order = order_word(nd, oct);
    return m;
}

// Voxel-space bounds of a child slot on one axis from its brick coordinates [lo_b, hi_b)
// (brick size B, the top clamped to the volume's extent ext on that axis).
BVH_HDI void slot_voxel_bounds(int lo_b, int hi_b, int B, float ext, float& lo, float& hi) {
    lo = static_cast<float>(lo_b * B);
    hi = min_of(static_cast<float>(hi_b * B), ext);
}

// Voxel-space bounds on axis a of child slot s of a wide node (brick size B, clamped to ext).
template <int W>
BVH_HDI void wide_slot_bounds(const WideNode<W>& nd, int a, int s, int B, float ext, float& lo, float& hi) {
    slot_voxel_bounds(nd.lo[a][s], nd.hi[a][s], B, ext, lo, hi);
}

// Voxel-space box of child slot s of a wide node (brick size B, clamped to the volume).
template <int W>
BVH_HDI void wide_child_box(const WideNode<W>& nd, int s, int B, const RaySegment& r, float lo[3], float hi[3]) {
    for (int a = 0; a < 3; ++a) wide_slot_bounds(nd, a, s, B, r.ext[a], lo[a], hi[a]);
}

// Slot-hit bits of a wide node's first `count` children (bit s: ray r hits child slot s), the
// shared form: axis by axis over all W slots (one row load per bound and axis), with the
// arithmetic of box_interval in its order, so each slot gets exactly box_interval's answer.
template <int W>
BVH_HDI uint32_t wide_slot_hits_shared(const WideNode<W>& nd, int count, int B, const RaySegment& r) {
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
        SlotRow<W> lo_row(nd.lo[a]), hi_row(nd.hi[a]);
        if (r.d[a] == 0.0f) {
            BVH_UNROLL
            for (int s = 0; s < W; ++s) {
                float lo, hi;
                slot_voxel_bounds(lo_row[s], hi_row[s], B, ext, lo, hi);
                inside[s] = inside[s] && lo <= e && (e < hi || (e == hi && hi == ext));
            }
        } else {
            BVH_UNROLL
            for (int s = 0; s < W; ++s) {
                float lo, hi;
                slot_voxel_bounds(lo_row[s], hi_row[s], B, ext, lo, hi);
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
    return slot_hits;
}

#if BVH_HOST_SIMD
// The host's form of wide_slot_hits_shared: four slots per SSE register, each lane doing the
// shared form's operations (bounds lo_b * B as float(lo_b) * B, exact for the integers of a
// volume; min_of(a, b) is _mm_min_ps(b, a), max_of(a, b) is _mm_max_ps(b, a)); the same bits
// (tests/engine/host_simd_check.cpp).
template <int W>
BVH_HDI_SAMPLE uint32_t wide_slot_hits_simd(const WideNode<W>& nd, int count, int B, const RaySegment& r) {
    constexpr int G = W / 4;  // groups of four slots
    __m128 t0[G], t1[G], inside[G];
    for (int g = 0; g < G; ++g) {
        t0[g] = _mm_setzero_ps();
        t1[g] = _mm_set1_ps(r.L);
        inside[g] = _mm_castsi128_ps(_mm_set1_epi32(-1));
    }
    const __m128 fB = _mm_set1_ps(static_cast<float>(B)), rel = _mm_set1_ps(1e-6f);
    const __m128 magnitude = _mm_castsi128_ps(_mm_set1_epi32(0x7fffffff));
    const __m128i zero = _mm_setzero_si128();
    const float* ev = &r.e.x;
    const float* iv = &r.inv.x;
    const float* xv = &r.ext.x;
    for (int a = 0; a < 3; ++a) {
        __m128 e = _mm_set1_ps(ev[a]), inv = _mm_set1_ps(iv[a]), ext = _mm_set1_ps(xv[a]);
        __m128i lo16, hi16;
        if constexpr (W == 8) {
            lo16 = _mm_loadu_si128(reinterpret_cast<const __m128i*>(nd.lo[a]));
            hi16 = _mm_loadu_si128(reinterpret_cast<const __m128i*>(nd.hi[a]));
        } else {
            lo16 = _mm_loadl_epi64(reinterpret_cast<const __m128i*>(nd.lo[a]));
            hi16 = _mm_loadl_epi64(reinterpret_cast<const __m128i*>(nd.hi[a]));
        }
        for (int g = 0; g < G; ++g) {
            __m128i lo32 = g == 0 ? _mm_unpacklo_epi16(lo16, zero) : _mm_unpackhi_epi16(lo16, zero);
            __m128i hi32 = g == 0 ? _mm_unpacklo_epi16(hi16, zero) : _mm_unpackhi_epi16(hi16, zero);
            __m128 lo = _mm_mul_ps(_mm_cvtepi32_ps(lo32), fB);
            __m128 hi = _mm_min_ps(ext, _mm_mul_ps(_mm_cvtepi32_ps(hi32), fB));
            if (r.zero_axes & (1 << a)) {
                __m128 upper = _mm_or_ps(_mm_cmplt_ps(e, hi), _mm_and_ps(_mm_cmpeq_ps(e, hi), _mm_cmpeq_ps(hi, ext)));
                inside[g] = _mm_and_ps(inside[g], _mm_and_ps(_mm_cmple_ps(lo, e), upper));
            } else {
                __m128 ta = _mm_mul_ps(_mm_sub_ps(lo, e), inv);
                __m128 tb = _mm_mul_ps(_mm_sub_ps(hi, e), inv);
                __m128 tn = _mm_min_ps(tb, ta), tf = _mm_max_ps(tb, ta);
                tn = _mm_sub_ps(tn, _mm_mul_ps(_mm_and_ps(tn, magnitude), rel));
                tf = _mm_add_ps(tf, _mm_mul_ps(_mm_and_ps(tf, magnitude), rel));
                t0[g] = _mm_max_ps(tn, t0[g]);
                t1[g] = _mm_min_ps(tf, t1[g]);
            }
        }
    }
    uint32_t slot_hits = 0;
    for (int g = 0; g < G; ++g)
        slot_hits |= static_cast<uint32_t>(_mm_movemask_ps(_mm_and_ps(inside[g], _mm_cmple_ps(t0[g], t1[g]))))
                     << (4 * g);
    return slot_hits & ((1u << count) - 1u);
}
#endif

// Tests the children of a wide node whose fields `m` holds; bit p of the result is set when
// the child at order position p is hit: the slot hits (on the host in SSE lanes), mapped to
// order positions.
template <int W>
BVH_HDI uint32_t wide_hits(const WideNode<W>& nd, const WideMeta& m, int B, const RaySegment& r, TraversalCounts& cnt) {
    ++cnt.fetches;
    int count = static_cast<int>(m.count);
    cnt.tests += count;
#if BVH_HOST_SIMD
    uint32_t slot_hits = wide_slot_hits_simd(nd, count, B, r);
#else
    uint32_t slot_hits = wide_slot_hits_shared(nd, count, B, r);
#endif
    if (slot_hits == 0) return 0;
    uint32_t mask = 0;
    for (int p = 0; p < count; ++p)
        if ((slot_hits >> order_slot<W>(m.order, p)) & 1u) mask |= 1u << p;
    return mask;
}

// Marches one ray through a wide tree (node 0 is the root; n_nodes may be 0). Children of a
// node are taken front to back by the node's order table, so samples stay in increasing k.
// While-while form as in traverse_bvh: the inner loop walks (pops, descends) to the next leaf
// child, then the leaf is marched, so the lanes of a warp march together. The fields of the
// node whose children are being taken stay in registers (`m`); a pop reloads them.
// Leaf slots that hold empty bricks (the node's sparse_mask) skip the samples in them by `occ`.
template <class T, int W, class Table>
BVH_HDI void traverse_wide(const WideNode<W>* nodes, int64_t n_nodes, int B, const BrickOccupancy& occ,
                           const RaySegment& r, const Sampler<T, Table>& smp, MarchState& st, TraversalCounts& cnt) {
    if (n_nodes == 0 || r.K == 0) return;
    int oct = ray_octant(r);
    int stack_node[kTraversalStackSize];
    uint32_t stack_mask[kTraversalStackSize];
    int sp = 0;
    int node = 0;
    WideMeta m = load_meta(nodes[0], oct);
    uint32_t mask = wide_hits(nodes[0], m, B, r, cnt);
    while (true) {
        int s;
        while (true) {
            while (mask == 0) {
                if (sp == 0) return;
                --sp;
                node = stack_node[sp];
                mask = stack_mask[sp];
                m = load_meta(nodes[node], oct);
            }
            int p = ctz32(mask);
            mask &= mask - 1;
            s = order_slot<W>(m.order, p);
            if (!((m.internal_mask >> s) & 1u)) break;
            int child = m.first_child + popc32(m.internal_mask & ((1u << s) - 1u));
            if (mask != 0) {
                stack_node[sp] = node;
                stack_mask[sp] = mask;
                ++sp;
            }
            node = child;
            m = load_meta(nodes[child], oct);
            mask = wide_hits(nodes[child], m, B, r, cnt);
        }
        float lo[3], hi[3];
        wide_child_box(nodes[node], s, B, r, lo, hi);
        ++cnt.leaves;
        if (occ.words && ((m.sparse_mask >> s) & 1u))
            march_box(r, lo, hi, smp, st, occ);
        else
            march_box(r, lo, hi, smp, st);
        if (st.done) return;
    }
}

// Capacity of the ordered traversal's priority queue.
constexpr int kOrderedQueueSize = 128;

// Best-first traversal for trees whose siblings may overlap (e.g. PLOC/obvhs trees): a
// binary min-heap keyed by the conservative entry distance pops leaves in entry order, and
// leaf boxes are disjoint bricks, so samples are still taken front to back. Nodes whose
// samples all precede k_next are dropped. Returns false if the queue overflowed (the image
// is then incomplete and the caller reports it).
template <class T, class Table>
BVH_HDI bool traverse_bvh_ordered(const Node* nodes, int64_t n_nodes, const RaySegment& r, const Sampler<T, Table>& smp,
                                  MarchState& st, TraversalCounts& cnt) {
    if (n_nodes == 0 || r.K == 0) return true;
    float key[kOrderedQueueSize];
    int val[kOrderedQueueSize];
    int size = 0;
    float t0, t1;
    ++cnt.fetches;
    ++cnt.tests;
    if (!node_interval(r, nodes[0], t0, t1)) return true;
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
            march_box(r, n.lo, n.hi, smp, st);
            if (st.done) return true;
            continue;
        }
        for (int side = 0; side < 2; ++side) {
            int child = side == 0 ? n.left : n.right;
            ++cnt.fetches;
            ++cnt.tests;
            if (!node_interval(r, nodes[child], t0, t1)) continue;
            int64_t k0, k1;
            box_sample_range(r, t0, t1, smp.dt, st.k_next, k0, k1);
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
