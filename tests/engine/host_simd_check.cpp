// host_simd_check.cpp — compares the CPU backend's SSE2 per-sample arithmetic (host_simd.h) with
// the shared scalar code CUDA runs, bit for bit, on random and edge-case inputs: floors, trilinear
// cells, interpolation of uint8/uint16/float volumes (interior and overhanging cells), transfer
// function blends and compensated compositing. Built and run by test_host_simd.py; prints
// "no-simd" where BVH_HOST_SIMD is 0, else "ok <checks>", or the first mismatch and exits 1.
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <random>
#include <vector>

#include "bvh/render/marcher.h"
#include "bvh/render/traversal.h"

using namespace bvh;

#if BVH_HOST_SIMD
static long checks = 0;

// Fails with a message unless a and b have the same bits.
static void same(float a, float b, const char* what) {
    ++checks;
    if (std::memcmp(&a, &b, sizeof a) != 0) {
        std::printf("mismatch in %s: %.9g vs %.9g\n", what, a, b);
        std::exit(1);
    }
}

static void same_int(int a, int b, const char* what) {
    ++checks;
    if (a != b) {
        std::printf("mismatch in %s: %d vs %d\n", what, a, b);
        std::exit(1);
    }
}

static float lane(__m128 v, int i) {
    float f[4];
    _mm_storeu_ps(f, v);
    return f[i];
}

// Interpolation of random cells (some overhanging every face) of a small random volume of T.
template <class T>
static void check_interpolation(std::mt19937& rng, int nx, int ny, int nz, double vmax) {
    std::vector<T> data(static_cast<size_t>(nx) * ny * nz);
    std::uniform_real_distribution<double> value(0.0, vmax);
    for (auto& v : data) v = static_cast<T>(value(rng));
    VoxelGrid<T> g{data.data(), nx, ny, nz};
    std::uniform_int_distribution<int> ci(-2, nx), cj(-2, ny), ck(-2, nz);
    std::uniform_real_distribution<float> w(0.0f, 1.0f);
    for (int n = 0; n < 20000; ++n) {
        int i = ci(rng), j = cj(rng), k = ck(rng);
        float fx = n % 7 == 0 ? 0.0f : w(rng), fy = n % 11 == 0 ? 0.0f : w(rng), fz = w(rng);
        TrilinearCell c = cell_at(i, j, k, fx, fy, fz);
        same(g.interpolate_host_simd(c), g.interpolate_shared(c), "interpolate");
    }
}
// Wide-node slot hits, the SSE form against the shared one: random child boxes (brick
// coordinates, some empty or beyond the volume, boxes whose faces hold the entry point) on a
// 64^3-voxel volume of 8^3 bricks, rays with and without zero direction components, counts 1..W.
template <int W>
static void check_wide_hits(std::mt19937& rng) {
    std::uniform_int_distribution<int> brick(0, 8), span(1, 8), count(1, W);
    std::uniform_real_distribution<float> pos(0.0f, 64.0f), dir(-1.0f, 1.0f), u(0.0f, 1.0f);
    long hits = 0;
    for (int n = 0; n < 100000; ++n) {
        WideNode<W> nd{};
        for (int a = 0; a < 3; ++a)
            for (int s = 0; s < W; ++s) {
                nd.lo[a][s] = static_cast<uint16_t>(brick(rng));
                nd.hi[a][s] = static_cast<uint16_t>(nd.lo[a][s] + (n % 9 == s ? 0 : span(rng)));
            }
        RaySegment r{};
        float d[3] = {dir(rng), dir(rng), dir(rng)};
        if (n % 5 == 0) d[n % 3] = 0.0f;
        if (n % 25 == 0) d[(n + 1) % 3] = 0.0f;
        float e[3] = {pos(rng), pos(rng), pos(rng)};
        if (n % 7 == 0) e[n % 3] = 8.0f * static_cast<float>(brick(rng));  // on a brick face
        r.e = {e[0], e[1], e[2]};
        r.d = {d[0], d[1], d[2]};
        r.inv = {d[0] != 0.0f ? 1.0f / d[0] : 0.0f, d[1] != 0.0f ? 1.0f / d[1] : 0.0f,
                 d[2] != 0.0f ? 1.0f / d[2] : 0.0f};
        r.ext = {64.0f, 64.0f, 64.0f};
        r.L = 110.0f * u(rng);
        r.zero_axes = (d[0] == 0.0f ? 1 : 0) | (d[1] == 0.0f ? 2 : 0) | (d[2] == 0.0f ? 4 : 0);
        int c = count(rng);
        uint32_t a = wide_slot_hits_simd(nd, c, 8, r), b = wide_slot_hits_shared(nd, c, 8, r);
        same_int(static_cast<int>(a), static_cast<int>(b), W == 8 ? "wide8 slot hits" : "wide4 slot hits");
        hits += b != 0;
    }
    same_int(hits > 10000 ? 1 : 0, 1, "wide slot hits: the rays hit some boxes");
}
#endif

// Floor input n of type F: values in (-wide, wide) or (-3, 3), some integers, neighbours of
// integers and -0.
template <class F>
static F floor_input(std::mt19937& rng, int n, F wide) {
    std::uniform_real_distribution<F> far(-wide, wide), near(F(-3), F(3));
    F x = n % 3 == 0 ? far(rng) : near(rng);
    if (n % 5 == 0) x = std::nearbyint(x);
    if (n % 13 == 0) x = std::nextafter(std::nearbyint(x), (n % 2 ? 1 : -1) * std::numeric_limits<F>::max());
    if (n % 17 == 0) x = F(-0.0);
    return x;
}

int main() {
#if !BVH_HOST_SIMD
    std::printf("no-simd\n");
    return 0;
#else
    std::mt19937 rng(12345);
    // floor_to_int and the lane floors against floorf, near integers, negatives and large values.
    for (int n = 0; n < 200000; ++n) {
        float x = floor_input(rng, n, 70000.0f);
        same_int(floor_to_int(x), static_cast<int>(std::floor(x)), "floor_to_int");
        __m128i fl;
        __m128 frac;
        simd::floor_parts(_mm_set1_ps(x), fl, frac);
        same_int(_mm_cvtsi128_si32(fl), static_cast<int>(std::floor(x)), "floor_parts");
        if (x == 0.0f && std::signbit(x)) continue;  // floorf(-0) is -0; cells never floor -0 (platform.h)
        same(static_cast<float>(floor_to_int(x)), std::floor(x), "floor_to_int as float");
        same(lane(frac, 0), x - std::floor(x), "floor_parts fraction");
    }
    // floor_to_int of doubles (the anchors' floors) against floor, near integers and negatives.
    for (int n = 0; n < 200000; ++n) {
        double x = floor_input(rng, n, 3.0e6);
        same_int(floor_to_int(x), static_cast<int>(std::floor(x)), "floor_to_int (double)");
    }
    // Trilinear cells from an anchor cell and an offset, the SSE form against VoxelGrid::cell.
    std::uniform_int_distribution<int> basev(-3, 300);
    std::uniform_real_distribution<float> rel(-2.5f, 20.0f);
    for (int n = 0; n < 100000; ++n) {
        int base[3] = {basev(rng), basev(rng), basev(rng)};
        V3f r{rel(rng), rel(rng), n % 9 == 0 ? 0.5f : rel(rng)};
        TrilinearCell a =
            VoxelGrid<uint8_t>::cell(_mm_setr_epi32(base[0], base[1], base[2], 0), _mm_setr_ps(r.x, r.y, r.z, 0.0f));
        VoxelGrid<uint8_t> g{nullptr, 1, 1, 1};
        TrilinearCell b = g.cell(base, r);
        same_int(a.i, b.i, "cell i"), same_int(a.j, b.j, "cell j"), same_int(a.k, b.k, "cell k");
        same(a.fx, b.fx, "cell fx"), same(a.fy, b.fy, "cell fy"), same(a.fz, b.fz, "cell fz");
        same(lane(a.w, 0), b.fx, "cell w.x"), same(lane(a.w, 1), b.fy, "cell w.y"),
            same(lane(a.w, 2), b.fz, "cell w.z");
        int32_t q[4];
        _mm_storeu_si128(reinterpret_cast<__m128i*>(q), a.ijk);
        same_int(q[0], b.i, "cell ijk.x"), same_int(q[1], b.j, "cell ijk.y"), same_int(q[2], b.k, "cell ijk.z");
        _mm_storeu_si128(reinterpret_cast<__m128i*>(q), b.ijk);
        same_int(q[0], b.i, "cell_at ijk.x"), same_int(q[1], b.j, "cell_at ijk.y"),
            same_int(q[2], b.k, "cell_at ijk.z");
    }
    // Interpolation: uint8 (the SSE loads of interior cells), uint16 and float volumes; sizes 1, 2, odd.
    const int dims[][3] = {{1, 1, 1}, {2, 2, 2}, {1, 5, 3}, {9, 7, 5}, {17, 3, 16}};
    for (const auto& d : dims) {
        check_interpolation<uint8_t>(rng, d[0], d[1], d[2], 255.999);
        check_interpolation<uint16_t>(rng, d[0], d[1], d[2], 65535.999);
        check_interpolation<float>(rng, d[0], d[1], d[2], 1.0e3);
    }
    // Transfer-function blends (colour vs lookup) over and beyond the domain, tables of 2 to 256,
    // some with a leading run of zero alphas; a position clear_at calls clear has lookup alpha <= 0.
    long cleared = 0;
    for (int n_entries : {2, 3, 5, 256}) {
        for (int zeros : {0, 1, n_entries / 2, n_entries - 1, n_entries}) {
            std::vector<Rgba> table(n_entries);
            std::uniform_real_distribution<float> u(0.0f, 1.0f);
            for (int e = 0; e < n_entries; ++e) table[e] = {u(rng), u(rng), u(rng), e < zeros ? 0.0f : u(rng) + 1e-6f};
            std::vector<int32_t> prefix(n_entries + 1, 0);
            TFTable tf{table.data(), prefix.data(), n_entries, -10.0f, (n_entries - 1) / 275.0f};
            tf.set_clear_through();
            std::uniform_real_distribution<float> v(-40.0f, 300.0f);
            for (int n = 0; n < 20000; ++n) {
                float x = v(rng);
                if (n % 5 == 0) x = -10.0f + (std::floor(x) + 10.0f) * 275.0f / (n_entries - 1);  // on an entry
                Rgba a = tf.lookup(x);
                __m128 b = tf.colour(x);
                same(lane(b, 0), a.r, "colour r"), same(lane(b, 1), a.g, "colour g");
                same(lane(b, 2), a.b, "colour b"), same(lane(b, 3), a.a, "colour a");
                if (tf.clear_at(tf.table_x(x))) {
                    ++cleared;
                    same_int(a.a > 0.0f ? 1 : 0, 0, "clear_at: alpha <= 0");
                }
            }
        }
    }
    same_int(cleared > 10000 ? 1 : 0, 1, "clear_at covers the zero runs");
    // Compositing runs of random samples (tiny to opaque alphas) with both colour-sum forms.
    std::uniform_real_distribution<float> u(0.0f, 1.0f);
    for (int ray = 0; ray < 2000; ++ray) {
        MarchState s1 = march_start(), s2 = march_start();
        ColourSumsShared shared(s1);
        ColourSumsSimd lanes(s2);
        int samples = 1 + ray % 400;
        for (int n = 0; n < samples; ++n) {
            float scale = ray % 3 == 0 ? 1e-6f : (ray % 3 == 1 ? 0.01f : 0.3f);
            Rgba c{u(rng), u(rng), u(rng), n % 4 == 0 ? 0.0f : u(rng) * scale};
            composite(s1.T, s1.cT, shared, c);
            composite(s2.T, s2.cT, lanes, _mm_setr_ps(c.r, c.g, c.b, c.a));
        }
        shared.store(s1);
        lanes.store(s2);
        same(s1.T, s2.T, "composite T"), same(s1.cT, s2.cT, "composite cT"), same(s1.r, s2.r, "composite r"),
            same(s1.g, s2.g, "composite g");
        same(s1.b, s2.b, "composite b"), same(s1.cr, s2.cr, "composite cr"), same(s1.cg, s2.cg, "composite cg");
        same(s1.cb, s2.cb, "composite cb");
    }
    // Ray/box intervals: box_interval and node_interval (the SSE form where no direction component
    // is zero) against the shared form, on random rays and boxes, some with faces through the entry point, tiny or huge
    // 1/d and degenerate (empty, flat, inverted) boxes.
    std::uniform_real_distribution<float> pos(-4.0f, 68.0f), dir(-1.0f, 1.0f);
    for (int n = 0; n < 200000; ++n) {
        RaySegment r{};
        r.e = {pos(rng), pos(rng), pos(rng)};
        float d[3] = {dir(rng), dir(rng), dir(rng)};
        if (n % 7 == 0) d[n % 3] = n % 2 ? 1e-19f : -3e-8f;
        if (n % 19 == 0) d[n % 3] = 0.0f;  // the shared form's case: the dispatch must take it
        r.d = {d[0], d[1], d[2]};
        r.zero_axes = (d[0] == 0.0f ? 1 : 0) | (d[1] == 0.0f ? 2 : 0) | (d[2] == 0.0f ? 4 : 0);
        r.inv = {d[0] != 0.0f ? 1.0f / d[0] : 0.0f, d[1] != 0.0f ? 1.0f / d[1] : 0.0f,
                 d[2] != 0.0f ? 1.0f / d[2] : 0.0f};
        r.ext = {64.0f, 64.0f, 64.0f};
        r.L = n % 5 == 0 ? 0.0f : 110.0f * u(rng);
        float lo[3], hi[3];
        for (int a = 0; a < 3; ++a) {
            lo[a] = std::floor(pos(rng));
            hi[a] = lo[a] + std::floor(20.0f * u(rng)) - (n % 11 == 0 ? 3.0f : 0.0f);
            if (n % 13 == 0) lo[a] = r.e[a];
        }
        float a0, a1, b0, b1, c0, c1;
        bool ha = box_interval(r, lo, hi, a0, a1), hb = box_interval_shared(r, lo, hi, b0, b1);
        same_int(ha, hb, "box_interval hit");
        same(a0, b0, "box_interval t0"), same(a1, b1, "box_interval t1");
        Node node{{lo[0], lo[1], lo[2]}, {hi[0], hi[1], hi[2]}, n % 3 == 0 ? -1 : 7, n % 2 ? -1 : 12};
        if (n % 17 == 0) node.left = 0x7fc00001;  // lane 3 of the hi load: a NaN's bits
        bool hc = node_interval(r, node, c0, c1);
        same_int(hc, hb, "node_interval hit");
        same(c0, b0, "node_interval t0"), same(c1, b1, "node_interval t1");
    }
    // Brick runs: run_inside's SSE form against the shared one, empty and full regions, bricks of
    // 4 and 8, positions near and across brick faces, directions with zero components, caps 0 to large.
    std::uniform_int_distribution<int> bcoord(0, 6), bbase(-2, 60), log2b(2, 3);
    std::uniform_real_distribution<float> off(-1.5f, 9.5f), step(0.05f, 3.0f);
    for (int n = 0; n < 200000; ++n) {
        BrickOccupancy occ{nullptr, 8, 8, 8, log2b(rng)};
        int b[3] = {bcoord(rng), bcoord(rng), bcoord(rng)};
        int base[3] = {bbase(rng), bbase(rng), bbase(rng)};
        V3f rel{off(rng), off(rng), off(rng)}, d{dir(rng), dir(rng), dir(rng)};
        if (n % 4 == 0) d.x = 0.0f;
        if (n % 9 == 0) d.z = 0.0f;
        if (n % 37 == 0) d.y = 0.0f;
        float dt = step(rng), lo = n % 2 ? -0.5f : 0.25f, hi = n % 3 ? 0.5f : -0.5f, margin = n % 5 ? 1e-3f : 0.0f;
        int64_t cap = n % 7 == 0 ? 0 : (n % 3 == 0 ? 3 : 100000);
        int64_t a = occ.run_inside(b, lo, hi, margin, _mm_setr_epi32(base[0], base[1], base[2], 0),
                                   _mm_setr_ps(rel.x, rel.y, rel.z, 0.0f), _mm_setr_ps(d.x, d.y, d.z, 0.0f), dt, cap);
        int64_t e = occ.run_inside(b, lo, hi, margin, base, rel, d, dt, cap);
        same_int(static_cast<int>(a), static_cast<int>(e), "run_inside");
    }
    // Brick of a cell: brick_lanes (16-bit clamps) against brick_of, every cell -1 .. n - 1 of
    // volumes whose sizes are and are not multiples of the brick, bricks of 1, 4 and 8.
    const int extents[][4] = {{1, 1, 1, 0},  {8, 9, 7, 3},    {17, 16, 33, 2},
                              {32, 1, 5, 3}, {300, 8, 65, 3}, {5, 5, 5, 0}};
    for (const auto& e : extents) {
        int l = e[3], B = 1 << l;
        BrickOccupancy occ{nullptr, (e[0] + B - 1) / B, (e[1] + B - 1) / B, (e[2] + B - 1) / B, l};
        for (int k = -1; k < e[2]; ++k)
            for (int j = -1; j < e[1]; ++j)
                for (int i = -1; i < e[0]; i += (i > 20 && i < e[0] - 20) ? 7 : 1) {
                    TrilinearCell c = cell_at(i, j, k, 0.0f, 0.0f, 0.0f);
                    int want[3];
                    occ.brick_of(c, want);
                    int32_t got[4];
                    _mm_storeu_si128(reinterpret_cast<__m128i*>(got), occ.brick_lanes(c.ijk));
                    same_int(got[0], want[0], "brick_lanes x"), same_int(got[1], want[1], "brick_lanes y");
                    same_int(got[2], want[2], "brick_lanes z");
                }
    }
    check_wide_hits<4>(rng);
    check_wide_hits<8>(rng);
    std::printf("ok %ld\n", checks);
    return 0;
#endif
}
