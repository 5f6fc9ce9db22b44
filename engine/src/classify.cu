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
// shared path bit for bit (tests compare them with the cpu backend). Used for voxel types
// and widths the byte kernels below do not take.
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

// CUDA tuning of paper mode: one thread per voxel marks its brick (generic voxel types).
template <class T>
__global__ void vote_voxels_kernel(VoxelGrid<T> g, BrickGrid bg, TFTable tf, uint8_t* flags) {
    int i = static_cast<int>(blockIdx.x * blockDim.x + threadIdx.x);
    int j = static_cast<int>(blockIdx.y), k = static_cast<int>(blockIdx.z);
    if (i >= g.nx) return;
    if (tf.lookup(g.at(i, j, k)).a > 0.0f) flags[bg.linear({i / bg.B, j / bg.B, k / bg.B})] = 1;
}

// ---- uint8 byte kernels (nx a multiple of 16): the classification speed path -------------
// A thread owns a run of 16 voxels (cells) along x, read as one 16-byte load per row, one row
// (or cell row) j, and a chunk of 8 planes (cells) along z. Min/max work on four bytes at a
// time (__vminu4/__vmaxu4); a run whose min..max range cannot reach a non-zero alpha is skipped
// whole (the range query is monotone in its range), otherwise its cells or voxels are tested one
// by one through tables that hold, per byte value, the exact results of the shared TFTable code.
// The thread collects the bricks it marks in a bit mask and writes each flag at most once,
// after testing it. Cells -1 (each axis) are not visited: their values are a subset of cell 0's
// and their one brick is cell 0's, so they can add no flag.
constexpr int kByteRun = 16;     // voxels per thread along x
constexpr int kByteChunk = 8;    // planes per thread along z
constexpr int kByteRowsY = 4;    // rows per block along y (blockDim.x = 32 runs)

// Per-value tables of the byte kernels, filled by byte_tables_kernel from the shared TFTable
// code: any_alpha(a, b) == through[b] > below[a]; paper's vote of value v is bit v of vote_bits.
struct ByteTables {
    int32_t below[256];     // TFTable::count_below(v)
    int32_t through[256];   // TFTable::count_through(v)
    uint32_t vote_bits[8];  // bit v: TFTable::lookup(v).a > 0
};
static_assert(sizeof(ByteTables) == 2080, "ByteTables is 2 x 256 ints + 256 bits");

__global__ void byte_tables_kernel(TFTable tf, ByteTables* out) {
    int v = static_cast<int>(threadIdx.x);
    float f = static_cast<float>(v);
    out->below[v] = tf.count_below(f);
    out->through[v] = tf.count_through(f);
    unsigned vote = __ballot_sync(0xffffffffu, tf.lookup(f).a > 0.0f);
    if ((v & 31) == 0) out->vote_bits[v >> 5] = vote;
}

// Copies the tables into shared memory (all threads of the block take part).
__device__ inline void load_byte_tables(const ByteTables* src, ByteTables& dst) {
    const int32_t* s = reinterpret_cast<const int32_t*>(src);
    int32_t* d = reinterpret_cast<int32_t*>(&dst);
    int tid = static_cast<int>(threadIdx.y * blockDim.x + threadIdx.x), n = static_cast<int>(blockDim.x * blockDim.y);
    for (int q = tid; q < static_cast<int>(sizeof(ByteTables) / 4); q += n) d[q] = s[q];
    __syncthreads();
}

__device__ inline uint4 vmin16(uint4 a, uint4 b) {
    return {__vminu4(a.x, b.x), __vminu4(a.y, b.y), __vminu4(a.z, b.z), __vminu4(a.w, b.w)};
}
__device__ inline uint4 vmax16(uint4 a, uint4 b) {
    return {__vmaxu4(a.x, b.x), __vmaxu4(a.y, b.y), __vmaxu4(a.z, b.z), __vmaxu4(a.w, b.w)};
}
// Smallest / largest of the 16 bytes.
__device__ inline uint32_t hmin16(uint4 a) {
    uint32_t m = __vminu4(__vminu4(a.x, a.y), __vminu4(a.z, a.w));
    m = __vminu4(m, m >> 16);
    return __vminu4(m, m >> 8) & 0xffu;
}
__device__ inline uint32_t hmax16(uint4 a) {
    uint32_t m = __vmaxu4(__vmaxu4(a.x, a.y), __vmaxu4(a.z, a.w));
    m = __vmaxu4(m, m >> 16);
    return __vmaxu4(m, m >> 8) & 0xffu;
}
__device__ inline uint32_t byte_of(uint4 a, int q) {
    uint32_t w = q < 4 ? a.x : q < 8 ? a.y : q < 12 ? a.z : a.w;
    return (w >> (8 * (q & 3))) & 0xffu;
}
// Pairs neighbouring columns: byte q of the result combines columns q and q+1 (the 17th column
// comes in `next`) by min (or max).
__device__ inline uint4 pair_min_x(uint4 c, uint32_t next) {
    return {__vminu4(c.x, __funnelshift_r(c.x, c.y, 8)), __vminu4(c.y, __funnelshift_r(c.y, c.z, 8)),
            __vminu4(c.z, __funnelshift_r(c.z, c.w, 8)), __vminu4(c.w, __funnelshift_r(c.w, next, 8))};
}
__device__ inline uint4 pair_max_x(uint4 c, uint32_t next) {
    return {__vmaxu4(c.x, __funnelshift_r(c.x, c.y, 8)), __vmaxu4(c.y, __funnelshift_r(c.y, c.z, 8)),
            __vmaxu4(c.z, __funnelshift_r(c.z, c.w, 8)), __vmaxu4(c.w, __funnelshift_r(c.w, next, 8))};
}

// Writes the flags of the bricks in `mask` (bit 8*zrel + xrel: brick (bx0 + xrel, by, bz0 + zrel)),
// testing each before the store so bricks many threads mark are read, not written, repeatedly.
__device__ inline void store_brick_mask(const BrickGrid& bg, uint32_t mask, int bx0, int by, int bz0, uint8_t* flags) {
    while (mask) {
        int bit = __ffs(mask) - 1;
        mask &= mask - 1;
        int64_t id = bg.linear({bx0 + (bit & 7), by, bz0 + (bit >> 3)});
        if (flags[id] == 0) flags[id] = 1;
    }
}

// Bit mask (relative to brick b0) of the bricks whose vote-mode cell range holds cell c >= 0:
// brick c/B, and brick (c+1)/B when cell c is that brick's cell -1 (see bricks_of_cell).
__device__ inline uint32_t cell_brick_bits(int c, int B, int bn, int b0) {
    int a = c / B;
    uint32_t bits = 1u << (a - b0);
    if ((c + 1) % B == 0 && a + 1 < bn) bits |= 1u << (a + 1 - b0);
    return bits;
}

// vote mode on uint8 volumes: cells (x, j, k), x in the thread's run, k in its chunk.
__global__ void __launch_bounds__(32 * kByteRowsY) vote_cells_u8_kernel(VoxelGrid<uint8_t> g, BrickGrid bg,
                                                                       const ByteTables* tables, uint8_t* flags) {
    __shared__ ByteTables t;
    load_byte_tables(tables, t);
    const int runs = g.nx / kByteRun, lane = static_cast<int>(threadIdx.x);
    const int r = static_cast<int>(blockIdx.x) * 32 + lane;
    const int j = static_cast<int>(blockIdx.y * kByteRowsY + threadIdx.y);
    const int k0 = static_cast<int>(blockIdx.z) * kByteChunk;
    // Inactive threads compute on clamped indices so that the whole warp takes part in shuffles.
    const bool active = r < runs && j < g.ny;
    const int rc = min_of(r, runs - 1), jc = min_of(j, g.ny - 1), j1 = min_of(jc + 1, g.ny - 1);
    const int x0 = rc * kByteRun;
    const size_t plane = static_cast<size_t>(g.ny) * g.nx;
    const uint8_t* row0 = g.data + static_cast<size_t>(jc) * g.nx + x0;
    const uint8_t* row1 = g.data + static_cast<size_t>(j1) * g.nx + x0;
    // All loads first (planes k0 .. k0+8, clamped to the volume), for memory-level parallelism.
    uint4 a[kByteChunk + 1], b[kByteChunk + 1];
#pragma unroll
    for (int p = 0; p <= kByteChunk; ++p) {
        size_t off = static_cast<size_t>(min_of(k0 + p, g.nz - 1)) * plane;
        a[p] = __ldg(reinterpret_cast<const uint4*>(row0 + off));
        b[p] = __ldg(reinterpret_cast<const uint4*>(row1 + off));
    }
    const int bx0 = x0 / bg.B, bz0 = k0 / bg.B;
    uint32_t mask = 0;
    uint4 prev_min{}, prev_max{};
    uint32_t prev_emin = 0, prev_emax = 0;
#pragma unroll
    for (int p = 0; p <= kByteChunk; ++p) {
        uint4 cmin = vmin16(a[p], b[p]), cmax = vmax16(a[p], b[p]);  // over rows j, j+1
        // Column x0+16 of this plane: the next run's first column, or the clamped last column.
        uint32_t nmin = __shfl_down_sync(0xffffffffu, cmin.x, 1) & 0xffu;
        uint32_t nmax = __shfl_down_sync(0xffffffffu, cmax.x, 1) & 0xffu;
        uint32_t emin, emax;
        if (rc == runs - 1) {
            emin = cmin.w >> 24;
            emax = cmax.w >> 24;
        } else if (lane == 31) {
            size_t off = static_cast<size_t>(min_of(k0 + p, g.nz - 1)) * plane + kByteRun;
            uint32_t u = row0[off], v = row1[off];
            emin = min_of(u, v);
            emax = max_of(u, v);
        } else {
            emin = nmin;
            emax = nmax;
        }
        int k = k0 + p - 1;  // cell plane k blends planes k and k+1
        if (p > 0 && k < g.nz) {
            uint4 m = pair_min_x(vmin16(prev_min, cmin), min_of(prev_emin, emin));
            uint4 M = pair_max_x(vmax16(prev_max, cmax), max_of(prev_emax, emax));
            if (t.through[hmax16(M)] > t.below[hmin16(m)]) {
                uint32_t xbits = 0;
                for (int q = 0; q < kByteRun; ++q)
                    if (t.through[byte_of(M, q)] > t.below[byte_of(m, q)]) xbits |= cell_brick_bits(x0 + q, bg.B, bg.bnx, bx0);
                uint32_t zbits = cell_brick_bits(k, bg.B, bg.bnz, bz0);
                for (uint32_t z = zbits; z; z &= z - 1) mask |= xbits << (8 * (__ffs(z) - 1));
            }
        }
        prev_min = cmin;
        prev_max = cmax;
        prev_emin = emin;
        prev_emax = emax;
    }
    if (!active || !mask) return;
    const int by0 = j / bg.B;
    for (uint32_t y = cell_brick_bits(j, bg.B, bg.bny, by0); y; y &= y - 1)
        store_brick_mask(bg, mask, bx0, by0 + __ffs(y) - 1, bz0, flags);
}

// paper mode on uint8 volumes: voxels (x, j, z), x in the thread's run, z in its chunk. The
// range query screens a run first: it is conservative for the lookup's alpha (a zero-alpha
// table stretch interpolates to zero), so a screened-out run holds no voting voxel.
__global__ void __launch_bounds__(32 * kByteRowsY) vote_voxels_u8_kernel(VoxelGrid<uint8_t> g, BrickGrid bg,
                                                                        const ByteTables* tables, uint8_t* flags) {
    __shared__ ByteTables t;
    load_byte_tables(tables, t);
    const int runs = g.nx / kByteRun;
    const int r = static_cast<int>(blockIdx.x) * 32 + static_cast<int>(threadIdx.x);
    const int j = static_cast<int>(blockIdx.y * kByteRowsY + threadIdx.y);
    const int k0 = static_cast<int>(blockIdx.z) * kByteChunk;
    if (r >= runs || j >= g.ny) return;
    const int x0 = r * kByteRun, planes = min_of(kByteChunk, g.nz - k0);
    const size_t plane = static_cast<size_t>(g.ny) * g.nx;
    const uint8_t* row = g.data + static_cast<size_t>(k0) * plane + static_cast<size_t>(j) * g.nx + x0;
    uint4 a[kByteChunk];
#pragma unroll
    for (int p = 0; p < kByteChunk; ++p)
        a[p] = __ldg(reinterpret_cast<const uint4*>(row + static_cast<size_t>(min_of(p, planes - 1)) * plane));
    const int bx0 = x0 / bg.B, bz0 = k0 / bg.B;
    uint32_t mask = 0;
#pragma unroll
    for (int p = 0; p < kByteChunk; ++p) {
        if (p >= planes || t.through[hmax16(a[p])] <= t.below[hmin16(a[p])]) continue;
        uint32_t xbits = 0;
        for (int q = 0; q < kByteRun; ++q) {
            uint32_t v = byte_of(a[p], q);
            if ((t.vote_bits[v >> 5] >> (v & 31)) & 1u) xbits |= 1u << ((x0 + q) / bg.B - bx0);
        }
        if (xbits) mask |= xbits << (8 * ((k0 + p) / bg.B - bz0));
    }
    if (mask) store_brick_mask(bg, mask, bx0, j / bg.B, bz0, flags);
}
#endif

void VolumeCore::Impl::classify_into_flags(const TFTable& tf, ClassifyMode mode) {
    auto first = thrust::counting_iterator<int64_t>(0);
    auto last = thrust::counting_iterator<int64_t>(grid.count());
    uint8_t* out = raw(flags);
    if (mode == ClassifyMode::range) {
        thrust::for_each(async_policy(), first, last, ClassifyRange{raw(ranges), tf, out});
        return;
    }
#if defined(__CUDACC__)
    cuda_check(cudaMemsetAsync(out, 0, grid.count()), "clear flags");
    if (type == VoxelType::u8 && nx % kByteRun == 0) {
        ByteTables* tables = reinterpret_cast<ByteTables*>(scratch.allocate(sizeof(ByteTables)));
        byte_tables_kernel<<<1, 256>>>(tf, tables);
        dim3 threads(32, kByteRowsY);
        dim3 blocks((nx / kByteRun + 31) / 32, (ny + kByteRowsY - 1) / kByteRowsY, (nz + kByteChunk - 1) / kByteChunk);
        if (mode == ClassifyMode::vote)
            vote_cells_u8_kernel<<<blocks, threads>>>(voxel_grid<uint8_t>(), grid, tables, out);
        else
            vote_voxels_u8_kernel<<<blocks, threads>>>(voxel_grid<uint8_t>(), grid, tables, out);
        cuda_check(cudaGetLastError(), "classify kernel");
        scratch.deallocate(reinterpret_cast<char*>(tables), sizeof(ByteTables));
        return;
    }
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
