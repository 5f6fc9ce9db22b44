// refit.h — bottom-up computation of node boxes for a Karras tree.
//
// `RefitBottomUp` is the O(n) scheme (Karras 2012, section 4; Apetrei 2014): one thread per
// leaf walks towards the root; at each internal node an atomic counter lets the first
// child to arrive stop and the second one merge both child boxes and continue. The
// acquire/release atomics (libcu++ `cuda::atomic_ref`, device scope, same code on the CPU)
// make the first child's box visible to the second.
//
// `RefitWalkToRoot` is the variant of Zellmann, Hellmann and Lang 2019: every leaf walks all
// the way to the root and widens each ancestor with atomic min/max (O(n log n) atomics).
// Box coordinates are non-negative voxel-space values, so their float bit patterns order
// like signed integers and integer atomics compute float min/max exactly.
#pragma once

#include <cuda/atomic>
#include "bvh/core/bricks.h"
#include "bvh/core/records.h"

namespace bvh {

// Writes the box of leaf m (node n-1+m) from the brick it holds; prims[m] = m. Grid: a BrickGrid
// or one with the same coord() and box() (the CPU build's BrickGridCpu).
template <class Grid>
struct LeafBoxesOn {
    Grid grid;
    const int32_t* brick_ids;  // compacted linear brick ids (BrickSet order)
    const int32_t* order;      // sorted position -> BrickSet index
    Node* nodes;
    int32_t* prims;
    int n;

    BVH_HD void operator()(int m) const {
        Node& leaf = nodes[n - 1 + m];
        grid.box(grid.coord(brick_ids[order[m]]), leaf.lo, leaf.hi);
        leaf.left = m;
        leaf.right = -1;
        prims[m] = order[m];
    }
};
using LeafBoxes = LeafBoxesOn<BrickGrid>;

// Second-arriving child merges; the first one stops (one thread per leaf).
struct RefitBottomUp {
    Node* nodes;
    const int32_t* parent;
    int32_t* arrivals;  // n-1 counters, zero on entry
    int n;

    BVH_HD void operator()(int m) const {
        int node = parent[n - 1 + m];
        while (node >= 0) {
            cuda::atomic_ref<int32_t, cuda::thread_scope_device> counter(arrivals[node]);
            if (counter.fetch_add(1, cuda::memory_order_acq_rel) == 0) return;
            const Node& a = nodes[nodes[node].left];
            const Node& b = nodes[nodes[node].right];
            for (int k = 0; k < 3; ++k) {
                nodes[node].lo[k] = min_of(a.lo[k], b.lo[k]);
                nodes[node].hi[k] = max_of(a.hi[k], b.hi[k]);
            }
            cuda::atomic_thread_fence(cuda::memory_order_release, cuda::thread_scope_device);
            node = parent[node];
        }
    }
};

// Sets internal boxes empty (lo = +inf, hi = 0) before `RefitWalkToRoot`.
struct ResetInternalBoxes {
    Node* nodes;
    BVH_HD void operator()(int i) const {
        for (int k = 0; k < 3; ++k) {
            nodes[i].lo[k] = INFINITY;
            nodes[i].hi[k] = 0.0f;
        }
    }
};

// Every leaf widens all its ancestors with atomic min/max on the float bit patterns.
struct RefitWalkToRoot {
    Node* nodes;
    const int32_t* parent;
    int n;

    BVH_HD void operator()(int m) const {
        const Node& leaf = nodes[n - 1 + m];
        int32_t lo[3], hi[3];
        for (int k = 0; k < 3; ++k) {
            lo[k] = float_bits(leaf.lo[k]);
            hi[k] = float_bits(leaf.hi[k]);
        }
        for (int node = parent[n - 1 + m]; node >= 0; node = parent[node]) {
            for (int k = 0; k < 3; ++k) {
                cuda::atomic_ref<int32_t, cuda::thread_scope_device> l(*reinterpret_cast<int32_t*>(&nodes[node].lo[k]));
                cuda::atomic_ref<int32_t, cuda::thread_scope_device> h(*reinterpret_cast<int32_t*>(&nodes[node].hi[k]));
                l.fetch_min(lo[k], cuda::memory_order_relaxed);
                h.fetch_max(hi[k], cuda::memory_order_relaxed);
            }
        }
    }

    static BVH_HDI int32_t float_bits(float f) {
        union {
            float f;
            int32_t i;
        } u;
        u.f = f;
        return u.i;
    }
};

// Maps voxel-space node boxes to world space: world = origin + voxel * spacing.
struct WorldBoxes {
    const Node* nodes;
    float* world;  // 6 floats per node: lo.xyz, hi.xyz
    double origin[3];
    double spacing[3];

    BVH_HD void operator()(int i) const {
        for (int k = 0; k < 3; ++k) {
            world[6 * i + k] = static_cast<float>(origin[k] + spacing[k] * nodes[i].lo[k]);
            world[6 * i + 3 + k] = static_cast<float>(origin[k] + spacing[k] * nodes[i].hi[k]);
        }
    }
};

}  // namespace bvh
