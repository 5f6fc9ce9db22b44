// checks.h — what the bindings check before the engine runs (enum codes are checked by their
// nanobind types): tree shape options and cost weights, the step and the early-termination
// opacity, cameras against the volume, brick sequences, and the structure of trees and wide
// records handed in from the host. A direct call into the extension with any arrays or numbers
// raises ValueError (or TypeError, for a value of the wrong type) instead of reaching a kernel.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <iterator>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "bvh/api.h"
#include "bvh/render/traversal.h"

namespace bvh {
namespace BVH_NS {

// Cost-leaf weights (shape.h) that are finite, non-negative and at most 3e38: the weights are
// floats there, and no weight may turn into infinity.
inline LeafCosts checked_costs(double leaf, double node, double skip) {
    for (double w : {leaf, node, skip})
        if (!(std::isfinite(w) && w >= 0.0 && w <= 3.0e38))
            throw std::invalid_argument("cost weights must be finite, non-negative and at most 3e38");
    return {leaf, node, skip};
}

// Shape options of build_lbvh: min_fill in (0, 1], a width of kTreeWidths, and cost weights
// only for cost leaves (none: this backend's, default_leaf_costs()).
inline ShapeOptions checked_shape(LeafShape leaves, double min_fill, int width, const std::optional<LeafCosts>& costs) {
    if (!(min_fill > 0.0 && min_fill <= 1.0)) throw std::invalid_argument("min_fill must be in (0, 1]");
    if (std::find(std::begin(kTreeWidths), std::end(kTreeWidths), width) == std::end(kTreeWidths))
        throw std::invalid_argument("width must be 2, 4 or 8");
    if (costs && leaves != LeafShape::cost) throw std::invalid_argument("cost weights apply to cost leaves only");
    return {leaves, min_fill, width, costs.has_value(), costs.value_or(LeafCosts{})};
}

// Length of the volume box's diagonal in voxels.
inline double voxel_diagonal(const VolumeFrame& f) {
    double d = 0.0;
    for (int a = 0; a < 3; ++a) d += static_cast<double>(f.dims[a]) * f.dims[a];
    return std::sqrt(d);
}

// A sample step (voxels) that is positive, finite and gives at most kMaxSamplesPerRay samples on
// a ray through the volume box.
inline float checked_step(float step, const VolumeFrame& f) {
    if (!(std::isfinite(step) && step > 0.0f)) throw std::invalid_argument("step must be positive and finite");
    if (voxel_diagonal(f) / step > kMaxSamplesPerRay)
        throw std::invalid_argument("step " + std::to_string(step) + " gives more than 2^31 samples on a ray");
    return step;
}

// An early-termination opacity in (0, 1], or above 1 for none.
inline float checked_ert(float ert) {
    if (!(std::isfinite(ert) && ert > 0.0f)) throw std::invalid_argument("ert must be positive and finite");
    return ert;
}

// The Euclidean norm of v, scaled by its largest component first (no underflow or overflow).
inline double stable_norm(const double v[3]) {
    double m = std::fmax(std::fabs(v[0]), std::fmax(std::fabs(v[1]), std::fabs(v[2])));
    if (m == 0.0) return 0.0;
    double x = v[0] / m, y = v[1] / m, z = v[2] / m;
    return m * std::sqrt(x * x + y * y + z * z);
}

// Checks a camera against the volume it renders: at most kMaxImagePixels pixels, a unit
// forward/right/up, the eye and an orthographic image extent within kMaxCameraDiagonals volume
// diagonals of the volume centre (so ray parameters stay finite and precise).
inline void check_camera_for(const CameraParams& c, const VolumeFrame& f) {
    if (static_cast<long long>(c.width) * c.height > kMaxImagePixels)
        throw std::invalid_argument("camera has more than 2^28 pixels");
    for (const double* v : {c.forward, c.right, c.up})
        if (std::fabs(stable_norm(v) - 1.0) > 1e-6)
            throw std::invalid_argument("camera forward, right and up must be unit vectors");
    double lo[3], hi[3], offset[3];
    for (int a = 0; a < 3; ++a) {
        lo[a] = f.origin[a];
        hi[a] = f.origin[a] + f.dims[a] * f.spacing[a];
        offset[a] = c.eye[a] - (lo[a] + hi[a]) / 2;
    }
    double extent[3] = {hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]};
    double limit = kMaxCameraDiagonals * stable_norm(extent);
    if (!(stable_norm(offset) <= limit))
        throw std::invalid_argument("camera eye is more than 1e6 volume diagonals from the volume");
    if (c.kind == kOrthographic && !(c.pixel_size * (c.width > c.height ? c.width : c.height) <= limit))
        throw std::invalid_argument("camera image extent exceeds 1e6 volume diagonals");
}

// Refuses a render whose rays would take more than kMaxImageSamples samples in all.
inline void check_image_work(const CameraParams& c, float step, const VolumeFrame& f) {
    double samples = static_cast<double>(c.width) * c.height * (voxel_diagonal(f) / step);
    if (samples > kMaxImageSamples)
        throw std::invalid_argument("camera " + std::to_string(c.width) + "x" + std::to_string(c.height) + " at step " +
                                    std::to_string(step) +
                                    " would take more than 2^40 samples; use a larger step or a smaller image");
}

// A brick sequence (CSR over n_rays rays) whose offsets start at 0, never decrease and end at
// the length of `bricks`, and whose bricks are linear ids of a grid of `brick_count` bricks.
inline void check_sequence(const int64_t* offsets, int64_t n_offsets, const int32_t* bricks, int64_t n_bricks,
                           int64_t brick_count) {
    if (n_offsets < 1 || offsets[0] != 0) throw std::invalid_argument("sequence offsets must start at 0");
    for (int64_t i = 1; i < n_offsets; ++i)
        if (offsets[i] < offsets[i - 1]) throw std::invalid_argument("sequence offsets must not decrease");
    if (offsets[n_offsets - 1] != n_bricks)
        throw std::invalid_argument("sequence offsets must end at the number of sequence bricks");
    for (int64_t i = 0; i < n_bricks; ++i)
        if (bricks[i] < 0 || bricks[i] >= brick_count)
            throw std::invalid_argument("sequence brick ids must lie in [0, " + std::to_string(brick_count) + ")");
}

// Brick ids that are ascending, unique and non-negative, and leaf prims that index them.
inline void check_prims(const int32_t* prims, int64_t n_prims, const int32_t* brick_ids, int64_t n_bricks) {
    for (int64_t i = 0; i < n_bricks; ++i)
        if (brick_ids[i] < 0 || (i > 0 && brick_ids[i] <= brick_ids[i - 1]))
            throw std::invalid_argument("tree brick ids must be ascending, unique and non-negative");
    for (int64_t i = 0; i < n_prims; ++i)
        if (prims[i] < 0 || prims[i] >= n_bricks) throw std::invalid_argument("tree prims must index its brick ids");
}

// A binary tree whose every node but the root has exactly one parent, within kTraversalStackSize
// levels, and whose leaves hold ranges of `n_prims` prims.
inline void check_nodes(const std::vector<Node>& nodes, int64_t n_prims) {
    int64_t n = static_cast<int64_t>(nodes.size());
    std::vector<int32_t> depth(static_cast<size_t>(n), -1);
    std::vector<int32_t> todo;
    if (n > 0) {
        depth[0] = 0;
        todo.push_back(0);
    }
    int64_t reached = 0;
    while (!todo.empty()) {
        int32_t i = todo.back();
        todo.pop_back();
        ++reached;
        const Node& node = nodes[i];
        if (is_leaf(node)) {
            int64_t first = node.left, count = -static_cast<int64_t>(node.right);
            if (first < 0 || first + count > n_prims)
                throw std::invalid_argument("a tree leaf's prim range lies outside prims");
            continue;
        }
        for (int32_t child : {node.left, node.right}) {
            if (child <= 0 || child >= n || depth[child] >= 0)
                throw std::invalid_argument("tree child links must reach every node once from the root");
            depth[child] = depth[i] + 1;
            if (depth[child] >= kTraversalStackSize)
                throw std::invalid_argument("tree is deeper than the traversal stack (" +
                                            std::to_string(kTraversalStackSize) + " levels)");
            todo.push_back(child);
        }
    }
    if (reached != n) throw std::invalid_argument("tree child links must reach every node once from the root");
}

// Wide records (WideNode<W>, level order) whose internal children are later records, each the
// child of exactly one slot, within kTraversalStackSize levels; whose counts, masks and order
// tables name slots below the count; and whose leaf slots hold ranges of `n_prims` prims.
template <int W>
void check_wide(const WideNode<W>* nodes, const WideLeaf* leaves, int64_t n, int64_t n_prims) {
    std::vector<int32_t> depth(static_cast<size_t>(n), -1);
    if (n > 0) depth[0] = 0;
    for (int64_t i = 0; i < n; ++i) {
        const WideNode<W>& m = nodes[i];
        if (depth[i] < 0) throw std::invalid_argument("wide records must reach every record once from the root");
        if (m.count < 1 || m.count > W) throw std::invalid_argument("a wide record's count must be in [1, W]");
        uint32_t slots = (1u << m.count) - 1u;
        if ((m.internal_mask & ~slots) || (m.sparse_mask & ~slots))
            throw std::invalid_argument("a wide record's masks name slots past its count");
        for (int o = 0; o < 8; ++o) {
            uint32_t seen = 0;
            for (int p = 0; p < m.count; ++p) seen |= 1u << order_slot<W>(order_word(m, o), p);
            if (seen != slots) throw std::invalid_argument("a wide record's order tables must list its slots");
        }
        int internal = 0;
        for (int s = 0; s < m.count; ++s) {
            if ((m.internal_mask >> s) & 1u) {
                int64_t child = static_cast<int64_t>(m.first_child) + internal++;
                if (child <= i || child >= n || depth[child] >= 0)
                    throw std::invalid_argument("wide records must reach every record once from the root");
                depth[child] = depth[i] + 1;
                if (depth[child] >= kTraversalStackSize)
                    throw std::invalid_argument("wide tree is deeper than the traversal stack");
            } else {
                const WideLeaf& l = leaves[i * W + s];
                if (l.first < 0 || l.count < 0 || static_cast<int64_t>(l.first) + l.count > n_prims)
                    throw std::invalid_argument("a wide leaf slot's prim range lies outside prims");
            }
        }
    }
}

}  // namespace BVH_NS
}  // namespace bvh
