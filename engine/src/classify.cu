// classify.cu — brick classification: which bricks can hold a sample with alpha > 0.
//
// Modes (DESIGN.md, rule 3 of the exact-equality contract):
//  - paper: per-voxel vote over the brick's own voxels, alpha of the voxel value > 0, as
//    in Zellmann, Hellmann and Lang 2019. Not conservative at brick borders.
//  - vote:  per-cell vote over every trilinear cell a sample inside the brick's box can
//    fall in (cells brick-1 .. brick, i.e. brick + apron): the cell's min/max through the
//    conservative range query. Conservative; reads every voxel on each transfer-function
//    change.
//  - range: the brick's precomputed value range (brick + apron) through the range query;
//    one lookup per brick on a transfer-function change. Conservative.
#include <thrust/copy.h>
#include <thrust/for_each.h>
#include <thrust/iterator/counting_iterator.h>

#include "bvh/core_impl.h"

namespace bvh {
namespace BVH_NS {

// Range mode: one range query per brick.
struct ClassifyRange {
    const BrickRange* ranges;
    TFTable tf;
    uint8_t* flags;
    BVH_HD void operator()(int64_t b) const { flags[b] = tf.any_alpha(ranges[b].vmin, ranges[b].vmax) ? 1 : 0; }
};

// Vote mode: a range query per trilinear cell reachable from inside the brick.
template <class T>
struct ClassifyVote {
    VoxelGrid<T> g;
    BrickGrid bg;
    TFTable tf;
    uint8_t* flags;

    BVH_HD void operator()(int64_t b) const {
        BrickCoord c = bg.coord(b);
        // Cell i0 blends voxels i0 and i0+1 (clamped); positions in [lo, hi] reach cells lo-1 .. hi-1.
        int c0[3] = {c.x * bg.B - 1, c.y * bg.B - 1, c.z * bg.B - 1};
        int c1[3] = {min_of(c.x * bg.B + bg.B, g.nx) - 1, min_of(c.y * bg.B + bg.B, g.ny) - 1,
                     min_of(c.z * bg.B + bg.B, g.nz) - 1};
        for (int k = c0[2]; k <= c1[2]; ++k) {
            int k0 = clamp_to(k, 0, g.nz - 1), k1 = clamp_to(k + 1, 0, g.nz - 1);
            for (int j = c0[1]; j <= c1[1]; ++j) {
                int j0 = clamp_to(j, 0, g.ny - 1), j1 = clamp_to(j + 1, 0, g.ny - 1);
                for (int i = c0[0]; i <= c1[0]; ++i) {
                    int i0 = clamp_to(i, 0, g.nx - 1), i1 = clamp_to(i + 1, 0, g.nx - 1);
                    float v[8] = {g.at(i0, j0, k0), g.at(i1, j0, k0), g.at(i0, j1, k0), g.at(i1, j1, k0),
                                  g.at(i0, j0, k1), g.at(i1, j0, k1), g.at(i0, j1, k1), g.at(i1, j1, k1)};
                    float vmin = v[0], vmax = v[0];
                    for (int q = 1; q < 8; ++q) {
                        vmin = min_of(vmin, v[q]);
                        vmax = max_of(vmax, v[q]);
                    }
                    if (tf.any_alpha(vmin, vmax)) {
                        flags[b] = 1;
                        return;
                    }
                }
            }
        }
        flags[b] = 0;
    }
};

// Paper mode: a voxel votes when the table's alpha at its value is non-zero.
template <class T>
struct ClassifyPaper {
    VoxelGrid<T> g;
    BrickGrid bg;
    TFTable tf;
    uint8_t* flags;

    BVH_HD void operator()(int64_t b) const {
        int lo[3], hi[3];
        bg.interior(bg.coord(b), lo, hi);
        for (int k = lo[2]; k <= hi[2]; ++k)
            for (int j = lo[1]; j <= hi[1]; ++j)
                for (int i = lo[0]; i <= hi[0]; ++i)
                    if (tf.lookup(g.at(i, j, k)).a > 0.0f) {
                        flags[b] = 1;
                        return;
                    }
        flags[b] = 0;
    }
};

// Bricks whose vote-mode cell range [b*B - 1, min(b*B + B, n) - 1] contains cell c (at most 2).
BVH_HDI int bricks_of_cell(int c, int B, int n, int bn, int out[2]) {
    int count = 0;
    int a = (c + 1) / B;
    if (a < bn && a * B - 1 <= c && c <= min_of(a * B + B, n) - 1) out[count++] = a;
    int b = c >= 0 ? c / B : -1;
    if (b >= 0 && b != a && b < bn && b * B - 1 <= c && c <= min_of(b * B + B, n) - 1) out[count++] = b;
    return count;
}

#if defined(__CUDACC__)
// CUDA tuning of vote mode: one thread per trilinear cell (coalesced along x, neighbours from
// L1/L2) instead of one per brick; a cell with a non-zero range marks the (up to 8) bricks
// whose cell range holds it. Same cells, same range query: the flags equal the per-brick
// shared path bit for bit (tests compare them with the cpu backend).
template <class T>
__global__ void vote_cells_kernel(VoxelGrid<T> g, BrickGrid bg, TFTable tf, uint8_t* flags) {
    int i = static_cast<int>(blockIdx.x * blockDim.x + threadIdx.x) - 1;
    int j = static_cast<int>(blockIdx.y) - 1, k = static_cast<int>(blockIdx.z) - 1;
    if (i > g.nx - 1) return;
    int i0 = max_of(i, 0), i1 = min_of(i + 1, g.nx - 1);
    int j0 = max_of(j, 0), j1 = min_of(j + 1, g.ny - 1);
    int k0 = max_of(k, 0), k1 = min_of(k + 1, g.nz - 1);
    float v[8] = {g.at(i0, j0, k0), g.at(i1, j0, k0), g.at(i0, j1, k0), g.at(i1, j1, k0),
                  g.at(i0, j0, k1), g.at(i1, j0, k1), g.at(i0, j1, k1), g.at(i1, j1, k1)};
    float vmin = v[0], vmax = v[0];
    for (int q = 1; q < 8; ++q) {
        vmin = min_of(vmin, v[q]);
        vmax = max_of(vmax, v[q]);
    }
    if (!tf.any_alpha(vmin, vmax)) return;
    int bx[2], by[2], bz[2];
    int nx = bricks_of_cell(i, bg.B, g.nx, bg.bnx, bx), ny = bricks_of_cell(j, bg.B, g.ny, bg.bny, by),
        nz = bricks_of_cell(k, bg.B, g.nz, bg.bnz, bz);
    for (int c = 0; c < nz; ++c)
        for (int b = 0; b < ny; ++b)
            for (int a = 0; a < nx; ++a) flags[bg.linear({bx[a], by[b], bz[c]})] = 1;
}

// CUDA tuning of paper mode: one thread per voxel marks its brick.
template <class T>
__global__ void vote_voxels_kernel(VoxelGrid<T> g, BrickGrid bg, TFTable tf, uint8_t* flags) {
    int i = static_cast<int>(blockIdx.x * blockDim.x + threadIdx.x);
    int j = static_cast<int>(blockIdx.y), k = static_cast<int>(blockIdx.z);
    if (i >= g.nx) return;
    if (tf.lookup(g.at(i, j, k)).a > 0.0f) flags[bg.linear({i / bg.B, j / bg.B, k / bg.B})] = 1;
}
#endif

void VolumeCore::Impl::classify_into_flags(const TFTable& tf, ClassifyMode mode) {
    auto first = thrust::counting_iterator<int64_t>(0);
    auto last = thrust::counting_iterator<int64_t>(grid.count());
    uint8_t* out = raw(flags);
    if (mode == ClassifyMode::range) {
        thrust::for_each(thrust::device, first, last, ClassifyRange{raw(ranges), tf, out});
        return;
    }
#if defined(__CUDACC__)
    cuda_check(cudaMemsetAsync(out, 0, grid.count()), "clear flags");
    with_voxel_type([&](auto tag) {
        using T = decltype(tag);
        constexpr int threads = 128;
        if (mode == ClassifyMode::vote) {
            dim3 blocks((nx + 1 + threads - 1) / threads, ny + 1, nz + 1);
            vote_cells_kernel<T><<<blocks, threads>>>(voxel_grid<T>(), grid, tf, out);
        } else {
            dim3 blocks((nx + threads - 1) / threads, ny, nz);
            vote_voxels_kernel<T><<<blocks, threads>>>(voxel_grid<T>(), grid, tf, out);
        }
        cuda_check(cudaGetLastError(), "classify kernel");
    });
#else
    with_voxel_type([&](auto tag) {
        using T = decltype(tag);
        if (mode == ClassifyMode::vote)
            thrust::for_each(thrust::device, first, last, ClassifyVote<T>{voxel_grid<T>(), grid, tf, out});
        else
            thrust::for_each(thrust::device, first, last, ClassifyPaper<T>{voxel_grid<T>(), grid, tf, out});
    });
#endif
}

// Predicate: the brick's flag is set.
struct FlagSet {
    BVH_HD bool operator()(uint8_t f) const { return f != 0; }
};

std::vector<int32_t> VolumeCore::classify(const TransferFunctionData& tfd, ClassifyMode mode, double* ms) {
    const TFTable& tf = impl->classification_tf(tfd);
    PhaseTimer timer;
    timer.start();
    impl->classify_into_flags(tf, mode);
    double t = timer.stop();
    if (ms) *ms = t;
    thrust::device_vector<int32_t> ids(impl->grid.count());
    auto end = thrust::copy_if(impl->policy(), thrust::counting_iterator<int32_t>(0),
                               thrust::counting_iterator<int32_t>(static_cast<int32_t>(impl->grid.count())),
                               impl->flags.begin(), ids.begin(), FlagSet{});
    std::vector<int32_t> out(end - ids.begin());
    thrust::copy(ids.begin(), end, out.begin());
    return out;
}

}  // namespace BVH_NS
}  // namespace bvh
