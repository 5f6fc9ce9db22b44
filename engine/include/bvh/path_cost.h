// path_cost.h — the cost model by which a render with a tree chooses naive marching or tree
// traversal (RenderPath::automatic). A probe of about 4096 rays (1/64 of the pixels at
// most) traces the image with the tree and counts, per ray, the samples, node fetches, box
// tests and leaves of the tree path, and the sample positions naive marching would visit on the
// same ray (up to the same early-termination sample); naive marching interpolates only those in
// non-empty bricks (about the tree path's samples) and counts the rest cheaply. Each count is
// weighted by a per-backend cost in units of one interpolated naive sample; the cheaper
// prediction renders the image. The weights
// come from a least-squares fit of measured render times (`python -m benchmarks.path_choice`,
// which prints the fit and the choice table).
#pragma once

#include <cstdint>

namespace bvh {

// Per-event costs of the two paths, in naive-sample units.
struct PathCost {
    double sample_tree;  // one sample taken on the tree path (leaf marching)
    double fetch;        // one node record fetched
    double test;         // one ray/box test
    double leaf;         // one leaf entered (interval, sample range, anchor set-up)
    double skip;         // one jump over an empty brick inside a leaf (cell, bit test, run length)
    double empty;        // one naive sample position in an empty brick (counted, not interpolated)

    // Predicted cost of naive marching over `samples` positions, of which about `taken` (the tree
    // path's samples on the same rays: those in non-empty bricks) are interpolated; the unit is
    // one interpolated naive sample.
    double naive(int64_t samples, int64_t taken) const {
        double all = static_cast<double>(samples), full = static_cast<double>(taken < samples ? taken : samples);
        return full + empty * (all - full);
    }
    // Predicted cost of the tree path.
    double bvh(int64_t samples, int64_t skips, int64_t fetches, int64_t tests, int64_t leaves) const {
        return sample_tree * static_cast<double>(samples) + skip * static_cast<double>(skips) +
               fetch * static_cast<double>(fetches) + test * static_cast<double>(tests) +
               leaf * static_cast<double>(leaves);
    }
};

// Weights of this backend for trees of `width` children per node.
inline PathCost path_cost(int width) {
#if defined(__CUDACC__)
    // Fit of the H100 measurement of commit 91ae70a, 2026-12-15 (reports/gpu_notes.md, "run 3"; benchmarks.path_choice
    // --backend cuda, 72 forced renders of n-body and the aneurism-like 256^3 at 1024^2 under the sparse, narrow and
    // dense presets, median error 19 % binary, 14 % wide): a binary step's two fetches and tests cost about 2.9 samples
    // (tests and fetches are collinear, so the weight sits on the fetch); a wide node about 11 samples plus a third of
    // one per child tested; leaves cost nothing separate. The jump weight (0.15) is an estimate: no GPU has run leaves
    // that skip empty bricks yet, nor naive marching that counts positions in empty bricks without interpolating them
    // (empty 1.0 prices them as that measurement's naive marching paid for them, until a GPU fit).
    return width == 2 ? PathCost{0.60, 1.44, 0.0, 0.0, 0.15, 1.0} : PathCost{0.92, 10.8, 0.33, 0.0, 0.15, 1.0};
#else
    // CPU fit (benchmarks.path_choice --cpu-time, 2-core development machine under load,
    // 2026-12-20, commit be39132, with the cell map of cell_occupancy.h; 189 renders of n-body
    // 128^3/256^3 and the aneurism-like 256^3 under the sparse, narrow and dense presets, 7 shapes;
    // reports/bench/path_choice_cpu2_be39132.json): a naive position in an empty brick costs 0.14 of
    // a taken naive sample (under the sparse presets most taken samples are now clear cells' and
    // cheap, so a taken sample is worth less than before and the rest weighs more); a tree sample
    // about one; a jump over an empty brick inside a leaf 1.6 (binary) or 2.4 (wide); a binary node
    // fetch 0.88, a wide one 4.3 (tests and wide leaves are collinear with fetches: their weight
    // sits on the fetch). Median fit error 10 % binary, 8 % wide.
    return width == 2 ? PathCost{0.971, 0.881, 0.0, 0.0, 1.567, 0.14} : PathCost{0.958, 4.282, 0.0, 0.0, 2.400, 0.14};
#endif
}

}  // namespace bvh
