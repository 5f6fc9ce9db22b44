// classify.cu — brick classification: which bricks can hold a sample with alpha > 0.
//
// Modes (docs/ARCHITECTURE.md, rule 5 of the exact-equality contract):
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

#include <algorithm>

#include "bvh/backend/parallel_primitives.h"
#include "bvh/build/byte_runs.h"
#include "bvh/core_impl.h"
#if !defined(__CUDACC__)
#include "bvh/cpu/cpu_classify.h"
#endif

namespace bvh {
namespace BVH_NS {

// Range mode: one range query per brick.
struct ClassifyRange {
    const BrickRange* ranges;
    TFTable tf;
    uint8_t* flags;
    BVH_HD void operator()(int64_t b) const { flags[b] = tf.any_alpha(ranges[b].vmin, ranges[b].vmax) ? 1 : 0; }
};

// True if trilinear cell (i, j, k) — blending voxels i and i+1 on each axis, clamped to the
// volume — may give a sample with alpha > 0: the range query over its 8 corner values.
template <class T>
BVH_HDI bool cell_any_alpha(const VoxelGrid<T>& g, const TFTable& tf, int i, int j, int k) {
    int i0 = clamp_to(i, 0, g.nx - 1), i1 = clamp_to(i + 1, 0, g.nx - 1);
    int j0 = clamp_to(j, 0, g.ny - 1), j1 = clamp_to(j + 1, 0, g.ny - 1);
    int k0 = clamp_to(k, 0, g.nz - 1), k1 = clamp_to(k + 1, 0, g.nz - 1);
    float v[8] = {g.at(i0, j0, k0), g.at(i1, j0, k0), g.at(i0, j1, k0), g.at(i1, j1, k0),
                  g.at(i0, j0, k1), g.at(i1, j0, k1), g.at(i0, j1, k1), g.at(i1, j1, k1)};
    float vmin = v[0], vmax = v[0];
    for (int q = 1; q < 8; ++q) {
        vmin = min_of(vmin, v[q]);
        vmax = max_of(vmax, v[q]);
    }
    return tf.any_alpha(vmin, vmax);
}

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
            for (int j = c0[1]; j <= c1[1]; ++j) {
                for (int i = c0[0]; i <= c1[0]; ++i) {
                    if (cell_any_alpha(g, tf, i, j, k)) {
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

// Writes the flags of the bricks a run marked (bit 8*zrel + xrel; y bricks from the row, or for
// vote mode the cell row's one or two), testing each first so that bricks many runs mark are
// read, not written, over and over. Every writer stores 1.
BVH_HDI void store_run_bricks(const ByteRun& u, bool cells, uint32_t mask, uint8_t* flags) {
    const int by0 = u.j >> u.log2b;
    uint32_t ybits = cells ? cell_brick_bits(u.j, u.log2b, u.bny, by0) : 1u;
    for (int yb = 0; yb < 2; ++yb) {
        if (!((ybits >> yb) & 1u)) continue;
        for (uint32_t m = mask; m; m &= m - 1) {
            int bit = ctz32(m);
            int64_t id = (static_cast<int64_t>((u.k0 >> u.log2b) + (bit >> 3)) * u.bny + by0 + yb) * u.bnx +
                         (u.x0 >> u.log2b) + (bit & 7);
#if defined(__CUDA_ARCH__)
            if (flags[id] == 0) flags[id] = 1;
#else
            if (__atomic_load_n(&flags[id], __ATOMIC_RELAXED) == 0) __atomic_store_n(&flags[id], 1, __ATOMIC_RELAXED);
#endif
        }
    }
}

// The run path on the host: one work item per run (the same functions the CUDA kernels call),
// so the CPU tests check it against the per-brick functors.
struct ClassifyRuns {
    ByteRun geometry;
    const ByteTables* t;
    ClassifyMode mode;
    uint8_t* flags;
    BVH_HD void operator()(int64_t item) const {
        ByteRun u = geometry;
        int runs = u.nx / kByteRun;
        u.x0 = static_cast<int>(item % runs) * kByteRun;
        u.j = static_cast<int>((item / runs) % u.ny);
        u.k0 = static_cast<int>(item / (static_cast<int64_t>(runs) * u.ny)) * kByteChunk;
        uint32_t mask = mode == ClassifyMode::vote ? vote_run_bricks(u, *t) : paper_run_bricks(u, *t);
        if (mask) store_run_bricks(u, mode == ClassifyMode::vote, mask, flags);
    }
};

#if defined(__CUDACC__)
// CUDA tuning of vote mode: one thread per trilinear cell (coalesced along x, neighbours from
// L1/L2) instead of one per brick; a cell with a non-zero range marks the (up to 8) bricks
// whose cell range holds it. Same cells, same range query: the flags equal the per-brick
// functors bit for bit (tests compare them with path per_brick and with the cpu backend). Used
// for voxel types and widths the uint8 run kernels below do not take.
template <class T>
__global__ void vote_cells_kernel(VoxelGrid<T> g, BrickGrid bg, TFTable tf, uint8_t* flags) {
    int i = static_cast<int>(blockIdx.x * blockDim.x + threadIdx.x) - 1;
    int j = static_cast<int>(blockIdx.y) - 1, k = static_cast<int>(blockIdx.z) - 1;
    if (i > g.nx - 1 || !cell_any_alpha(g, tf, i, j, k)) return;
    int bx[2], by[2], bz[2];
    int nx = bricks_of_cell(i, bg.B, g.nx, bg.bnx, bx), ny = bricks_of_cell(j, bg.B, g.ny, bg.bny, by),
        nz = bricks_of_cell(k, bg.B, g.nz, bg.bnz, bz);
    for (int c = 0; c < nz; ++c)
        for (int b = 0; b < ny; ++b)
            for (int a = 0; a < nx; ++a) flags[bg.linear({bx[a], by[b], bz[c]})] = 1;
}

// CUDA tuning of paper mode: one thread per voxel marks its brick (generic voxel types).
template <class T>
__global__ void vote_voxels_kernel(VoxelGrid<T> g, BrickGrid bg, TFTable tf, uint8_t* flags) {
    int i = static_cast<int>(blockIdx.x * blockDim.x + threadIdx.x);
    int j = static_cast<int>(blockIdx.y), k = static_cast<int>(blockIdx.z);
    if (i >= g.nx) return;
    if (tf.lookup(g.at(i, j, k)).a > 0.0f) flags[bg.linear({i / bg.B, j / bg.B, k / bg.B})] = 1;
}

// ---- uint8 run kernels (byte_runs.h): the classification speed path ----------------------
// A thread takes one run (16 voxels along x, one row, 8 planes); warps lie along x.
constexpr int kRunRowsY = 4;  // rows per block along y (blockDim.x = 32 runs)

__global__ void byte_tables_kernel(TFTable tf, ByteTables* out) {
    int v = static_cast<int>(threadIdx.x);
    unsigned votes = __ballot_sync(0xffffffffu, byte_table_entry(tf, v, *out));
    if ((v & 31) == 0) out->vote_bits[v >> 5] = votes;
}

template <ClassifyMode Mode>
__global__ void __launch_bounds__(32 * kRunRowsY)
    byte_runs_kernel(ByteRun geometry, const ByteTables* tables, uint8_t* flags) {
    __shared__ ByteTables t;
    const int32_t* src = reinterpret_cast<const int32_t*>(tables);
    int32_t* dst = reinterpret_cast<int32_t*>(&t);
    for (int q = static_cast<int>(threadIdx.y * blockDim.x + threadIdx.x); q < static_cast<int>(sizeof(ByteTables) / 4);
         q += static_cast<int>(blockDim.x * blockDim.y))
        dst[q] = src[q];
    __syncthreads();
    ByteRun u = geometry;
    int r = static_cast<int>(blockIdx.x * blockDim.x + threadIdx.x);
    u.j = static_cast<int>(blockIdx.y * blockDim.y + threadIdx.y);
    u.k0 = static_cast<int>(blockIdx.z) * kByteChunk;
    if (r >= u.nx / kByteRun || u.j >= u.ny) return;
    u.x0 = r * kByteRun;
    uint32_t mask = Mode == ClassifyMode::vote ? vote_run_bricks(u, t) : paper_run_bricks(u, t);
    if (mask) store_run_bricks(u, Mode == ClassifyMode::vote, mask, flags);
}
#endif

// True if the run path applies: uint8 voxels and rows of whole runs.
static bool runs_apply(VoxelType type, int nx) { return type == VoxelType::u8 && nx % kByteRun == 0; }

// Geometry of the run path for this volume (x0, j, k0 filled per run).
static ByteRun run_geometry(const DeviceVolume& v) {
    int log2b = 0;
    while ((1 << log2b) < v.grid.B) ++log2b;
    return {reinterpret_cast<const uint8_t*>(raw(v.voxels)),
            v.nx,
            v.ny,
            v.nz,
            log2b,
            v.grid.bnx,
            v.grid.bny,
            v.grid.bnz,
            0,
            0,
            0};
}

// Classifies volume v by runs into c.flags (vote or paper mode; runs_apply must hold).
static void classify_runs_into_flags(Classifier& c, const DeviceVolume& v, const TFTable& tf, ClassifyMode mode) {
    uint8_t* out = raw(c.flags);
    ByteRun geometry = run_geometry(v);
#if defined(__CUDACC__)
    cuda_check(cudaMemsetAsync(out, 0, v.grid.count()), "clear flags");
    ByteTables* tables = reinterpret_cast<ByteTables*>(c.scratch.allocate(sizeof(ByteTables)));
    byte_tables_kernel<<<1, 256>>>(tf, tables);
    dim3 threads(32, kRunRowsY);
    dim3 blocks((v.nx / kByteRun + 31) / 32, (v.ny + kRunRowsY - 1) / kRunRowsY, (v.nz + kByteChunk - 1) / kByteChunk);
    if (mode == ClassifyMode::vote)
        byte_runs_kernel<ClassifyMode::vote><<<blocks, threads>>>(geometry, tables, out);
    else
        byte_runs_kernel<ClassifyMode::paper><<<blocks, threads>>>(geometry, tables, out);
    cuda_check(cudaGetLastError(), "classify kernel");
    c.scratch.deallocate(reinterpret_cast<char*>(tables), sizeof(ByteTables));
#else
    thrust::fill(c.flags.begin(), c.flags.end(), uint8_t{0});
    ByteTables t;
    for (int w = 0; w < 8; ++w) t.vote_bits[w] = 0;
    for (int value = 0; value < 256; ++value)
        if (byte_table_entry(tf, value, t)) t.vote_bits[value >> 5] |= 1u << (value & 31);
    int64_t items = static_cast<int64_t>(v.nx / kByteRun) * v.ny * ((v.nz + kByteChunk - 1) / kByteChunk);
    thrust::for_each(thrust::device, thrust::counting_iterator<int64_t>(0), thrust::counting_iterator<int64_t>(items),
                     ClassifyRuns{geometry, &t, mode, out});
#endif
}

#if !defined(__CUDACC__)
// Classifies volume v by slabs (cpu_classify.h) into c.flags; false if the thresholds do not apply.
static bool classify_slabs_into_flags(Classifier& c, const DeviceVolume& v, const TFTable& tf, ClassifyMode mode) {
    const bool vote = mode == ClassifyMode::vote;
    if (v.grid.B % 4 != 0) return false;
    if (v.type == VoxelType::f32) {
        if (c.nan_state < 0)
            c.nan_state =
                has_nan(reinterpret_cast<const float*>(raw(v.voxels)), static_cast<int64_t>(v.nx) * v.ny * v.nz) ? 1
                                                                                                                 : 0;
        if (c.nan_state) return false;
    }
    CpuThresholdCache& cache = c.cpu_thresholds[vote ? 1 : 0];
    if (cache.tf_version != c.tf_version) {
        v.with_voxel_type([&](auto tag) {
            using T = decltype(tag);
            cache.t = vote ? vote_thresholds<T>(tf) : paper_thresholds<T>(tf);
        });
        cache.tf_version = c.tf_version;
    }
    if (cache.t.count < 0) return false;
    v.with_voxel_type([&](auto tag) {
        using T = decltype(tag);
        classify_slabs<T>(reinterpret_cast<const T*>(raw(v.voxels)), v.grid, vote, cache.t, tf, raw(c.flags));
    });
    return true;
}
#endif

const TFTable& Classifier::classification_tf(const TransferFunctionData& tf) {
    bool same = tf_device && tf.lo == tf_host.lo && tf.hi == tf_host.hi && tf.table.size() == tf_host.table.size() &&
                std::equal(tf.table.begin(), tf.table.end(), tf_host.table.begin(), [](const Rgba& a, const Rgba& b) {
                    return a.r == b.r && a.g == b.g && a.b == b.b && a.a == b.a;
                });
    if (!same) {
        tf_device = std::make_unique<DeviceTF>(tf, 0.0f);
        tf_host = tf;
        ++tf_version;
    }
    return tf_device->view;
}

void Classifier::classify(const DeviceVolume& v, const TFTable& tf, ClassifyMode mode, ClassifyPath path) {
    auto first = thrust::counting_iterator<int64_t>(0);
    auto last = thrust::counting_iterator<int64_t>(v.grid.count());
    uint8_t* out = raw(flags);
    if (mode == ClassifyMode::range) {
        thrust::for_each(async_policy(), first, last, ClassifyRange{raw(v.ranges), tf, out});
        return;
    }
#if defined(__CUDACC__)
    if ((path == ClassifyPath::fastest || path == ClassifyPath::runs) && runs_apply(v.type, v.nx)) {
        classify_runs_into_flags(*this, v, tf, mode);
        return;
    }
    if (path == ClassifyPath::fastest) {  // the per-cell (vote) or per-voxel (paper) kernels
        cuda_check(cudaMemsetAsync(out, 0, v.grid.count()), "clear flags");
        v.with_voxel_type([&](auto tag) {
            using T = decltype(tag);
            constexpr int threads = 128;
            if (mode == ClassifyMode::vote) {
                dim3 blocks((v.nx + 1 + threads - 1) / threads, v.ny + 1, v.nz + 1);
                vote_cells_kernel<T><<<blocks, threads>>>(v.voxel_grid<T>(), v.grid, tf, out);
            } else {
                dim3 blocks((v.nx + threads - 1) / threads, v.ny, v.nz);
                vote_voxels_kernel<T><<<blocks, threads>>>(v.voxel_grid<T>(), v.grid, tf, out);
            }
            cuda_check(cudaGetLastError(), "classify kernel");
        });
        return;
    }
#else
    if ((path == ClassifyPath::fastest || path == ClassifyPath::slabs) && classify_slabs_into_flags(*this, v, tf, mode))
        return;
    if (path == ClassifyPath::runs && runs_apply(v.type, v.nx)) {
        classify_runs_into_flags(*this, v, tf, mode);
        return;
    }
#endif
    // per_brick, and every path that does not apply: the reference functors (each writes its flag), in
    // bands of bricks between polls for interruption.
    double apron = static_cast<double>(v.grid.B + 2) * (v.grid.B + 2) * (v.grid.B + 2);
    v.with_voxel_type([&](auto tag) {
        using T = decltype(tag);
        run_banded(v.grid.count(), interrupt_band(kClassifyWorkPerVoxel * apron), [&](int64_t begin, int64_t end) {
            if (mode == ClassifyMode::vote)
                thrust::for_each(async_policy(), first + begin, first + end,
                                 ClassifyVote<T>{v.voxel_grid<T>(), v.grid, tf, out});
            else
                thrust::for_each(async_policy(), first + begin, first + end,
                                 ClassifyPaper<T>{v.voxel_grid<T>(), v.grid, tf, out});
        });
    });
}

double Classifier::classify_timed(const DeviceVolume& v, const TransferFunctionData& tfd, ClassifyMode mode,
                                  ClassifyPath path) {
    const TFTable& tf = classification_tf(tfd);
    PhaseTimer timer;
    timer.start();
    classify(v, tf, mode, path);
    return timer.stop();
}

std::vector<int32_t> VolumeCore::classify(const TransferFunctionData& tfd, ClassifyMode mode, double* ms,
                                          ClassifyPath path) {
    Classifier& c = impl->classifier;
    double t = c.classify_timed(impl->volume, tfd, mode, path);
    if (ms) *ms = t;
    thrust::device_vector<int32_t> buffer, ids;
    compact_flags(c, c.flags, buffer, ids);
    std::vector<int32_t> out(ids.size());
    thrust::copy(ids.begin(), ids.end(), out.begin());
    return out;
}

}  // namespace BVH_NS
}  // namespace bvh
