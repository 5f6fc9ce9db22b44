// build.cu — the LBVH pipeline after classification (Zellmann, Hellmann and Lang 2019):
// compact non-empty bricks, Morton codes, radix sort, Karras split, refit, the optional
// tree shaping (shape.cu: merged leaves, wide nodes), world boxes; and the PLOC builder
// (ploc.h) over the same compacted, Morton-sorted bricks.
// Each phase is timed on its own; a classification equal to the previous one for the
// same mode and refit variant returns the cached tree.
#include <cmath>

#include <thrust/copy.h>
#include <thrust/equal.h>
#include <thrust/fill.h>
#include <thrust/for_each.h>
#include <thrust/iterator/counting_iterator.h>
#include <thrust/scan.h>
#include <thrust/sequence.h>
#include <thrust/sort.h>

#include "bvh/core_impl.h"
#if !defined(__CUDACC__)
#include "bvh/cpu/build_cpu.h"
#endif

#include "bvh/backend/parallel_primitives.h"
#include "bvh/build/karras.h"
#include "bvh/build/morton.h"
#include "bvh/build/ploc.h"
#include "bvh/build/refit.h"

namespace bvh {
namespace BVH_NS {

// 30-bit Morton code of c on grid g (the CPU build's grid, build_cpu.h, looks it up in a table).
BVH_HDI uint32_t grid_morton30(const BrickGrid&, BrickCoord c) { return morton30(c); }

// Morton code of each compacted brick, and the identity order the sort permutes (one pass).
template <class Key, class Grid>
struct BrickMorton {
    Grid bg;
    const int32_t* ids;
    Key* keys;
    int32_t* order;
    BVH_HD void operator()(int i) const {
        BrickCoord c = bg.coord(ids[i]);
        if constexpr (sizeof(Key) == 4)
            keys[i] = grid_morton30(bg, c);
        else
            keys[i] = morton63(c);
        order[i] = i;
    }
};

// The brick grid of the build's Morton and leaf passes: BrickGrid on CUDA, on the CPU one whose
// coord() needs no division (build_cpu.h).
#if defined(__CUDACC__)
using BuildGrid = BrickGrid;
#else
using BuildGrid = BrickGridCpu;
#endif

template <class Key>
thrust::device_vector<Key>& key_buffer(LbvhBuilder& s);
template <>
thrust::device_vector<uint32_t>& key_buffer<uint32_t>(LbvhBuilder& s) {
    return s.keys32;
}
template <>
thrust::device_vector<uint64_t>& key_buffer<uint64_t>(LbvhBuilder& s) {
    return s.keys64;
}

// Bits of a Morton code that can be non-zero on this brick grid.
static int morton_end_bit(const BrickGrid& bg, int key_bits) {
    int most = max_of(bg.bnx, max_of(bg.bny, bg.bnz)) - 1;
    int per_axis = 0;
    while ((1 << per_axis) <= most) ++per_axis;
    return min_of(3 * max_of(per_axis, 1), key_bits);
}

// Morton codes and radix sort of n >= 1 compacted bricks (phases morton, sort); returns the
// sorted keys and the sorted position -> brick index order.
template <class Key>
static std::pair<Key*, int32_t*> morton_sort(LbvhBuilder& s, const DeviceVolume& v,
                                             const thrust::device_vector<int32_t>& ids, int n, PhaseTimes& times) {
    const BrickGrid& bg = v.grid;
    PhaseTimer timer;
    timer.start();
    thrust::device_vector<Key>& keys = key_buffer<Key>(s);
    grow(keys, 2 * static_cast<size_t>(n));
    grow(s.order, 2 * static_cast<size_t>(n));
    BrickMorton<Key, BuildGrid> morton{BuildGrid(bg), raw(ids), raw(keys), raw(s.order)};
#if defined(__CUDACC__)
    for_each_index(s, n, morton);
#endif
    times.emplace_back("morton", timer.stop());  // CPU: 0, the sort's first pass runs the Morton fill

    timer.start();
    auto sorted =
        sort_pairs<Key>(s, raw(keys), raw(s.order), n, morton_end_bit(bg, sizeof(Key) == 4 ? 30 : 63), morton);
    times.emplace_back("sort", timer.stop());
    return sorted;
}

// The world boxes of tree's nodes (tree.world holds 6 floats per node).
static WorldBoxes world_boxes(const DeviceVolume& v, TreeCore::Impl& tree) {
    WorldBoxes wb{raw(tree.nodes), raw(tree.world), {}, {}};
    for (int a = 0; a < 3; ++a) {
        wb.origin[a] = v.frame.origin[a];
        wb.spacing[a] = v.frame.spacing[a];
    }
    return wb;
}

// Runs morton .. world for n >= 1 compacted bricks with keys of type Key.
template <class Key>
static void build_hierarchy(LbvhBuilder& s, const DeviceVolume& v, thrust::device_vector<int32_t>& ids, int n,
                            RefitMode refit, const ShapeOptions& shape, TreeCore::Impl& tree, PhaseTimes& times) {
    const BrickGrid& bg = v.grid;
    auto sorted = morton_sort<Key>(s, v, ids, n, times);
    check_interrupt_after(n);
    PhaseTimer timer;
    timer.start();
    int64_t n_nodes = 2 * static_cast<int64_t>(n) - 1;
    tree.nodes.resize(n_nodes);
    tree.prims.resize(n);
    grow(s.parent, n_nodes);
    if (shape.shaped()) grow(s.leaf_ranges, static_cast<size_t>(n));
    const LeafBoxesOn<BuildGrid> leaves{BuildGrid(bg), raw(ids), sorted.second, raw(tree.nodes), raw(tree.prims), n};
#if defined(__CUDACC__)
    thrust::fill_n(s.async_policy(), s.parent.begin(), 1, -1);
    if (n > 1)
        thrust::for_each(s.async_policy(), thrust::counting_iterator<int>(0), thrust::counting_iterator<int>(n - 1),
                         KarrasSplit<Key>{sorted.first, n, raw(tree.nodes), raw(s.parent),
                                          shape.shaped() ? raw(s.leaf_ranges) : nullptr});
    constexpr bool fused = false, fused_world = false;
#else
    // The same links, parents and leaf ranges in O(n), chunked over the threads; the bottom-up refit
    // (leaf boxes, boxes, and an unshaped tree's world boxes) runs in the same pass (build_cpu.h), so
    // its time counts in "split" and the refit and world phases time what is left of them.
    const bool fused = refit == RefitMode::bottom_up && n > 1, fused_world = fused && !shape.shaped();
    if (fused_world) tree.world.resize(6 * n_nodes);
    if (n > 1) grow(s.split_work, 4 * static_cast<size_t>(n - 1));
    split_refit_cpu(sorted.first, n, leaves, world_boxes(v, tree), fused, fused_world,
                    shape.shaped() || !fused ? raw(s.parent) : nullptr, shape.shaped() ? raw(s.leaf_ranges) : nullptr,
                    raw(s.split_work));
#endif
    times.emplace_back("split", timer.stop());
    check_interrupt_after(n);

    timer.start();
    if (!fused) for_each_index(s, n, leaves);
    if (n > 1 && !fused) {
        if (refit == RefitMode::bottom_up) {
#if defined(__CUDACC__)
            grow(s.arrivals, n - 1);
            thrust::fill_n(s.async_policy(), s.arrivals.begin(), n - 1, 0);
            thrust::for_each(s.async_policy(), thrust::counting_iterator<int>(0), thrust::counting_iterator<int>(n),
                             RefitBottomUp{raw(tree.nodes), raw(s.parent), raw(s.arrivals), n});
#endif
        } else {
            for_each_index(s, n - 1, ResetInternalBoxes{raw(tree.nodes)});
            for_each_index(s, n, RefitWalkToRoot{raw(tree.nodes), raw(s.parent), n});
        }
    }
    times.emplace_back("refit", timer.stop());
    check_interrupt_after(n);

    timer.start();
    if (shape.shaped()) s.shape_tree(tree, n, bg, shape);
    times.emplace_back("shape", shape.shaped() ? timer.stop() : 0.0);
    check_interrupt_after(n);

    timer.start();
    n_nodes = static_cast<int64_t>(tree.nodes.size());
    tree.world.resize(6 * n_nodes);
    if (!fused_world) for_each_index(s, n_nodes, world_boxes(v, tree));
    times.emplace_back("world", timer.stop());
}

// A new tree on the pool's spare storage (if any); released, it leaves its storage there.
static std::shared_ptr<TreeCore> pooled_tree(LbvhBuilder& s) {
    std::weak_ptr<TreeStoragePool> weak = s.tree_pool;
    auto* tree = new TreeCore;
    {
        std::lock_guard<std::mutex> lock(s.tree_pool->mutex);
        if (s.tree_pool->spare) tree->impl = std::move(s.tree_pool->spare);
    }
    return std::shared_ptr<TreeCore>(tree, [weak](TreeCore* t) {
        if (auto pool = weak.lock()) {
            std::lock_guard<std::mutex> lock(pool->mutex);
            if (!pool->spare) pool->spare = std::move(t->impl);
        }
        delete t;
    });
}

// Compacts the bricks flagged in `flags` into t.brick_ids (phase compact); returns their number.
static int compact_bricks(LbvhBuilder& s, const thrust::device_vector<uint8_t>& flags, TreeCore::Impl& t,
                          PhaseTimes& times) {
    PhaseTimer timer;
    timer.start();
    int n = static_cast<int>(compact_flags(s, flags, s.compacted, t.brick_ids));  // CPU: in the pooled storage
    times.emplace_back("compact", timer.stop());
    check_interrupt_after(static_cast<int64_t>(flags.size()));
    return n;
}

// The CUDA clustering iterations after PlocInit (ploc.h): while more than kPlocFinish clusters
// may remain, batches of iterations of two kernels each (flags, emit), sized by the last count
// read back (an upper bound: blocks past the true count, read on the device, return); the
// count is read back only after each batch, and a batch is as long as the last one's rate of
// reduction predicts it takes to reach kPlocFinish; then one single-block kernel finishes.
// Launches and host syncs per build (read from the code): PlocInit, 2 per iteration above
// kPlocFinish, 1 finisher; one read-back per batch (typically 2-3). The former loop took about
// 7 launches (3 for_each, exclusive_scan and copy_if with 2 kernels each) and one read-back
// per iteration, over every iteration. An iteration removes about 20% of the clusters (a
// replay on 82k random bricks: 43 iterations at r8, 51 at r16, 16 and 20 of them above 2048),
// so at ~205k bricks, r8: ~48 iterations, ~21 above 2048: before ~340 launches + ~48 syncs
// (~1.5-2.5 ms of overhead alone), now ~44 launches + ~3 syncs (~0.2-0.25 ms).
#if defined(__CUDACC__)
static void ploc_iterations(LbvhBuilder& s, TreeCore::Impl& t, int n, int radius) {
    int32_t* count = raw(s.ploc_count);
    int parity = 0, bound = n, batch = 4;
    while (bound > kPlocFinish) {
        unsigned blocks = static_cast<unsigned>((bound + kPlocTile - 1) / kPlocTile);
        for (int r = 0; r < batch; ++r) {
            ploc_flags_kernel<<<blocks, kPlocTile>>>(raw(t.nodes), raw(s.ploc_clusters), raw(s.ploc_nn),
                                                     raw(s.ploc_flags), raw(s.ploc_sums), count + parity, radius);
            ploc_emit_kernel<<<blocks, kPlocTile>>>(raw(t.nodes), raw(s.ploc_clusters), raw(s.ploc_next),
                                                    raw(s.ploc_nn), raw(s.ploc_flags), raw(s.ploc_sums), count + parity,
                                                    count + (parity ^ 1));
            s.ploc_clusters.swap(s.ploc_next);
            parity ^= 1;
        }
        int before = bound;
        cuda_check(cudaMemcpy(&bound, count + parity, sizeof(int32_t), cudaMemcpyDeviceToHost), "PLOC count");
        check_interrupt_after(before);
        if (bound > kPlocFinish) {
            double per_batch = std::log(static_cast<double>(before) / bound);
            double needed = std::ceil(batch * std::log(static_cast<double>(bound) / kPlocFinish) / per_batch);
            batch = static_cast<int>(min_of(max_of(needed, 1.0), 64.0));
        }
    }
    if (bound > 1)
        ploc_finish_kernel<<<1, kPlocFinishThreads>>>(raw(t.nodes), raw(s.ploc_clusters), count + parity, radius);
    cuda_check(cudaGetLastError(), "PLOC kernels");
}
#else
// The CPU clustering iterations after PlocInit: the same two passes per iteration, tile by
// tile (OpenMP over tiles), with the tile sums scanned on the host.
static void ploc_iterations(LbvhBuilder& s, TreeCore::Impl& t, int n, int radius) {
    int m = n;
    while (m > 1) {
        int tiles = (m + kPlocTile - 1) / kPlocTile;
        auto first = thrust::counting_iterator<int>(0);
        PlocTileFlags pass{raw(t.nodes), raw(s.ploc_clusters), raw(s.ploc_nn), raw(s.ploc_flags), raw(s.ploc_sums), m,
                           radius};
        double tile_work = static_cast<double>(kPlocTile) * 2.0 * min_of(radius, m);  // distance tests of a tile
        run_banded(tiles, interrupt_band(tile_work), [&](int64_t begin, int64_t end) {
            thrust::for_each(s.async_policy(), first + static_cast<int>(begin), first + static_cast<int>(end), pass);
        });
        PlocCount total = 0, *sums = raw(s.ploc_sums);
        for (int k = 0; k < tiles; ++k) {
            PlocCount sum = sums[k];
            sums[k] = total;
            total += sum;
        }
        thrust::for_each(s.async_policy(), first, first + tiles,
                         PlocTileEmit{raw(t.nodes), raw(s.ploc_clusters), raw(s.ploc_next), raw(s.ploc_nn),
                                      raw(s.ploc_flags), raw(s.ploc_sums), m});
        m -= ploc_removed(total);
        s.ploc_clusters.swap(s.ploc_next);
        check_interrupt_after(m);
    }
}
#endif

// PLOC clustering (ploc.h) of n >= 1 bricks sorted by Morton code: leaves, then iterations of
// nearest neighbours, mutual merges and compaction until one cluster (phase cluster).
template <class Key>
static void ploc_hierarchy(LbvhBuilder& s, const DeviceVolume& v, TreeCore::Impl& t, int n, int radius,
                           PhaseTimes& times) {
    auto sorted = morton_sort<Key>(s, v, t.brick_ids, n, times);
    check_interrupt_after(n);
    PhaseTimer timer;
    timer.start();
    t.nodes.resize(2 * static_cast<int64_t>(n) - 1);
    t.prims.resize(n);
    auto first = thrust::counting_iterator<int>(0);
    thrust::for_each(s.async_policy(), first, first + n,
                     LeafBoxes{v.grid, raw(t.brick_ids), sorted.second, raw(t.nodes), raw(t.prims), n});
    for (auto* v : {&s.ploc_clusters, &s.ploc_next, &s.ploc_nn}) grow(*v, n);
    grow(s.ploc_count, 2);
    grow(s.ploc_flags, n);
    grow(s.ploc_sums, static_cast<size_t>((n + kPlocTile - 1) / kPlocTile));
    thrust::for_each(s.async_policy(), first, first + n, PlocInit{raw(s.ploc_clusters), raw(s.ploc_count), n});
    ploc_iterations(s, t, n, radius);
    times.emplace_back("cluster", timer.stop());
}

// Counts and key width of a build, and its classification into the classifier's flags (phase
// classify).
static BuildOutput classify_for_build(VolumeCore::Impl& s, const TransferFunctionData& tfd, ClassifyMode mode) {
    const BrickGrid& grid = s.volume.grid;
    BuildOutput out;
    out.bricks_total = grid.count();
    int max_axis = max_of(grid.bnx, max_of(grid.bny, grid.bnz));
    out.key_bits = max_axis <= kMorton30MaxBricksPerAxis ? 30 : 63;
    out.times.emplace_back("classify", s.classifier.classify_timed(s.volume, tfd, mode));
    check_interrupt_after(out.bricks_total);
    return out;
}

BuildOutput VolumeCore::build_ploc(const TransferFunctionData& tfd, ClassifyMode mode, int radius) {
    if (radius < 1 || radius > kMaxPlocRadius)
        throw std::invalid_argument("PLOC search radius must be in [1, " + std::to_string(kMaxPlocRadius) + "]");
    BuildOutput out = classify_for_build(*impl, tfd, mode);
    LbvhBuilder& s = impl->lbvh;
    auto tree = std::make_shared<TreeCore>();
    TreeCore::Impl& t = *tree->impl;
    int n = compact_bricks(s, impl->classifier.flags, t, out.times);
    out.bricks_nonempty = n;
    if (n == 0) {
        for (const char* phase : {"morton", "sort", "cluster"}) out.times.emplace_back(phase, 0.0);
    } else if (out.key_bits == 30) {
        ploc_hierarchy<uint32_t>(s, impl->volume, t, n, radius, out.times);
    } else {
        ploc_hierarchy<uint64_t>(s, impl->volume, t, n, radius, out.times);
    }
    out.tree = tree;
    return out;
}

BuildOutput VolumeCore::build_lbvh(const TransferFunctionData& tfd, ClassifyMode mode, RefitMode refit, bool use_cache,
                                   const ShapeOptions& shape) {
    const BrickGrid& grid = impl->volume.grid;
    int most = max_of(grid.bnx, max_of(grid.bny, grid.bnz));
    if (shape.width > 2 && most > kMaxWideBricksPerAxis)
        throw std::invalid_argument("a wide tree stores child boxes as uint16 brick coordinates: at most " +
                                    std::to_string(kMaxWideBricksPerAxis) + " bricks per axis, this volume has " +
                                    std::to_string(most) + "; build a binary tree (width 2) or use larger bricks");
    BuildOutput out = classify_for_build(*impl, tfd, mode);
    LbvhBuilder& s = impl->lbvh;
    const thrust::device_vector<uint8_t>& flags = impl->classifier.flags;
    PhaseTimer timer;

    BuildCacheEntry& slot = s.cache.slot(mode, refit);
    if (use_cache && slot.tree && slot.shape == shape) {
        timer.start();
        bool same = thrust::equal(s.policy(), flags.begin(), flags.end(), slot.flags.begin());
        out.times.emplace_back("cache_check", timer.stop());
        if (same) {
            out.tree = slot.tree;
            out.cached = true;
            out.bricks_nonempty = slot.tree->brick_count();
            return out;
        }
    }

    auto tree = pooled_tree(s);
    TreeCore::Impl& t = *tree->impl;
    t.width = 2;  // a pooled tree's storage may hold another shape: nothing of it is traversed
    t.wide4.clear();
    t.wide8.clear();
    t.wide_leaves.clear();
    t.occupancy.clear();
    int n = compact_bricks(s, flags, t, out.times);
    out.bricks_nonempty = n;

    if (n == 0) {
        for (const char* phase : {"morton", "sort", "split", "refit", "shape", "world"})
            out.times.emplace_back(phase, 0.0);
        t.nodes.clear();
        t.prims.clear();
        t.world.clear();
        t.width = shape.width;
    } else if (out.key_bits == 30) {
        build_hierarchy<uint32_t>(s, impl->volume, t.brick_ids, n, refit, shape, t, out.times);
    } else {
        build_hierarchy<uint64_t>(s, impl->volume, t.brick_ids, n, refit, shape, t, out.times);
    }
    out.tree = tree;
    if (use_cache) {
        slot.flags = flags;
        slot.tree = tree;
        slot.shape = shape;
    }
    return out;
}

// Morton code of explicit coordinates (test hook).
template <class Key>
struct CoordMorton {
    const int32_t* xyz;
    uint64_t* out;
    BVH_HD void operator()(int64_t i) const {
        BrickCoord c{xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]};
        if constexpr (sizeof(Key) == 4)
            out[i] = morton30(c);
        else
            out[i] = morton63(c);
    }
};

std::vector<uint64_t> morton_codes(const int32_t* xyz, int64_t n, int bits) {
    thrust::device_vector<int32_t> c(xyz, xyz + 3 * n);
    thrust::device_vector<uint64_t> codes(n);
    auto first = thrust::counting_iterator<int64_t>(0);
    if (bits == 30)
        thrust::for_each(thrust::device, first, first + n, CoordMorton<uint32_t>{raw(c), raw(codes)});
    else
        thrust::for_each(thrust::device, first, first + n, CoordMorton<uint64_t>{raw(c), raw(codes)});
    std::vector<uint64_t> out(n);
    thrust::copy(codes.begin(), codes.end(), out.begin());
    return out;
}

template <class Key>
static void karras_links_typed(const uint64_t* keys, int64_t n, std::vector<int32_t>& left, std::vector<int32_t>& right,
                               std::vector<int32_t>& parent) {
    thrust::host_vector<Key> hk(n);
    for (int64_t i = 0; i < n; ++i) hk[i] = static_cast<Key>(keys[i]);
    thrust::device_vector<Key> dk = hk;
    int64_t m = n > 0 ? 2 * n - 1 : 0;
    thrust::device_vector<Node> nodes(m);
    thrust::device_vector<int32_t> par(m, -1);
    if (n > 1)
        thrust::for_each(thrust::device, thrust::counting_iterator<int>(0),
                         thrust::counting_iterator<int>(static_cast<int>(n - 1)),
                         KarrasSplit<Key>{raw(dk), static_cast<int>(n), raw(nodes), raw(par)});
    thrust::host_vector<Node> hn = nodes;
    left.assign(m, -1);
    right.assign(m, -1);
    for (int64_t i = 0; i + 1 < n; ++i) {
        left[i] = hn[i].left;
        right[i] = hn[i].right;
    }
    parent.resize(m);
    thrust::copy(par.begin(), par.end(), parent.begin());
}

int64_t set_parallel_min_items(int64_t n) {
#if defined(__CUDACC__)
    (void)n;
    return 0;
#else
    return parallel_min_items_setting().exchange(n < 1 ? 1 : n);
#endif
}

void karras_links(const uint64_t* keys, int64_t n, int bits, std::vector<int32_t>& left, std::vector<int32_t>& right,
                  std::vector<int32_t>& parent) {
    if (bits == 30)
        karras_links_typed<uint32_t>(keys, n, left, right, parent);
    else
        karras_links_typed<uint64_t>(keys, n, left, right, parent);
}

}  // namespace BVH_NS
}  // namespace bvh
