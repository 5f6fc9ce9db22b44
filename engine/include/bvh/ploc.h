// ploc.h — Parallel Locally-Ordered Clustering (Meister and Bittner 2018) over the non-empty
// bricks in Morton order, for CPU and CUDA from one source. Each iteration, every cluster
// finds its nearest neighbour among the `radius` clusters on either side (distance: surface
// area of the merged box), mutual nearest neighbours merge into a new node at the lower
// position, and the surviving clusters are compacted in order. Ties break by the lower
// index, so the globally closest pair is always mutual: every iteration merges at least one
// pair, and the tree is the same on every backend. The result is the common binary layout
// (internal nodes 0..n-2, root 0, allocated downwards; leaves n-1.. as in build.cu), whose
// siblings may overlap (the ordered traversal renders it).
#pragma once

#include "records.h"

namespace bvh {

// Half the surface area of the union of two node boxes; exact (integer voxel coordinates).
BVH_HDI int64_t merged_half_area(const Node& a, const Node& b) {
    int64_t e[3];
    for (int k = 0; k < 3; ++k)
        e[k] = static_cast<int64_t>(max_of(a.hi[k], b.hi[k])) - static_cast<int64_t>(min_of(a.lo[k], b.lo[k]));
    return e[0] * e[1] + e[1] * e[2] + e[2] * e[0];
}

// nn[i]: the cluster j != i within `radius` positions whose merged area with i is least (lower
// j on ties); -1 when i is alone.
struct PlocNearest {
    const Node* nodes;
    const int32_t* clusters;
    int32_t* nn;
    int m, radius;
    BVH_HD void operator()(int i) const {
        const Node& a = nodes[clusters[i]];
        int best = -1;
        int64_t best_area = 0;
        int lo = max_of(i - radius, 0), hi = min_of(i + radius, m - 1);
        for (int j = lo; j <= hi; ++j) {
            if (j == i) continue;
            int64_t area = merged_half_area(a, nodes[clusters[j]]);
            if (best < 0 || area < best_area) {
                best = j;
                best_area = area;
            }
        }
        nn[i] = best;
    }
};

// merge[i] = 1 when i is the lower of a mutual pair; keep[i] = 0 when it is the upper one.
struct PlocMutual {
    const int32_t* nn;
    int32_t* merge;
    uint8_t* keep;
    BVH_HD void operator()(int i) const {
        int j = nn[i];
        bool mutual = j >= 0 && nn[j] == i;
        merge[i] = mutual && i < j ? 1 : 0;
        keep[i] = mutual && i > j ? 0 : 1;
    }
};

// Writes the node of each merging pair at index top - offset[i] and puts it in position i.
struct PlocMerge {
    Node* nodes;
    int32_t* clusters;
    const int32_t* nn;
    const int32_t* merge;
    const int32_t* offset;  // exclusive prefix sum of merge
    int top;                // highest free internal node index
    BVH_HD void operator()(int i) const {
        if (!merge[i]) return;
        int a = clusters[i], b = clusters[nn[i]];
        int id = top - offset[i];
        Node& n = nodes[id];
        for (int k = 0; k < 3; ++k) {
            n.lo[k] = min_of(nodes[a].lo[k], nodes[b].lo[k]);
            n.hi[k] = max_of(nodes[a].hi[k], nodes[b].hi[k]);
        }
        n.left = a;
        n.right = b;
        clusters[i] = id;
    }
};

}  // namespace bvh
