// build.cu — the LBVH pipeline after classification (Zellmann, Hellmann and Lang 2019):
// compact non-empty bricks, Morton codes, radix sort, Karras split, refit, world boxes.
// Each phase is timed on its own; a classification equal to the previous one for the
// same mode and refit variant returns the cached tree.
#include <thrust/copy.h>
#include <thrust/equal.h>
#include <thrust/fill.h>
#include <thrust/for_each.h>
#include <thrust/iterator/counting_iterator.h>
#include <thrust/sequence.h>
#include <thrust/sort.h>

#include "bvh/core_impl.h"
#include "bvh/karras.h"
#include "bvh/morton.h"
#include "bvh/refit.h"

namespace bvh {
namespace BVH_NS {

// Morton code of each compacted brick.
template <class Key>
struct BrickMorton {
    BrickGrid bg;
    const int32_t* ids;
    Key* keys;
    BVH_HD void operator()(int i) const {
        BrickCoord c = bg.coord(ids[i]);
        if constexpr (sizeof(Key) == 4)
            keys[i] = morton30(c);
        else
            keys[i] = morton63(c);
    }
};

struct FlagIsSet {
    BVH_HD bool operator()(uint8_t f) const { return f != 0; }
};

// Runs morton .. world for n >= 1 compacted bricks with keys of type Key.
template <class Key>
static void build_hierarchy(const BrickGrid& bg, const VolumeFrame& frame, thrust::device_vector<int32_t>& ids,
                            int n, RefitMode refit, TreeCore::Impl& tree, PhaseTimes& times) {
    PhaseTimer timer;
    timer.start();
    thrust::device_vector<Key> keys(n);
    thrust::device_vector<int32_t> order(n);
    thrust::for_each(thrust::device, thrust::counting_iterator<int>(0), thrust::counting_iterator<int>(n),
                     BrickMorton<Key>{bg, raw(ids), raw(keys)});
    thrust::sequence(thrust::device, order.begin(), order.end());
    times.emplace_back("morton", timer.stop());

    timer.start();
    thrust::sort_by_key(thrust::device, keys.begin(), keys.end(), order.begin());
    times.emplace_back("sort", timer.stop());

    timer.start();
    int64_t n_nodes = 2 * static_cast<int64_t>(n) - 1;
    tree.nodes.resize(n_nodes);
    tree.prims.resize(n);
    thrust::device_vector<int32_t> parent(n_nodes);
    parent[0] = -1;
    if (n > 1)
        thrust::for_each(thrust::device, thrust::counting_iterator<int>(0), thrust::counting_iterator<int>(n - 1),
                         KarrasSplit<Key>{raw(keys), n, raw(tree.nodes), raw(parent)});
    times.emplace_back("split", timer.stop());

    timer.start();
    thrust::for_each(thrust::device, thrust::counting_iterator<int>(0), thrust::counting_iterator<int>(n),
                     LeafBoxes{bg, raw(ids), raw(order), raw(tree.nodes), raw(tree.prims), n});
    if (n > 1) {
        if (refit == RefitMode::bottom_up) {
            thrust::device_vector<int32_t> arrivals(n - 1, 0);
            thrust::for_each(thrust::device, thrust::counting_iterator<int>(0), thrust::counting_iterator<int>(n),
                             RefitBottomUp{raw(tree.nodes), raw(parent), raw(arrivals), n});
        } else {
            thrust::for_each(thrust::device, thrust::counting_iterator<int>(0),
                             thrust::counting_iterator<int>(n - 1), ResetInternalBoxes{raw(tree.nodes)});
            thrust::for_each(thrust::device, thrust::counting_iterator<int>(0), thrust::counting_iterator<int>(n),
                             RefitWalkToRoot{raw(tree.nodes), raw(parent), n});
        }
    }
    times.emplace_back("refit", timer.stop());

    timer.start();
    tree.world.resize(6 * n_nodes);
    WorldBoxes wb{raw(tree.nodes), raw(tree.world), {}, {}};
    for (int a = 0; a < 3; ++a) {
        wb.origin[a] = frame.origin[a];
        wb.spacing[a] = frame.spacing[a];
    }
    thrust::for_each(thrust::device, thrust::counting_iterator<int64_t>(0),
                     thrust::counting_iterator<int64_t>(n_nodes), wb);
    times.emplace_back("world", timer.stop());
}

BuildOutput VolumeCore::build_lbvh(const TransferFunctionData& tfd, ClassifyMode mode, RefitMode refit,
                                   bool use_cache) {
    Impl& s = *impl;
    BuildOutput out;
    out.bricks_total = s.grid.count();
    int max_axis = max_of(s.grid.bnx, max_of(s.grid.bny, s.grid.bnz));
    out.key_bits = max_axis <= kMorton30MaxBricksPerAxis ? 30 : 63;
    DeviceTF tf(tfd, 0.0f);
    PhaseTimer timer;

    timer.start();
    s.classify_into_flags(tf.view, mode);
    out.times.emplace_back("classify", timer.stop());

    BuildCacheEntry& slot = s.cache[static_cast<int>(mode)][static_cast<int>(refit)];
    if (use_cache && slot.tree) {
        timer.start();
        bool same = thrust::equal(thrust::device, s.flags.begin(), s.flags.end(), slot.flags.begin());
        out.times.emplace_back("cache_check", timer.stop());
        if (same) {
            out.tree = slot.tree;
            out.cached = true;
            out.bricks_nonempty = slot.tree->brick_count();
            return out;
        }
    }

    timer.start();
    auto tree = std::make_shared<TreeCore>();
    TreeCore::Impl& t = *tree->impl;
    t.brick_ids.resize(s.grid.count());
    auto end = thrust::copy_if(thrust::device, thrust::counting_iterator<int32_t>(0),
                               thrust::counting_iterator<int32_t>(static_cast<int32_t>(s.grid.count())),
                               s.flags.begin(), t.brick_ids.begin(), FlagIsSet{});
    int n = static_cast<int>(end - t.brick_ids.begin());
    t.brick_ids.resize(n);
    out.times.emplace_back("compact", timer.stop());
    out.bricks_nonempty = n;

    if (n == 0) {
        for (const char* phase : {"morton", "sort", "split", "refit", "world"}) out.times.emplace_back(phase, 0.0);
    } else if (out.key_bits == 30) {
        build_hierarchy<uint32_t>(s.grid, s.frame, t.brick_ids, n, refit, t, out.times);
    } else {
        build_hierarchy<uint64_t>(s.grid, s.frame, t.brick_ids, n, refit, t, out.times);
    }
    out.tree = tree;
    if (use_cache) {
        slot.flags = s.flags;
        slot.tree = tree;
        slot.key_bits = out.key_bits;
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
static void karras_links_typed(const uint64_t* keys, int64_t n, std::vector<int32_t>& left,
                               std::vector<int32_t>& right, std::vector<int32_t>& parent) {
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

void karras_links(const uint64_t* keys, int64_t n, int bits, std::vector<int32_t>& left, std::vector<int32_t>& right,
                  std::vector<int32_t>& parent) {
    if (bits == 30)
        karras_links_typed<uint32_t>(keys, n, left, right, parent);
    else
        karras_links_typed<uint64_t>(keys, n, left, right, parent);
}

}  // namespace BVH_NS
}  // namespace bvh
