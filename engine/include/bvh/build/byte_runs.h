// byte_runs.h — classification of uint8 volumes by runs: the vote- and paper-mode decisions
// of 16 consecutive voxels (cells) along x, one row, over a chunk of 8 planes along z.
//
// The per-brick functors in classify.cu define the result (ClassifyVote: a range query per
// trilinear cell a sample inside the brick can fall in; ClassifyPaper: the table's alpha per
// voxel). These functions decide the same cells and voxels with far fewer instructions:
//  - bytes are held two per 16-bit lane (even and odd bytes apart), so min/max handle two
//    voxels per operation — one instruction on Hopper (PTX min.u16x2/max.u16x2, DPX), plain
//    code on the host;
//  - a whole run is screened first with one range query over its min..max: the query is
//    monotone in its range (a wider range counts a superset of table entries), so a run that
//    fails it has no cell that passes, and for paper mode no voxel that votes (a zero-alpha
//    stretch of the table interpolates to zero alpha);
//  - per-value tables hold the shared TFTable code's answers for each byte value, so a cell
//    or voxel test is two table reads, bit for bit the per-brick functors' decision.
// Cells -1 (on each axis) are not visited: their values are a subset of cell 0's and their
// one brick is one of cell 0's, so they cannot add a flag.
// A run returns the bricks it marks as a bit mask (bit 8*zrel + xrel, relative to the first
// brick of the run on each axis) so that its caller writes each flag at most once.
#pragma once

#include <cstring>

#include "bvh/core/bricks.h"
#include "bvh/core/transfer_function.h"

namespace bvh {

constexpr int kByteRun = 16;   // voxels (cells) per run along x; the volume's nx must be a multiple
constexpr int kByteChunk = 8;  // planes (cells) per run along z

// Per-value answers of the shared TFTable code for byte values 0..255:
// any_alpha(a, b) == through[b] > below[a]; paper's vote of value v is bit v of vote_bits.
struct ByteTables {
    int32_t below[256];     // TFTable::count_below(v)
    int32_t through[256];   // TFTable::count_through(v)
    uint32_t vote_bits[8];  // bit v: TFTable::lookup(v).a > 0
};
static_assert(sizeof(ByteTables) == 2080, "ByteTables is 2 x 256 ints + 256 bits");

// Entry v of the tables (the vote bit is returned for the caller to pack).
BVH_HDI bool byte_table_entry(const TFTable& tf, int v, ByteTables& t) {
    float f = static_cast<float>(v);
    t.below[v] = tf.count_below(f);
    t.through[v] = tf.count_through(f);
    return tf.lookup(f).a > 0.0f;
}

// Lane-wise minimum / maximum of two pairs of 16-bit lanes.
BVH_HDI uint32_t min_u16x2(uint32_t a, uint32_t b) {
#if defined(__CUDA_ARCH__) && __CUDA_ARCH__ >= 900
    uint32_t r;
    asm("min.u16x2 %0, %1, %2;" : "=r"(r) : "r"(a), "r"(b));
    return r;
#else
    return min_of(a & 0xffffu, b & 0xffffu) | (min_of(a >> 16, b >> 16) << 16);
#endif
}
BVH_HDI uint32_t max_u16x2(uint32_t a, uint32_t b) {
#if defined(__CUDA_ARCH__) && __CUDA_ARCH__ >= 900
    uint32_t r;
    asm("max.u16x2 %0, %1, %2;" : "=r"(r) : "r"(a), "r"(b));
    return r;
#else
    return max_of(a & 0xffffu, b & 0xffffu) | (max_of(a >> 16, b >> 16) << 16);
#endif
}

// 16 voxels of a row as 16-bit lanes: e[w] holds bytes 4w and 4w+2, o[w] bytes 4w+1 and 4w+3.
struct ByteLanes {
    uint32_t e[4], o[4];
};

// Loads 16 bytes (16-byte aligned) and splits them into lanes.
BVH_HDI ByteLanes load_lanes(const uint8_t* p) {
    uint32_t w[4];
#if defined(__CUDA_ARCH__)
    uint4 v = __ldg(reinterpret_cast<const uint4*>(p));
    w[0] = v.x;
    w[1] = v.y;
    w[2] = v.z;
    w[3] = v.w;
#else
    std::memcpy(w, p, sizeof(w));
#endif
    ByteLanes l;
    BVH_UNROLL
    for (int q = 0; q < 4; ++q) {
        l.e[q] = w[q] & 0x00ff00ffu;
        l.o[q] = (w[q] >> 8) & 0x00ff00ffu;
    }
    return l;
}

// Smallest / largest lane value of the 16 voxels.
BVH_HDI uint32_t smallest_lane(const ByteLanes& a) {
    uint32_t m = min_u16x2(min_u16x2(min_u16x2(a.e[0], a.e[1]), min_u16x2(a.e[2], a.e[3])),
                           min_u16x2(min_u16x2(a.o[0], a.o[1]), min_u16x2(a.o[2], a.o[3])));
    return min_of(m & 0xffffu, m >> 16);
}
BVH_HDI uint32_t largest_lane(const ByteLanes& a) {
    uint32_t m = max_u16x2(max_u16x2(max_u16x2(a.e[0], a.e[1]), max_u16x2(a.e[2], a.e[3])),
                           max_u16x2(max_u16x2(a.o[0], a.o[1]), max_u16x2(a.o[2], a.o[3])));
    return max_of(m & 0xffffu, m >> 16);
}

// Lane-wise minimum / maximum of two rows.
BVH_HDI ByteLanes lanes_min(const ByteLanes& a, const ByteLanes& b) {
    ByteLanes m;
    BVH_UNROLL
    for (int q = 0; q < 4; ++q) {
        m.e[q] = min_u16x2(a.e[q], b.e[q]);
        m.o[q] = min_u16x2(a.o[q], b.o[q]);
    }
    return m;
}
BVH_HDI ByteLanes lanes_max(const ByteLanes& a, const ByteLanes& b) {
    ByteLanes m;
    BVH_UNROLL
    for (int q = 0; q < 4; ++q) {
        m.e[q] = max_u16x2(a.e[q], b.e[q]);
        m.o[q] = max_u16x2(a.o[q], b.o[q]);
    }
    return m;
}

// Bit mask (relative to brick b0) of the bricks whose vote-mode cell range holds cell c >= 0:
// brick c >> log2b, and the next brick when cell c is that brick's cell -1 (see bricks_of_cell).
BVH_HDI uint32_t cell_brick_bits(int c, int log2b, int bn, int b0) {
    int a = c >> log2b;
    uint32_t bits = 1u << (a - b0);
    if (((c + 1) & ((1 << log2b) - 1)) == 0 && a + 1 < bn) bits |= 1u << (a + 1 - b0);
    return bits;
}

// Geometry of one run: x0 (multiple of 16) and row j of a uint8 grid, planes from k0.
struct ByteRun {
    const uint8_t* data;
    int nx, ny, nz;
    int log2b, bnx, bny, bnz;
    int x0, j, k0;
};

// Vote mode: bricks marked by cells x0..x0+15 of cell row j, cell planes k0 .. min(k0+8, nz)-1.
BVH_HDI uint32_t vote_run_bricks(const ByteRun& u, const ByteTables& t) {
    const size_t plane = static_cast<size_t>(u.ny) * u.nx;
    const uint8_t* row0 = u.data + static_cast<size_t>(u.j) * u.nx + u.x0;
    const uint8_t* row1 = u.data + static_cast<size_t>(min_of(u.j + 1, u.ny - 1)) * u.nx + u.x0;
    const int next = u.x0 + kByteRun < u.nx ? kByteRun : kByteRun - 1;  // column x0+16, clamped to the volume
    // Every load first (planes k0 .. k0+8, clamped), for memory-level parallelism.
    ByteLanes a[kByteChunk + 1], b[kByteChunk + 1];
    uint32_t xa[kByteChunk + 1], xb[kByteChunk + 1];
    BVH_UNROLL
    for (int p = 0; p <= kByteChunk; ++p) {
        size_t off = static_cast<size_t>(min_of(u.k0 + p, u.nz - 1)) * plane;
        a[p] = load_lanes(row0 + off);
        b[p] = load_lanes(row1 + off);
        xa[p] = row0[off + next];
        xb[p] = row1[off + next];
    }
    const int bx0 = u.x0 >> u.log2b, bz0 = u.k0 >> u.log2b;
    uint32_t mask = 0;
    ByteLanes pmin, pmax;  // previous plane: min / max over rows j, j+1 per column
    uint32_t pxmin = 0, pxmax = 0, plo = 0, phi = 0;
    BVH_UNROLL
    for (int p = 0; p <= kByteChunk; ++p) {
        ByteLanes cmin = lanes_min(a[p], b[p]), cmax = lanes_max(a[p], b[p]);
        uint32_t cxmin = min_of(xa[p], xb[p]), cxmax = max_of(xa[p], xb[p]);
        uint32_t lo = min_of(smallest_lane(cmin), cxmin), hi = max_of(largest_lane(cmax), cxmax);
        int k = u.k0 + p - 1;  // cell plane k blends planes k and k+1
        if (p > 0 && k < u.nz && t.through[max_of(hi, phi)] > t.below[min_of(lo, plo)]) {
            uint32_t xbits = 0;
            BVH_UNROLL
            for (int w = 0; w < 4; ++w) {
                uint32_t ze_min = min_u16x2(pmin.e[w], cmin.e[w]), zo_min = min_u16x2(pmin.o[w], cmin.o[w]);
                uint32_t ze_max = max_u16x2(pmax.e[w], cmax.e[w]), zo_max = max_u16x2(pmax.o[w], cmax.o[w]);
                // Column 4w+4: the next word's first even byte, or column x0+16 (recomputed here
                // rather than kept from a whole-row pass: fewer live registers).
                uint32_t n_min = w < 3 ? min_u16x2(pmin.e[w + 1], cmin.e[w + 1]) & 0xffffu : min_of(pxmin, cxmin);
                uint32_t n_max = w < 3 ? max_u16x2(pmax.e[w + 1], cmax.e[w + 1]) & 0xffffu : max_of(pxmax, cxmax);
                // Cells 4w, 4w+2 blend columns (4w, 4w+1), (4w+2, 4w+3); cells 4w+1, 4w+3 blend
                // (4w+1, 4w+2), (4w+3, 4w+4).
                uint32_t even_min = min_u16x2(ze_min, zo_min), even_max = max_u16x2(ze_max, zo_max);
                uint32_t odd_min = min_u16x2(zo_min, (ze_min >> 16) | (n_min << 16));
                uint32_t odd_max = max_u16x2(zo_max, (ze_max >> 16) | (n_max << 16));
                BVH_UNROLL
                for (int lane = 0; lane < 2; ++lane) {
                    int s = 16 * lane, c = u.x0 + 4 * w + 2 * lane;
                    if (t.through[(even_max >> s) & 0xffffu] > t.below[(even_min >> s) & 0xffffu])
                        xbits |= cell_brick_bits(c, u.log2b, u.bnx, bx0);
                    if (t.through[(odd_max >> s) & 0xffffu] > t.below[(odd_min >> s) & 0xffffu])
                        xbits |= cell_brick_bits(c + 1, u.log2b, u.bnx, bx0);
                }
            }
            uint32_t zbits = cell_brick_bits(k, u.log2b, u.bnz, bz0);
            BVH_UNROLL
            for (int zb = 0; zb < 3; ++zb) {
                if ((zbits >> zb) & 1u) mask |= xbits << (8 * zb);
            }
        }
        pmin = cmin;
        pmax = cmax;
        pxmin = cxmin;
        pxmax = cxmax;
        plo = lo;
        phi = hi;
    }
    return mask;
}

// Paper mode: bricks marked by voxels x0..x0+15 of row j, planes k0 .. min(k0+8, nz)-1.
BVH_HDI uint32_t paper_run_bricks(const ByteRun& u, const ByteTables& t) {
    const size_t plane = static_cast<size_t>(u.ny) * u.nx;
    const uint8_t* row = u.data + static_cast<size_t>(u.j) * u.nx + u.x0;
    const int planes = min_of(kByteChunk, u.nz - u.k0);
    ByteLanes a[kByteChunk];
    BVH_UNROLL
    for (int p = 0; p < kByteChunk; ++p)
        a[p] = load_lanes(row + static_cast<size_t>(min_of(u.k0 + p, u.nz - 1)) * plane);
    const int bx0 = u.x0 >> u.log2b, bz0 = u.k0 >> u.log2b;
    uint32_t mask = 0;
    BVH_UNROLL
    for (int p = 0; p < kByteChunk; ++p) {
        if (p >= planes || t.through[largest_lane(a[p])] <= t.below[smallest_lane(a[p])]) continue;
        uint32_t xbits = 0;
        BVH_UNROLL
        for (int w = 0; w < 4; ++w) {
            BVH_UNROLL
            for (int q = 0; q < 4; ++q) {
                uint32_t v = ((q & 1) ? a[p].o[w] : a[p].e[w]) >> (16 * (q >> 1)) & 0xffu;
                if ((t.vote_bits[v >> 5] >> (v & 31)) & 1u) xbits |= 1u << (((u.x0 + 4 * w + q) >> u.log2b) - bx0);
            }
        }
        mask |= xbits << (8 * (((u.k0 + p) >> u.log2b) - bz0));
    }
    return mask;
}

}  // namespace bvh
