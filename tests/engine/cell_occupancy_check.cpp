// cell_occupancy_check.cpp — checks the CPU backend's cell map (cell_occupancy.h) on random uint8
// volumes, brick occupancies and transfer functions (sizes 1, 2, 2^k +- 1, brick edges 4 and 8):
//   1. the filled bits equal a brute-force map: set where the cell's brick is kept and its largest
//      corner exceeds uint8_clear_limit, and uint8_clear_limit is the largest such limit;
//   2. every sample a clear cell can give is cleared by the table (TFTable::clear_at of its table
//      position), for weights 0, 1, just below 1 and random ones: the exactness the marcher needs;
//   3. the same check finds violations for a limit two values too high (the check has teeth).
// Built and run by test_cell_occupancy.py; prints "ok <checks> <violations of the wrong limit>"
// or the first failure and exits 1.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <vector>

#include "bvh/render/cell_occupancy.h"

using namespace bvh;

static long checks = 0;

static void expect(bool ok, const char* what, int a, int b, int c) {
    ++checks;
    if (!ok) {
        std::printf("failed: %s at (%d, %d, %d)\n", what, a, b, c);
        std::exit(1);
    }
}

struct Case {
    int nx, ny, nz, B;
};

// Number of cells of `grid` whose samples at random weights are not all cleared although the cell's
// largest corner is at most `limit` (clear cells under that limit that the table does not clear).
static long violations(const VoxelGrid<uint8_t>& g, const TFTable& tf, int limit, std::mt19937& rng, bool fail) {
    std::uniform_real_distribution<float> u(0.0f, 1.0f);
    const float edge[] = {0.0f, 1.0f, std::nextafter(1.0f, 0.0f), 0.5f};
    long bad = 0;
    for (int k = 0; k + 1 < g.nz; ++k)
        for (int j = 0; j + 1 < g.ny; ++j)
            for (int i = 0; i + 1 < g.nx; ++i) {
                CellCorners q = g.corners(i, j, k);
                float vmin, vmax;
                q.range(vmin, vmax);
                if (vmax > static_cast<float>(limit)) continue;
                for (int t = 0; t < 24; ++t) {
                    float fx = t < 4 ? edge[t] : u(rng), fy = t < 4 ? edge[(t + 1) % 4] : u(rng);
                    float fz = t < 4 ? edge[(t + 2) % 4] : u(rng);
                    float v = VoxelGrid<uint8_t>::interpolate(q, fx, fy, fz);
                    if (!tf.clear_at(tf.table_x(v))) {
                        if (fail) expect(false, "a clear cell gives a sample the table does not clear", i, j, k);
                        ++bad;
                        break;
                    }
                    ++checks;
                }
            }
    return bad;
}

// Calls f(cell, on a face, largest corner value) for every cell -1..n-1 of the case's volume.
template <class F>
static void for_each_cell(const Case& cs, const VoxelGrid<uint8_t>& grid, F f) {
    for (int k = -1; k < cs.nz; ++k)
        for (int j = -1; j < cs.ny; ++j)
            for (int i = -1; i < cs.nx; ++i) {
                TrilinearCell c = cell_at(i, j, k, 0.0f, 0.0f, 0.0f);
                float vmin, vmax;
                grid.corners(i, j, k).range(vmin, vmax);
                f(c, i < 0 || j < 0 || k < 0 || i > cs.nx - 2 || j > cs.ny - 2 || k > cs.nz - 2, vmax);
            }
}

int main() {
    std::mt19937 rng(20261220);
    const Case cases[] = {{1, 1, 1, 4}, {2, 2, 2, 4}, {3, 2, 5, 4}, {17, 9, 33, 8}, {31, 32, 33, 8}, {33, 17, 15, 4}};
    long wrong_limit_violations = 0;
    for (const Case& cs : cases) {
        for (int trial = 0; trial < 6; ++trial) {
            // Volume: smooth blobs over a low background, with a few single bright voxels.
            std::vector<uint8_t> vox(static_cast<size_t>(cs.nx) * cs.ny * cs.nz);
            std::uniform_int_distribution<int> low(0, 80), any(0, 255), coin(0, 9);
            for (auto& v : vox) v = static_cast<uint8_t>(coin(rng) == 0 ? any(rng) : low(rng));
            VoxelGrid<uint8_t> grid{vox.data(), cs.nx, cs.ny, cs.nz};
            // Table: n entries over a domain, alpha 0 below a random first entry j.
            int n = trial % 2 ? 256 : 17;
            float lo = trial % 3 == 0 ? 0.0f : 30.0f, hi = trial % 3 == 2 ? 200.0f : 255.0f;
            std::uniform_int_distribution<int> first(1, n - 1);
            int j = first(rng);
            std::vector<Rgba> table(n);
            std::vector<int32_t> prefix(n + 1, 0);
            for (int e = 0; e < n; ++e) {
                table[e] = {0.5f, 0.5f, 0.5f, e >= j ? 0.25f : 0.0f};
                prefix[e + 1] = prefix[e] + (table[e].a > 0.0f ? 1 : 0);
            }
            TFTable tf{table.data(), prefix.data(), n, lo, static_cast<float>((n - 1) / (double(hi) - lo))};
            tf.set_clear_through();
            int limit = uint8_clear_limit(tf);
            expect(limit < 255 ? !values_clear(tf, 0.0f, static_cast<float>(limit + 1)) : true, "limit is largest",
                   limit, j, n);
            // Brick occupancy: random bits, or all kept.
            BrickGrid bg = BrickGrid::make(cs.nx, cs.ny, cs.nz, cs.B);
            std::vector<uint32_t> words(static_cast<size_t>(occupancy_words(bg.count())), 0u);
            for (int64_t b = 0; b < bg.count(); ++b) {
                if (trial % 3 == 1 || coin(rng) < 6) words[b >> 5] |= 1u << (b & 31);
            }
            BrickOccupancy occ{words.data(), bg.bnx, bg.bny, bg.bnz, log2_pow2(cs.B)};
            // 1. The fill against brute force.
            int row_words = cell_map_row_words(cs.nx);
            std::vector<uint32_t> map(static_cast<size_t>(cell_map_words(cs.nx, cs.ny, cs.nz)), 0u);
            if (limit >= 0) {
                CellOccupancyOfBricks fill{grid, occ, limit, row_words, map.data()};
                for (int64_t row = 0; row < static_cast<int64_t>(bg.bny) * bg.bnz; ++row) fill(row);
            }
            CellMap cells{map.data(), cs.nx, cs.ny, cs.nz, row_words};
            for_each_cell(cs, grid, [&](const TrilinearCell& c, bool face, float vmax) {
                bool open = limit >= 0 && occ.keeps(c) && (face || vmax > static_cast<float>(limit));
                bool filled = limit >= 0 && occ.keeps(c);
                expect(cells.clear(c) == (filled ? !open : true) || limit < 0, "map bit", c.i, c.j, c.k);
            });
            // 1b. Under pre-integration the left-out bricks' cells are opened first: then a cell is
            // clear exactly where its brick is kept, it is interior and its largest corner is at most the limit.
            std::vector<uint32_t> seg_map(static_cast<size_t>(cell_map_words(cs.nx, cs.ny, cs.nz)), 0u);
            if (limit >= 0) {
                OpenCellsOfEmptyBricks open_left{occ, cs.nx, cs.ny, cs.nz, row_words, seg_map.data()};
                CellOccupancyOfBricks fill{grid, occ, limit, row_words, seg_map.data()};
                for (int64_t row = 0; row < static_cast<int64_t>(bg.bny) * bg.bnz; ++row) open_left(row);
                for (int64_t row = 0; row < static_cast<int64_t>(bg.bny) * bg.bnz; ++row) fill(row);
                CellMap seg_cells{seg_map.data(), cs.nx, cs.ny, cs.nz, row_words};
                for_each_cell(cs, grid, [&](const TrilinearCell& c, bool face, float vmax) {
                    bool clear = occ.keeps(c) && !face && vmax <= static_cast<float>(limit);
                    expect(seg_cells.clear(c) == clear, "opened map bit", c.i, c.j, c.k);
                });
            }
            // 2. Exactness of the limit; 3. a limit two values too high is caught.
            if (limit >= 0) violations(grid, tf, limit, rng, true);
            if (limit + 2 <= 255) wrong_limit_violations += violations(grid, tf, limit + 2, rng, false);
        }
    }
    // Interpolating between corners at the limit and just above must expose the wrong limit.
    if (wrong_limit_violations == 0) {
        std::printf("failed: the check found no violation of a limit two values too high\n");
        return 1;
    }
    std::printf("ok %ld %ld\n", checks, wrong_limit_violations);
    return 0;
}
