// render_maps.h — the per-transfer-function maps a render reads beside the tree, made and kept for
// the last transfer function and step a render asked for: the naive marcher's range-mode brick
// occupancy (OccupancyOfRanges, brick_occupancy.h) and, on the CPU, the cell map
// (cell_occupancy.h). Both depend on the volume (read-only after construction), the table, its
// domain and the step only, so a render with the same ones reuses them, as VTK's fixed-point ray
// caster refills its block flags only when the transfer function changes. Included only from .cu
// files.
#pragma once

#include <thrust/device_vector.h>
#include <thrust/for_each.h>
#include <thrust/iterator/counting_iterator.h>

#include <vector>

#include "bvh/api.h"
#include "bvh/backend/device_support.h"
#include "bvh/render/brick_occupancy.h"
#include "bvh/render/cell_occupancy.h"
#include "bvh/state/device_volume.h"

namespace bvh {
namespace BVH_NS {

// The maps of one volume's renders under its last transfer function and step.
struct RenderMapsCache {
    std::vector<Rgba> table;                  // the raw transfer-function table the maps were made for
    float lo = 0.0f, hi = 0.0f, step = 0.0f;  // and its domain and the step (step 0: nothing made yet)

    thrust::device_vector<uint32_t> brick_words;  // range-mode occupancy of the bricks (empty: not made)
    thrust::device_vector<uint32_t> cell_words;   // the CPU cell map (empty: not made)
    int cell_limit = -1;                          // the map's uint8_clear_limit
    bool cell_preintegrated = false;              // whether the left-out bricks' cells were opened

    // Forgets the maps unless they were made for raw table `tf` and step `dt`, and keys them to those.
    void key_to(const TransferFunctionData& tf, float dt) {
        if (holds(tf, dt)) return;
        brick_words.clear();
        brick_words.shrink_to_fit();
        cell_words.clear();
        cell_words.shrink_to_fit();
        table = tf.table;
        lo = tf.lo;
        hi = tf.hi;
        step = dt;
    }

    // True if the cell map was made with clear limit `limit`, opened for pre-integration or not.
    bool has_cells(int limit, bool preintegrated) const {
        return !cell_words.empty() && cell_limit == limit && cell_preintegrated == preintegrated;
    }

    // `base` (a tree's occupancy record or an empty one of volume s's bricks) with the range-mode
    // words of s under table `tf` (one range query per brick, OccupancyOfRanges), classified now
    // unless kept.
    BrickOccupancy naive_occupancy(const DeviceVolume& s, const TFTable& tf, ScratchPolicies& policies,
                                   BrickOccupancy base) {
        if (brick_words.empty()) {
            int64_t words = occupancy_words(s.grid.count());
            brick_words.resize(static_cast<size_t>(words));
            thrust::for_each(policies.async_policy(), thrust::counting_iterator<int64_t>(0),
                             thrust::counting_iterator<int64_t>(words),
                             OccupancyOfRanges{raw(s.ranges), tf, s.grid.count(), raw(brick_words)});
        }
        base.words = raw(brick_words);
        return base;
    }

#if !defined(__CUDACC__)
    // The CPU cell map of uint8 volume s for clear limit `limit` (uint8_clear_limit) over the bricks
    // `naive` keeps (under pre-integration with the other bricks' cells opened), filled now unless
    // kept; fill_ms receives the fill time (0 when kept).
    CellMap cell_map(const DeviceVolume& s, const BrickOccupancy& naive, int limit, bool preintegrated,
                     ScratchPolicies& policies, double& fill_ms) {
        int row_words = cell_map_row_words(s.nx);
        fill_ms = 0.0;
        if (!has_cells(limit, preintegrated)) {
            PhaseTimer fill;
            fill.start();
            cell_words.assign(static_cast<size_t>(cell_map_words(s.nx, s.ny, s.nz)), 0u);
            auto rows = thrust::counting_iterator<int64_t>(static_cast<int64_t>(s.grid.bny) * s.grid.bnz);
            if (preintegrated)  // the left-out bricks' values may lie above the features: their cells open
                thrust::for_each(policies.async_policy(), thrust::counting_iterator<int64_t>(0), rows,
                                 OpenCellsOfEmptyBricks{naive, s.nx, s.ny, s.nz, row_words, raw(cell_words)});
            thrust::for_each(policies.async_policy(), thrust::counting_iterator<int64_t>(0), rows,
                             CellOccupancyOfBricks{s.voxel_grid<uint8_t>(), naive, limit, row_words, raw(cell_words)});
            cell_limit = limit;
            cell_preintegrated = preintegrated;
            fill_ms = fill.stop();
        }
        return {raw(cell_words), s.nx, s.ny, s.nz, row_words};
    }
#endif

    // Drops both maps and the key (VolumeCore::clear_cache).
    void clear() { *this = RenderMapsCache{}; }

private:
    bool holds(const TransferFunctionData& tf, float dt) const {
        return step == dt && lo == tf.lo && hi == tf.hi && same_entries(table, tf.table);
    }
};

}  // namespace BVH_NS
}  // namespace bvh
