// grid.cu — the cell grid of grid_dda.h: the plain macrocell grid (the classification, one
// byte per brick) and the capped Chebyshev distance field (three separable passes, scheduled
// per backend: distance_passes).
#include <thrust/copy.h>
#include <thrust/count.h>
#include <thrust/for_each.h>
#include <thrust/iterator/counting_iterator.h>

#include "bvh/backend/parallel_primitives.h"
#include "bvh/core_impl.h"
#include "bvh/render/grid_dda.h"

namespace bvh {
namespace BVH_NS {

GridCore::GridCore() : impl(new Impl) {}
GridCore::~GridCore() = default;
int64_t GridCore::cell_count() const { return static_cast<int64_t>(impl->cells.size()); }
int GridCore::max_radius() const { return impl->max_radius; }
void GridCore::copy_cells(uint8_t* out) const { thrust::copy(impl->cells.begin(), impl->cells.end(), out); }

// Distance field in `cells` from the cell bytes of CellsFromFlags in `scratch` (both bnx*bny*bnz
// bytes; scratch is overwritten). CUDA (and per_brick): ChebyshevPass brick by brick, x, y, z,
// one thread per brick. CPU: the z pass as one sweep per column (ChebyshevColumnSweep), then the
// y and x passes run by run (ChebyshevRunPass); the separable passes commute (each is a min over
// offsets of a max), so both schedules give min(cap, Chebyshev distance) byte for byte.
template <class Policy>
void distance_passes(Policy&& policy, const BrickGrid& bg, uint8_t cap, uint8_t* scratch, uint8_t* cells,
                     bool per_brick) {
    auto first = thrust::counting_iterator<int64_t>(0);
    int64_t n = bg.count();
#if !defined(__CUDACC__)
    if (!per_brick) {
        ChebyshevColumnSweep z{bg, cap, scratch, cells};
        ChebyshevRunPass y{bg, 1, cells, scratch}, x{bg, 0, scratch, cells};
        thrust::for_each(policy, first, first + z.items(), z);
        check_interrupt_after(n);
        thrust::for_each(policy, first, first + y.items(), y);
        check_interrupt_after(n);
        thrust::for_each(policy, first, first + x.items(), x);
        return;
    }
#endif
    (void)per_brick;
    // A brick's pass reads up to 2 cap + 1 cells: bands of bricks bound the time between polls.
    int64_t band = interrupt_band(2.0 * cap + 1.0);
    for (ChebyshevPass pass : {ChebyshevPass{bg, 0, scratch, cells}, ChebyshevPass{bg, 1, cells, scratch},
                               ChebyshevPass{bg, 2, scratch, cells}}) {
        run_banded(n, band,
                   [&](int64_t begin, int64_t end) { thrust::for_each(policy, first + begin, first + end, pass); });
        check_interrupt_after(n);
    }
}

GridBuildOutput VolumeCore::build_grid(const TransferFunctionData& tfd, ClassifyMode mode, int max_radius) {
    if (max_radius < 1 || max_radius > kMaxGridRadius)
        throw std::invalid_argument("max_radius must be in [1, " + std::to_string(kMaxGridRadius) + "]");
    const DeviceVolume& v = impl->volume;
    Classifier& c = impl->classifier;
    GridBuildOutput out;
    int64_t n = v.grid.count();
    out.bricks_total = n;
    out.times.emplace_back("classify", c.classify_timed(v, tfd, mode));
    check_interrupt_after(n);

    PhaseTimer timer;
    timer.start();
    auto grid = std::make_shared<GridCore>();
    GridCore::Impl& g = *grid->impl;
    g.max_radius = max_radius;
    g.cells.resize(n);
    bool field = max_radius > 1;
    thrust::device_vector<uint8_t>& work = impl->grids.distance_scratch;
    if (field && work.size() < static_cast<size_t>(n)) work.resize(n);
    uint8_t* cells = raw(g.cells);
    uint8_t* scratch = field ? raw(work) : nullptr;
    auto first = thrust::counting_iterator<int64_t>(0);
    thrust::for_each(impl->async_policy(), first, first + n,
                     CellsFromFlags{raw(c.flags), field ? scratch : cells, static_cast<uint8_t>(max_radius)});
    out.times.emplace_back("cells", timer.stop());
    check_interrupt_after(n);

    timer.start();
    if (field) distance_passes(impl->async_policy(), v.grid, static_cast<uint8_t>(max_radius), scratch, cells, false);
    out.times.emplace_back("distance", field ? timer.stop() : 0.0);
    out.bricks_nonempty = thrust::count_if(impl->policy(), c.flags.begin(), c.flags.end(), FlagIsSet{});
    out.grid = grid;
    return out;
}

std::vector<uint8_t> grid_cells(const uint8_t* flags, int bnx, int bny, int bnz, int max_radius, bool per_brick) {
    if (bnx < 1 || bny < 1 || bnz < 1) throw std::invalid_argument("brick counts must be positive");
    if (max_radius < 1 || max_radius > kMaxGridRadius)
        throw std::invalid_argument("max_radius must be in [1, " + std::to_string(kMaxGridRadius) + "]");
    BrickGrid bg = BrickGrid::make(bnx, bny, bnz, 1);
    int64_t n = bg.count();
    thrust::device_vector<uint8_t> f(flags, flags + n), cells(n), scratch(n);
    auto first = thrust::counting_iterator<int64_t>(0);
    bool field = max_radius > 1;
    auto cap = static_cast<uint8_t>(max_radius);
    thrust::for_each(thrust::device, first, first + n, CellsFromFlags{raw(f), field ? raw(scratch) : raw(cells), cap});
    if (field) distance_passes(thrust::device, bg, cap, raw(scratch), raw(cells), per_brick);
    std::vector<uint8_t> out(static_cast<size_t>(n));
    thrust::copy(cells.begin(), cells.end(), out.begin());
    return out;
}

}  // namespace BVH_NS
}  // namespace bvh
