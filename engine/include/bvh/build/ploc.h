// ploc.h — Parallel Locally-Ordered Clustering (Meister and Bittner 2018) over the non-empty
// bricks in Morton order, for CPU and CUDA from one source. Each iteration, every cluster
// finds its nearest neighbour among the `radius` clusters on either side (distance: surface
// area of the merged box), mutual nearest neighbours merge into a new node at the lower
// position, and the surviving clusters are compacted in order. Ties break by the lower
// index, so the globally closest pair is always mutual: every iteration merges at least one
// pair, and the tree is the same on every backend. The result is the common binary layout
// (internal nodes 0..n-2, root 0, allocated downwards; leaves n-1.. as in build.cu), whose
// siblings may overlap (the ordered traversal renders it).
//
// An iteration over m clusters runs in tiles of kPlocTile clusters, in two passes that both
// backends share (the functions below; build.cu drives them):
//   flags: nn[i] for the tile, then whether i is the lower (merges) or upper (removed) end of
//          a mutual pair; a partner outside the tile has its nearest neighbour computed again,
//          so no pass over all nn is needed; the tile's packed counts go to sums[tile];
//   emit:  with `before` = the packed counts of all clusters before i (tile prefix plus the
//          in-tile prefix), the merge of i writes node m-2-merges(before) (the highest free
//          internal node is always m-2), and a surviving cluster moves to i-removed(before).
// The iteration's survivor count m-removed(total) stays in device memory (count[]), so on
// CUDA the host launches iterations without reading it back (see ploc_hierarchy in build.cu),
// and the last clusters (at most kPlocFinish) finish in one single-block kernel (below).
#pragma once

#include "bvh/core/records.h"

#if defined(__CUDACC__)
#include <cub/block/block_reduce.cuh>
#include <cub/block/block_scan.cuh>
#endif

namespace bvh {

// Clusters per tile of an iteration (the CUDA block of the iteration kernels).
constexpr int kPlocTile = 256;

// Packed per-cluster counts: merges (lower end of a mutual pair) in the low 32 bits, removed
// (upper end) in the high 32 bits; sums of them add both counts at once.
using PlocCount = uint64_t;

// The packed count of one cluster.
BVH_HDI PlocCount ploc_count(bool merges, bool removed) {
    return static_cast<PlocCount>(merges ? 1 : 0) | (static_cast<PlocCount>(removed ? 1 : 0) << 32);
}
// Merges in a packed count.
BVH_HDI int ploc_merges(PlocCount c) { return static_cast<int>(c & 0xffffffffu); }
// Removed clusters in a packed count.
BVH_HDI int ploc_removed(PlocCount c) { return static_cast<int>(c >> 32); }

// Half the surface area of the union of two node boxes; exact (integer voxel coordinates).
BVH_HDI int64_t merged_half_area(const Node& a, const Node& b) {
    int64_t e[3];
    for (int k = 0; k < 3; ++k)
        e[k] = static_cast<int64_t>(max_of(a.hi[k], b.hi[k])) - static_cast<int64_t>(min_of(a.lo[k], b.lo[k]));
    return e[0] * e[1] + e[1] * e[2] + e[2] * e[0];
}

// The cluster j != i within `radius` positions of i (of m) whose merged area with i is least
// (lower j on ties); -1 when i is alone.
BVH_HDI int ploc_nearest(const Node* nodes, const int32_t* clusters, int i, int m, int radius) {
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
    return best;
}

// The packed count of cluster i whose nearest neighbour is j, given j's nearest neighbour nn_j.
BVH_HDI PlocCount ploc_flag(int i, int j, int nn_j) {
    bool mutual = j >= 0 && nn_j == i;
    return ploc_count(mutual && i < j, mutual && i > j);
}

// The emit pass for cluster i (nearest neighbour j, packed count flag, packed counts of the
// clusters before it `before`) of an iteration over m clusters: writes the merged node and
// the cluster's place in `next`.
BVH_HDI void ploc_emit(Node* nodes, const int32_t* clusters, int32_t* next, int i, int j, PlocCount flag,
                       PlocCount before, int m) {
    if (ploc_removed(flag)) return;
    int c = clusters[i];
    if (ploc_merges(flag)) {
        int id = m - 2 - ploc_merges(before);
        int b = clusters[j];
        Node& n = nodes[id];
        for (int k = 0; k < 3; ++k) {
            n.lo[k] = min_of(nodes[c].lo[k], nodes[b].lo[k]);
            n.hi[k] = max_of(nodes[c].hi[k], nodes[b].hi[k]);
        }
        n.left = c;
        n.right = b;
        c = id;
    }
    next[i - ploc_removed(before)] = c;
}

// Leaf n-1+i is cluster i at the start; count[0] = n.
struct PlocInit {
    int32_t* clusters;
    int32_t* count;
    int n;
    BVH_HD void operator()(int i) const {
        clusters[i] = n - 1 + i;
        if (i == 0) count[0] = n;
    }
};

// The flags pass of one tile on the CPU (the CUDA kernel below runs a tile per block).
struct PlocTileFlags {
    const Node* nodes;
    const int32_t* clusters;
    int32_t* nn;
    PlocCount* flags;
    PlocCount* sums;
    int m, radius;
    BVH_HD void operator()(int tile) const {
        int base = tile * kPlocTile, end = min_of(base + kPlocTile, m);
        for (int i = base; i < end; ++i) nn[i] = ploc_nearest(nodes, clusters, i, m, radius);
        PlocCount sum = 0;
        for (int i = base; i < end; ++i) {
            int j = nn[i];
            int nn_j = j < 0 ? -1 : j >= base && j < end ? nn[j] : ploc_nearest(nodes, clusters, j, m, radius);
            flags[i] = ploc_flag(i, j, nn_j);
            sum += flags[i];
        }
        sums[tile] = sum;
    }
};

// The emit pass of one tile on the CPU, `prefix` holding the exclusive scan of the tile sums.
struct PlocTileEmit {
    Node* nodes;
    const int32_t* clusters;
    int32_t* next;
    const int32_t* nn;
    const PlocCount* flags;
    const PlocCount* prefix;
    int m;
    BVH_HD void operator()(int tile) const {
        int base = tile * kPlocTile, end = min_of(base + kPlocTile, m);
        PlocCount before = prefix[tile];
        for (int i = base; i < end; ++i) {
            ploc_emit(nodes, clusters, next, i, nn[i], flags[i], before, m);
            before += flags[i];
        }
    }
};

#if defined(__CUDACC__)
// Clusters the single-block finishing kernel handles (threads times items per thread).
constexpr int kPlocFinishThreads = 1024, kPlocFinishItems = 2, kPlocFinish = kPlocFinishThreads * kPlocFinishItems;

// The flags pass of one iteration, a tile per block; m = *count (the grid covers at least m).
static __global__ void __launch_bounds__(kPlocTile)
    ploc_flags_kernel(const Node* nodes, const int32_t* clusters, int32_t* nn, PlocCount* flags, PlocCount* sums,
                      const int32_t* count, int radius) {
    __shared__ int32_t tile_nn[kPlocTile];
    using Reduce = cub::BlockReduce<PlocCount, kPlocTile>;
    __shared__ typename Reduce::TempStorage reduce;
    int m = *count, base = static_cast<int>(blockIdx.x) * kPlocTile;
    if (base >= m) return;
    int end = min_of(base + kPlocTile, m), i = base + static_cast<int>(threadIdx.x);
    int j = i < end ? ploc_nearest(nodes, clusters, i, m, radius) : -1;
    tile_nn[threadIdx.x] = j;
    __syncthreads();
    PlocCount flag = 0;
    if (i < end) {
        int nn_j = j < 0 ? -1 : j >= base && j < end ? tile_nn[j - base] : ploc_nearest(nodes, clusters, j, m, radius);
        flag = ploc_flag(i, j, nn_j);
        nn[i] = j;
        flags[i] = flag;
    }
    PlocCount sum = Reduce(reduce).Sum(flag);
    if (threadIdx.x == 0) sums[blockIdx.x] = sum;
}

// The emit pass of one iteration, a tile per block: the tile's prefix is the sum of the
// earlier tiles' sums (each block adds them up itself), the in-tile prefix a block scan; the
// last tile writes the survivor count to *count_next.
static __global__ void __launch_bounds__(kPlocTile)
    ploc_emit_kernel(Node* nodes, const int32_t* clusters, int32_t* next, const int32_t* nn, const PlocCount* flags,
                     const PlocCount* sums, const int32_t* count, int32_t* count_next) {
    using Reduce = cub::BlockReduce<PlocCount, kPlocTile>;
    using Scan = cub::BlockScan<PlocCount, kPlocTile>;
    __shared__ union {
        typename Reduce::TempStorage reduce;
        typename Scan::TempStorage scan;
    } temp;
    int m = *count, tile = static_cast<int>(blockIdx.x), base = tile * kPlocTile;
    if (base >= m) return;
    int end = min_of(base + kPlocTile, m), i = base + static_cast<int>(threadIdx.x);
    PlocCount earlier = 0;
    for (int t = static_cast<int>(threadIdx.x); t < tile; t += kPlocTile) earlier += sums[t];
    PlocCount prefix = Reduce(temp.reduce).Sum(earlier);  // valid in thread 0
    __shared__ PlocCount tile_prefix;
    if (threadIdx.x == 0) tile_prefix = prefix;
    __syncthreads();
    prefix = tile_prefix;
    PlocCount flag = i < end ? flags[i] : 0, before, total;
    Scan(temp.scan).ExclusiveSum(flag, before, total);
    if (i < end) ploc_emit(nodes, clusters, next, i, nn[i], flag, prefix + before, m);
    if (end == m && threadIdx.x == 0) *count_next = m - ploc_removed(prefix + total);
}

// All remaining iterations from m = *count <= kPlocFinish clusters down to one, in one block
// of kPlocFinishThreads threads (the cluster list in shared memory; items blocked per thread).
static __global__ void __launch_bounds__(kPlocFinishThreads)
    ploc_finish_kernel(Node* nodes, const int32_t* clusters, const int32_t* count, int radius) {
    __shared__ int32_t lists[2][kPlocFinish];
    __shared__ int32_t all_nn[kPlocFinish];
    using Scan = cub::BlockScan<PlocCount, kPlocFinishThreads>;
    __shared__ typename Scan::TempStorage scan;
    int m = *count;
    for (int i = static_cast<int>(threadIdx.x); i < m; i += kPlocFinishThreads) lists[0][i] = clusters[i];
    __syncthreads();
    int32_t* cur = lists[0];
    int32_t* nxt = lists[1];
    int first = static_cast<int>(threadIdx.x) * kPlocFinishItems;
    while (m > 1) {
        for (int k = 0; k < kPlocFinishItems; ++k)
            if (first + k < m) all_nn[first + k] = ploc_nearest(nodes, cur, first + k, m, radius);
        __syncthreads();
        PlocCount flag[kPlocFinishItems], before[kPlocFinishItems], total;
        for (int k = 0; k < kPlocFinishItems; ++k) {
            int i = first + k, j = i < m ? all_nn[i] : -1;
            flag[k] = i < m ? ploc_flag(i, j, j < 0 ? -1 : all_nn[j]) : 0;
        }
        Scan(scan).ExclusiveSum(flag, before, total);
        for (int k = 0; k < kPlocFinishItems; ++k)
            if (first + k < m) ploc_emit(nodes, cur, nxt, first + k, all_nn[first + k], flag[k], before[k], m);
        m -= ploc_removed(total);
        int32_t* t = cur;
        cur = nxt;
        nxt = t;
        __syncthreads();
    }
}
#endif

}  // namespace bvh
