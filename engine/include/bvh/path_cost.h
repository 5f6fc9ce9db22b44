// path_cost.h — the cost model by which a render with a tree chooses naive marching or tree
// traversal (RenderPath::automatic). A probe of about 4096 rays (1/64 of the pixels at
// most) traces the image with the tree and counts, per ray, the samples, node fetches, box
// tests and leaves of the tree path, and the samples naive marching would take on the same
// ray (up to the same early-termination sample). Each count is weighted by a per-backend
// cost in units of one naive sample; the cheaper prediction renders the image. The weights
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

    // Predicted cost of naive marching with `samples` samples.
    double naive(int64_t samples) const { return static_cast<double>(samples); }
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
    // Fit of H100 run 3 (reports/gpu_notes.md; benchmarks.path_choice --backend cuda, 72 forced
    // renders of n-body and the aneurism-like 256^3 at 1024^2 under the sparse, narrow and dense
    // presets, median error 19 % binary, 14 % wide): a binary step's two fetches and tests cost
    // about 2.9 samples (tests and fetches are collinear, so the weight sits on the fetch); a wide
    // node about 11 samples plus a third of one per child tested; leaves cost nothing separate. The
    // jump weight (0.15) is an estimate: no GPU has run leaves that skip empty bricks yet.
    return width == 2 ? PathCost{0.60, 1.44, 0.0, 0.0, 0.15} : PathCost{0.92, 10.8, 0.33, 0.0, 0.15};
#else
    // CPU fit (benchmarks.path_choice --cpu-time, 2-core development machine, session 6, 189 renders
    // of n-body 128^3/256^3 and the aneurism-like 256^3 under the sparse, narrow and dense presets,
    // 7 shapes, median error 5 %; reports/bench/path_choice_cpu_v3.json): a jump over an empty brick
    // inside a leaf costs about a sample in the binary kernel and nearly three in the wide one (the
    // anchor is set up again after it); a binary node fetch a fifth of a sample (tests collinear with
    // fetches: their weight sits on the fetch); a leaf about three samples.
    return width == 2 ? PathCost{1.07, 0.21, 0.0, 3.28, 1.21} : PathCost{1.05, 0.0, 0.13, 2.78, 2.72};
#endif
}

}  // namespace bvh
