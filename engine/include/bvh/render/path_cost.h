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
    // Fit of the H200 measurement of commit da8aaba, 2026-12-20 (reports/gpu_notes.md, "run 4";
    // reports/bench/path_choice_cuda_h200_da8aaba.json: benchmarks.path_choice --backend cuda, 72 binary and 54
    // wide forced renders of n-body and the aneurism-like 256^3 at 1024^2 under the sparse, narrow and dense
    // presets, 7 shapes; median error 11 % binary, 13 % wide): a naive position in an empty brick costs 0.02 of an
    // interpolated sample (a bit read, the run counted at once); a tree sample 0.77 (binary) or 0.86 (wide); a jump
    // over an empty brick inside a leaf 0.43 or 4.1; a leaf 4.8 or 6.0. Fetches and tests got weight 0: they are
    // collinear with leaves in the fit's trees (one fetch per leaf in its one-leaf cost trees, 10-20 per leaf in
    // the others), so the leaf weight carries the traversal down to a leaf and any fixed per-ray cost of the tree
    // kernel. Cost leaves (shape.h) therefore see internal nodes as free and merge wherever the jumps a ray makes
    // over a subtree's empty bricks (0.43 each) cost less than the leaf entries saved (4.8 each): n-body 256^3
    // sparse becomes one leaf, 512^3 and 1024^3 keep trees (reports/gpu_notes.md, "Predictions for run 5").
    return width == 2 ? PathCost{0.770, 0.0, 0.0, 4.791, 0.427, 0.02} : PathCost{0.862, 0.0, 0.0, 6.037, 4.121, 0.02};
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
