// path_cost.h — the cost model by which a render with a tree chooses naive marching or tree
// traversal (RenderPath::automatic). A probe of about 4096 rays (1/64 of the pixels at
// most) traces the image with the tree and counts, per ray, the samples, node fetches, box
// tests and leaves of the tree path, and the samples naive marching would take on the same
// ray (up to the same early-termination sample). Each count is weighted by a per-backend
// cost in units of one naive sample; the cheaper prediction renders the image. The weights
// were fitted by least squares to measured render times (`python -m engine.bench_path_choice`,
// which prints the fit and the choice table; reports/gpu_notes.md has the GPU fit).
#pragma once

#include <cstdint>

namespace bvh {

// Per-event costs of the two paths, in naive-sample units.
struct PathCost {
    double sample_tree;  // one sample taken on the tree path (leaf marching)
    double fetch;        // one node record fetched
    double test;         // one ray/box test
    double leaf;         // one leaf entered (interval, sample range, anchor set-up)

    // Predicted cost of naive marching with `samples` samples.
    double naive(int64_t samples) const { return static_cast<double>(samples); }
    // Predicted cost of the tree path.
    double bvh(int64_t samples, int64_t fetches, int64_t tests, int64_t leaves) const {
        return sample_tree * static_cast<double>(samples) + fetch * static_cast<double>(fetches) +
               test * static_cast<double>(tests) + leaf * static_cast<double>(leaves);
    }
};

// Weights of this backend for trees of `width` children per node.
inline PathCost path_cost(int width) {
#if defined(__CUDACC__)
    // H100 fit (reports/gpu_notes.md): traversal diverges within a warp and its node loads are
    // latency bound, so a node step costs several samples; wide records cost one fetch each.
    return width == 2 ? PathCost{1.0, 1.6, 1.0, 4.0} : PathCost{1.0, 3.0, 0.6, 4.0};
#else
    // CPU fit on the 2-core development machine (engine.bench_path_choice).
    return width == 2 ? PathCost{1.0, 0.5, 0.5, 3.0} : PathCost{1.0, 1.0, 0.4, 3.0};
#endif
}

}  // namespace bvh
