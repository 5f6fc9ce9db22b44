// grid.cu — the cell grid of grid_dda.h: the plain macrocell grid (the classification, one
// byte per brick) and the capped Chebyshev distance field (three separable passes).
#include <thrust/copy.h>
#include <thrust/count.h>
#include <thrust/for_each.h>
#include <thrust/iterator/counting_iterator.h>

#include "bvh/core_impl.h"
#include "bvh/grid_dda.h"

namespace bvh {
namespace BVH_NS {

GridCore::GridCore() : impl(new Impl) {}
GridCore::~GridCore() = default;
int64_t GridCore::cell_count() const { return static_cast<int64_t>(impl->cells.size()); }
int GridCore::max_radius() const { return impl->max_radius; }
void GridCore::copy_cells(uint8_t* out) const { thrust::copy(impl->cells.begin(), impl->cells.end(), out); }

struct FlagSet {
    BVH_HD bool operator()(uint8_t f) const { return f != 0; }
};

GridBuildOutput VolumeCore::build_grid(const TransferFunctionData& tfd, ClassifyMode mode, int max_radius) {
    if (max_radius < 1 || max_radius > kMaxGridRadius)
        throw std::invalid_argument("max_radius must be in [1, " + std::to_string(kMaxGridRadius) + "]");
    Impl& s = *impl;
    GridBuildOutput out;
    int64_t n = s.grid.count();
    out.bricks_total = n;
    const TFTable& tf = s.classification_tf(tfd);
    PhaseTimer timer;

    timer.start();
    s.classify_into_flags(tf, mode);
    out.times.emplace_back("classify", timer.stop());

    timer.start();
    auto grid = std::make_shared<GridCore>();
    GridCore::Impl& g = *grid->impl;
    g.max_radius = max_radius;
    g.cells.resize(n);
    bool field = max_radius > 1;
    if (field && s.grid_scratch.size() < static_cast<size_t>(n)) s.grid_scratch.resize(n);
    uint8_t* cells = raw(g.cells);
    uint8_t* scratch = field ? raw(s.grid_scratch) : nullptr;
    auto first = thrust::counting_iterator<int64_t>(0);
    thrust::for_each(s.async_policy(), first, first + n,
                     CellsFromFlags{raw(s.flags), field ? scratch : cells, static_cast<uint8_t>(max_radius)});
    out.times.emplace_back("cells", timer.stop());

    timer.start();
    if (field) {  // x, y, z passes ending in the grid's own cells
        thrust::for_each(s.async_policy(), first, first + n, ChebyshevPass{s.grid, 0, scratch, cells});
        thrust::for_each(s.async_policy(), first, first + n, ChebyshevPass{s.grid, 1, cells, scratch});
        thrust::for_each(s.async_policy(), first, first + n, ChebyshevPass{s.grid, 2, scratch, cells});
    }
    out.times.emplace_back("distance", field ? timer.stop() : 0.0);
    out.bricks_nonempty = thrust::count_if(s.policy(), s.flags.begin(), s.flags.end(), FlagSet{});
    out.grid = grid;
    return out;
}

}  // namespace BVH_NS
}  // namespace bvh
