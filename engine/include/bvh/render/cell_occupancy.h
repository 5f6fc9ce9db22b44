// cell_occupancy.h — the CPU backend's cell map (CellMap, grid.h): which trilinear cells of a
// uint8 volume may give a sample that the render's transfer function does not clear.
//
// Inside a non-empty brick most samples of a sparse scene are still clear: on the n-body volume
// under the sparse preset (256^3, 8^3 bricks) 94 % of the samples that naive marching
// interpolates blend only table entries of alpha 0 (TFTable::clear_at) and are dropped after
// their interpolation and table lookup. A trilinear blend of eight corner values never exceeds
// their largest by more than a few float rounding steps, so a cell whose largest corner value M
// satisfies values_clear(M) gives clear samples only: march_range counts such a sample, as it
// did, and skips its interpolation (VTK's fixed-point ray caster makes the same kind of test
// per 4^3 block of voxels, vtkFixedPointVolumeRayCastHelper.h).
//
// The skipped samples are exactly some of those clear_at would drop, so images and counters
// do not change (under pre-integration, only those whose segment is clear too:
// SegmentClassification::skips_clear, with OpenCellsOfEmptyBricks below). The map is a CPU
// tuning for every path: it is built per render (inside its time) only for the cells of the
// bricks the range-mode classification keeps, with SSE2 over rows of corners, and CUDA marches
// without it.
#pragma once

#include <cstring>

#include "bvh/core/grid.h"
#include "bvh/core/transfer_function.h"
#include "bvh/render/brick_occupancy.h"

namespace bvh {

// Relative slack on a cell's largest corner value (of |values| + 1) that covers the rounding of
// the seven lerps of a trilinear blend (each at most a few ulp) with room to spare.
constexpr float kCellValueMargin = 1.0f / 65536.0f;

// True if every value a trilinear blend of corner values in [vmin, vmax] can give is cleared by
// the table: its position, clamped, is at most clear_through (TFTable::clear_at).
BVH_HDI bool values_clear(const TFTable& tf, float vmin, float vmax) {
    float r = max_of(fabsf(vmin), fabsf(vmax));
    return tf.clear_through >= 0.0f && tf.position(vmax + (r + 1.0f) * kCellValueMargin) <= tf.clear_through;
}

// Words per cell row of the cell map (CellMap, grid.h) of a volume nx voxels wide (cells -1 .. nx - 1).
inline int cell_map_row_words(int nx) { return (nx + 1 + 31) / 32; }

// Words of the cell map of an nx x ny x nz volume.
inline int64_t cell_map_words(int nx, int ny, int nz) {
    return static_cast<int64_t>(cell_map_row_words(nx)) * (ny + 1) * static_cast<int64_t>(nz + 1);
}

// The map pays when the image's rays have at least this many sample positions (pixels times the
// volume diagonal over the step) per voxel: the samples that land in the filled bricks and the
// cells filled both grow with the bricks kept, filling costs about 5 instructions a cell and a
// skipped sample saves about 60. On the 2-core CPU machine (2026-12-20, 1 thread, sparse preset)
// the map sped up n-body 256^3 at 256^2 (3.5 positions per voxel) 1.25x naive and 1.22x BVH and
// the aneurism-like BVH render 1.11x, and cost the aneurism-like render at 128^2 (0.87) 11 % of
// its instructions and n-body 512^3 at 256^2 (0.87) 0.92-1.12x.
constexpr double kCellMapMinSamplesPerVoxel = 2.0;

// Largest corner value of a uint8 volume's cells that values_clear accepts (-1 if none):
// values_clear(0, m) holds for m <= limit only, as it grows with m.
inline int uint8_clear_limit(const TFTable& tf) {
    int limit = -1;
    while (limit < 255 && values_clear(tf, 0.0f, static_cast<float>(limit + 1))) ++limit;
    return limit;
}

// Sets the bits of cells i0..i1 (-1 <= i0, i1 <= nx - 1; none where i1 < i0) of one cell row of the
// map (bit i + 1), a word at a time.
inline void set_cell_bits(uint32_t* bits, int i0, int i1) {
    for (int b = i0 + 1; b <= i1 + 1;) {
        int w = b >> 5, sh = b & 31, count = min_of(32 - sh, i1 + 1 - b + 1);
        bits[w] |= count == 32 ? ~0u : ((1u << count) - 1u) << sh;
        b += count;
    }
}

// Fills the map's bits for the cells of the bricks a brick occupancy keeps, one brick row (by, bz)
// per work item: the cells c of brick b are those brick_of maps to it, b*B - 1 <= c <= b*B + B - 2
// (from cell -1 in the first brick to the volume's last cell n - 1 in the last), so the cell rows
// of one brick row are written by its item alone. An interior cell's bit is set where its largest
// corner exceeds the limit, a face cell's (-1 or n - 1 on some axis) always. `words` must be zero on
// entry; cells of other bricks stay 0, which is exact too: a sample whose cell maps to a brick the
// range-mode classification leaves clear has alpha 0 (rule 5).
struct CellOccupancyOfBricks {
    VoxelGrid<uint8_t> grid;
    BrickOccupancy occ;  // the bricks to fill (bnx, bny, bnz, log2_b and words)
    int limit;           // uint8_clear_limit
    int row_words;       // cell_map_row_words(grid.nx)
    uint32_t* words;

    // Cells [lo, hi] of brick b on an axis of n voxels (cells -1 .. n - 1).
    static void cell_span(int b, int B, int bn, int n, int& lo, int& hi) {
        lo = b * B - 1;
        hi = b == bn - 1 ? n - 1 : min_of(b * B + B - 2, n - 1);
    }

    void operator()(int64_t brick_row) const {
        int by = static_cast<int>(brick_row % occ.bny), bz = static_cast<int>(brick_row / occ.bny);
        int j0, j1, k0, k1;
        int B = 1 << occ.log2_b;
        cell_span(by, B, occ.bny, grid.ny, j0, j1);
        cell_span(bz, B, occ.bnz, grid.nz, k0, k1);
        int64_t row0 = (static_cast<int64_t>(bz) * occ.bny + by) * occ.bnx;
        for (int bx = 0; bx < occ.bnx; ++bx) {
            if (!kept(row0 + bx)) continue;
            int last = bx;  // a run of kept bricks along x: its cells in one span per cell row
            while (last + 1 < occ.bnx && kept(row0 + last + 1)) ++last;
            int i0, i1, unused;
            cell_span(bx, B, occ.bnx, grid.nx, i0, unused);
            cell_span(last, B, occ.bnx, grid.nx, unused, i1);
            for (int k = k0; k <= k1; ++k) {
                if (k < 0 || k > grid.nz - 2) {  // a face plane: every row open
                    for (int j = j0; j <= j1; ++j) fill_row(j, k, i0, i1);
                    continue;
                }
                int ja = max_of(j0, 0), jb = min_of(j1, grid.ny - 2);  // the interior rows
                for (int j = j0; j < ja; ++j) fill_row(j, k, i0, i1);
                if (ja <= jb) fill_interior_rows(k, ja, jb, i0, i1);
                for (int j = max_of(jb + 1, j0); j <= j1; ++j) fill_row(j, k, i0, i1);
            }
            bx = last;
        }
    }

    // True if the brick occupancy keeps brick `id`.
    bool kept(int64_t id) const { return (occ.words[id >> 5] >> (id & 31)) & 1u; }

    // fill_row for the interior rows ja..jb of plane k (0 <= ja, jb <= ny - 2, 0 <= k <= nz - 2),
    // stepping the rows' pointers instead of forming them per row: the same bits.
    void fill_interior_rows(int k, int ja, int jb, int i0, int i1) const {
        uint32_t* bits = words + (static_cast<int64_t>(k + 1) * (grid.ny + 1) + (ja + 1)) * row_words;
        size_t sy = static_cast<size_t>(grid.nx), sz = sy * static_cast<size_t>(grid.ny);
        const uint8_t* row = grid.data + static_cast<size_t>(k) * sz + static_cast<size_t>(ja) * sy;
        bool low_face = i0<0, high_face = i1> grid.nx - 2;
        int c0 = max_of(i0, 0), c1 = min_of(i1, grid.nx - 2);
        for (int j = ja; j <= jb; ++j, bits += row_words, row += sy) {
            if (low_face) set_cell_bits(bits, -1, -1);                     // cell -1
            if (high_face) set_cell_bits(bits, grid.nx - 1, grid.nx - 1);  // cell nx - 1
            fill_interior_cells(bits, row, c0, c1);
        }
    }

    // Sets the bits of cells i0..i1 of cell row (j, k): face cells, and interior cells whose
    // largest corner exceeds `limit`.
    void fill_row(int j, int k, int i0, int i1) const {
        uint32_t* bits = words + (static_cast<int64_t>(k + 1) * (grid.ny + 1) + (j + 1)) * row_words;
        if (j < 0 || j > grid.ny - 2 || k < 0 || k > grid.nz - 2) {  // a face row: every cell open
            set_cell_bits(bits, i0, i1);
            return;
        }
        if (i0 < 0) set_cell_bits(bits, -1, -1);                              // cell -1
        if (i1 > grid.nx - 2) set_cell_bits(bits, grid.nx - 1, grid.nx - 1);  // cell nx - 1
        size_t sy = static_cast<size_t>(grid.nx), sz = sy * static_cast<size_t>(grid.ny);
        const uint8_t* row = grid.data + static_cast<size_t>(k) * sz + static_cast<size_t>(j) * sy;
        fill_interior_cells(bits, row, max_of(i0, 0), min_of(i1, grid.nx - 2));
    }

    // Sets the bits (in cell row `bits`) of the interior cells i0..i1 (0 <= i0, i1 <= nx - 2) of
    // the row whose corners start at voxel row `row` (plane k, row j; interior on y and z) whose
    // largest corner exceeds `limit`, 15 cells per SSE2 step.
    void fill_interior_cells(uint32_t* bits, const uint8_t* row, int i0, int i1) const {
        size_t sy = static_cast<size_t>(grid.nx), sz = sy * static_cast<size_t>(grid.ny);
        constexpr int kChunk = 15;  // cells per 16 corners
        for (int x0 = i0; x0 <= i1; x0 += kChunk) {
            int count = min_of(kChunk, i1 - x0 + 1);
            uint32_t open = 0;
            const uint8_t* p = row + x0;
#if BVH_HOST_SIMD
            if (p + sz + sy + 16 <= grid.data + sz * static_cast<size_t>(grid.nz)) {  // 16 bytes inside the array
                __m128i m = _mm_max_epu8(_mm_max_epu8(_mm_loadu_si128(reinterpret_cast<const __m128i*>(p)),
                                                      _mm_loadu_si128(reinterpret_cast<const __m128i*>(p + sy))),
                                         _mm_max_epu8(_mm_loadu_si128(reinterpret_cast<const __m128i*>(p + sz)),
                                                      _mm_loadu_si128(reinterpret_cast<const __m128i*>(p + sz + sy))));
                __m128i cell_max = _mm_max_epu8(m, _mm_srli_si128(m, 1));
                __m128i over = _mm_subs_epu8(cell_max, _mm_set1_epi8(static_cast<char>(limit)));
                open = ~static_cast<uint32_t>(_mm_movemask_epi8(_mm_cmpeq_epi8(over, _mm_setzero_si128())));
                open &= (1u << count) - 1u;
            } else
#endif
            {
                for (int x = 0; x < count; ++x) {
                    int m = 0;
                    for (size_t off : {size_t{0}, sy, sz, sz + sy})
                        m = max_of(m, max_of<int>(p[off + x], p[off + x + 1]));
                    if (m > limit) open |= 1u << x;
                }
            }
            int w = (x0 + 1) >> 5, sh = (x0 + 1) & 31;
            bits[w] |= open << sh;
            if (sh + count > 32) bits[w + 1] |= open >> (32 - sh);
        }
    }
};

// Under pre-integration a clear bit must also mean that the cell's samples lie at table positions
// at most clear_through (a segment between two of them is clear, preintegration.h), which the
// cells of bricks the classification leaves out need not satisfy (their values may lie above the
// transfer function's features). Sets every bit of those cells, one brick row (by, bz) per work
// item as CellOccupancyOfBricks fills the kept ones (the same cells per brick, cell_span): the
// item's cell rows all get one mask, built in its first row and copied, so `words` must be zero on
// entry and this must run before CellOccupancyOfBricks (which only sets bits). The two together
// leave clear only the kept bricks' cells whose largest corner is at most their limit.
struct OpenCellsOfEmptyBricks {
    BrickOccupancy occ;  // the bricks kept (the others are opened)
    int nx, ny, nz;      // the volume's voxels
    int row_words;
    uint32_t* words;

    void operator()(int64_t brick_row) const {
        int by = static_cast<int>(brick_row % occ.bny), bz = static_cast<int>(brick_row / occ.bny);
        int j0, j1, k0, k1;
        int B = 1 << occ.log2_b;
        CellOccupancyOfBricks::cell_span(by, B, occ.bny, ny, j0, j1);
        CellOccupancyOfBricks::cell_span(bz, B, occ.bnz, nz, k0, k1);
        uint32_t* first = row(j0, k0);
        int64_t row0 = (static_cast<int64_t>(bz) * occ.bny + by) * occ.bnx;
        for (int bx = 0; bx < occ.bnx; ++bx) {
            if (kept(row0 + bx)) continue;
            int last = bx;  // a run of left-out bricks along x: its cells in one span
            while (last + 1 < occ.bnx && !kept(row0 + last + 1)) ++last;
            int i0, i1, unused;
            CellOccupancyOfBricks::cell_span(bx, B, occ.bnx, nx, i0, unused);
            CellOccupancyOfBricks::cell_span(last, B, occ.bnx, nx, unused, i1);
            set_cell_bits(first, i0, i1);
            bx = last;
        }
        for (int k = k0; k <= k1; ++k) {
            for (int j = j0; j <= j1; ++j) {
                if (j != j0 || k != k0)
                    std::memcpy(row(j, k), first, sizeof(uint32_t) * static_cast<size_t>(row_words));
            }
        }
    }

    // The words of cell row (j, k) (-1 <= j <= ny - 1, likewise k).
    uint32_t* row(int j, int k) const { return words + (static_cast<int64_t>(k + 1) * (ny + 1) + (j + 1)) * row_words; }

    // True if the brick occupancy keeps brick `id`.
    bool kept(int64_t id) const { return (occ.words[id >> 5] >> (id & 31)) & 1u; }
};

}  // namespace bvh
