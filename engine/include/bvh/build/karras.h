// karras.h — parallel binary radix tree over sorted unique Morton codes.
// Reference: Tero Karras, "Maximizing Parallelism in the Construction of BVHs, Octrees,
// and k-d Trees", HPG 2012, Figure 4 (determineRange / findSplit), as used by Zellmann,
// Hellmann and Lang, "A Linear Time BVH Construction Algorithm for Sparse Volumes", 2019.
//
// Layout: with n leaves, internal node i (0 <= i < n-1) is node i, leaf m is node n-1+m;
// node 0 is the root (for n == 1 the single leaf is node 0).
#pragma once

#include "bvh/core/records.h"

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

// Internal node i's key range, seen from i: the direction towards its other end (+1 or -1) and
// the number of keys it spans past i.
struct KeyRange {
    int direction;  // 0
    int length;     // 4
};

// Karras's determineRange: the direction is the neighbour's side that shares the longer prefix
// with keys[i]; every key of the range shares more than delta_min bits with keys[i] (delta_min: the
// prefix with the other neighbour), found by an exponential search for an upper bound on the
// length, then a binary search below it.
template <class Key>
BVH_HDI KeyRange determine_range(const Key* keys, int n, int i) {
    const int direction = common_prefix(keys, n, i, i + 1) - common_prefix(keys, n, i, i - 1) >= 0 ? 1 : -1;
    const int delta_min = common_prefix(keys, n, i, i - direction);
    int64_t length_max = 2;
    while (common_prefix(keys, n, i, static_cast<int>(i + length_max * direction)) > delta_min) length_max *= 2;
    int length = 0;
    for (int64_t step = length_max / 2; step >= 1; step /= 2) {
        if (common_prefix(keys, n, i, static_cast<int>(i + (length + step) * direction)) > delta_min)
            length += static_cast<int>(step);
    }
    return {direction, length};
}

// Karras's findSplit: the split position gamma of the range that starts at i: the keys i .. gamma
// (in key order) share more than delta_node bits with keys[i], delta_node being the prefix the
// whole range shares; a binary search with halving steps (rounded up) finds the last of them.
template <class Key>
BVH_HDI int find_split(const Key* keys, int n, int i, KeyRange range) {
    const int delta_node = common_prefix(keys, n, i, i + range.length * range.direction);
    int split = 0;
    for (int div = 2;; div *= 2) {
        const int step = (range.length + div - 1) / div;
        if (common_prefix(keys, n, i, i + (split + step) * range.direction) > delta_node) split += step;
        if (step <= 1) break;
    }
    return i + split * range.direction + (range.direction < 0 ? -1 : 0);
}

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
        const KeyRange range = determine_range(keys, n, i);
        const int j = i + range.length * range.direction;
        const int gamma = find_split(keys, n, i, range);
        const int first = min_of(i, j), last = max_of(i, j);
        // a child that is the range's only key on its side of the split is a leaf
        const int left = (first == gamma) ? (n - 1 + gamma) : gamma;
        const int right = (last == gamma + 1) ? (n - 1 + gamma + 1) : gamma + 1;
        nodes[i].left = left;
        nodes[i].right = right;
        parent[left] = i;
        parent[right] = i;
        if (ranges) ranges[i] = {first, last};
    }
};

}  // namespace bvh
