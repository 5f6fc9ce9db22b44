// render_maps.h — the per-transfer-function maps a render reads beside the tree, kept for the
// last transfer function and step a render asked for: the naive marcher's range-mode brick
// occupancy (OccupancyOfRanges, brick_occupancy.h) and, on the CPU, the cell map
// (cell_occupancy.h). Both depend on the volume (read-only after construction), the table, its
// domain and the step only, so a render with the same ones reuses them, as VTK's fixed-point ray
// caster refills its block flags only when the transfer function changes. Included only from .cu
// files.
#pragma once

#include <thrust/device_vector.h>

#include <vector>

#include "bvh/api.h"

namespace bvh {
namespace BVH_NS {

// The maps of one volume's renders under its last transfer function and step.
struct RenderMapsCache {
    std::vector<Rgba> raw;                    // the raw transfer-function table the maps were made for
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
        raw = tf.table;
        lo = tf.lo;
        hi = tf.hi;
        step = dt;
    }

    // True if the cell map was made with clear limit `limit`, opened for pre-integration or not.
    bool has_cells(int limit, bool preintegrated) const {
        return !cell_words.empty() && cell_limit == limit && cell_preintegrated == preintegrated;
    }

    // Drops both maps and the key (VolumeCore::clear_cache).
    void clear() { *this = RenderMapsCache{}; }

private:
    bool holds(const TransferFunctionData& tf, float dt) const {
        return step == dt && lo == tf.lo && hi == tf.hi && same_entries(raw, tf.table);
    }
};

}  // namespace BVH_NS
}  // namespace bvh
