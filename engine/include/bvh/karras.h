// karras.h — parallel binary radix tree over sorted unique Morton codes.
// Reference: Tero Karras, "Maximizing Parallelism in the Construction of BVHs, Octrees,
// and k-d Trees", HPG 2012, Figure 4 (determineRange / findSplit), as used by Zellmann,
// Hellmann and Lang, "A Linear Time BVH Construction Algorithm for Sparse Volumes", 2019.
//
// Layout: with n leaves, internal node i (0 <= i < n-1) is node i, leaf m is node n-1+m;
// node 0 is the root (for n == 1 the single leaf is node 0).
#pragma once

#include "records.h"

namespace bvh {

// Length of the common prefix of keys[i] and keys[j]; -1 when j is outside [0, n).
template <class Key>
BVH_HDI int common_prefix(const Key* keys, int n, int i, int j) {
    if (j < 0 || j >= n) return -1;
    return clz_key(static_cast<Key>(keys[i] ^ keys[j]));
}

// Sorted leaf positions [first, last] under one internal node.
struct LeafRange {
    int32_t first;  // 0
    int32_t last;   // 4
};

// Builds internal node i: finds its key range and split, writes child links and parents
// (and, when `ranges` is set, the leaf range of node i, which the tree shaping reads).
template <class Key>
struct KarrasSplit {
    const Key* keys;
    int n;
    Node* nodes;
    int32_t* parent;              // 2n-1 entries; parent[0] = -1
    LeafRange* ranges = nullptr;  // n-1 entries, or nullptr

    BVH_HD void operator()(int i) const {
        int d = common_prefix(keys, n, i, i + 1) - common_prefix(keys, n, i, i - 1) >= 0 ? 1 : -1;
        int dmin = common_prefix(keys, n, i, i - d);
        int64_t lmax = 2;
        while (common_prefix(keys, n, i, static_cast<int>(i + lmax * d)) > dmin) lmax *= 2;
        int l = 0;
        for (int64_t t = lmax / 2; t >= 1; t /= 2) {
            if (common_prefix(keys, n, i, static_cast<int>(i + (l + t) * d)) > dmin) l += static_cast<int>(t);
        }
        int j = i + l * d;
        int dnode = common_prefix(keys, n, i, j);
        int s = 0;
        for (int div = 2;; div *= 2) {
            int t = (l + div - 1) / div;
            if (common_prefix(keys, n, i, i + (s + t) * d) > dnode) s += t;
            if (t <= 1) break;
        }
        int gamma = i + s * d + (d < 0 ? -1 : 0);
        int first = min_of(i, j), last = max_of(i, j);
        int left = (first == gamma) ? (n - 1 + gamma) : gamma;
        int right = (last == gamma + 1) ? (n - 1 + gamma + 1) : gamma + 1;
        nodes[i].left = left;
        nodes[i].right = right;
        parent[left] = i;
        parent[right] = i;
        if (ranges) ranges[i] = {first, last};
    }
};

}  // namespace bvh
