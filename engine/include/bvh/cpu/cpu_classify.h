// cpu_classify.h — vote and paper classification on the CPU backend at memory speed: one
// OpenMP task per z-slab of bricks streams its planes once, row by row, through loops the
// compiler vectorises (min/max and compares on whole rows), and sets the slab's own flags.
//
// The per-brick functors in classify.cu define the result; this path decides the same cells
// and voxels through value thresholds derived once per transfer function:
//  - vote: a cell passes when TFTable::any_alpha(cmin, cmax), i.e. some non-zero table entry
//    lies in [first_entry(cmin), last_entry(cmax)]. Both entry functions are monotone in the
//    value (position() is (v - lo) * scale with scale > 0: IEEE rounding keeps order), so for
//    each maximal run [a, b] of non-zero entries, "first_entry(v) <= b" is "v <= upper" and
//    "last_entry(v) >= a" is "v >= lower" for thresholds found by binary search over the
//    ordered values of the voxel type. A cell passes iff for some run cmin <= upper and
//    cmax >= lower (cmin <= cmax, and last_entry(v) >= first_entry(v), so the entry interval
//    is never inverted). Exact for every voxel type.
//  - paper: a voxel votes when TFTable::lookup(v).a > 0. For uint8/uint16 every value is
//    evaluated once and the votes become runs [lower, upper] of values: exact. For float the
//    vote thresholds at cmin = cmax = v screen voxels (a vote implies any_alpha(v, v), the
//    argument byte_runs.h uses) and screened voxels of an unmarked brick are then looked up.
// Volumes whose values the thresholds cannot order (float NaN), transfer functions with a
// non-positive or non-finite scale, and more than kMaxValueRuns runs use the other paths.
// Host-only (the CPU backend), included through core_impl.h.
#pragma once

#include <omp.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <type_traits>
#include <vector>

#include "bvh/core/bricks.h"
#include "bvh/core/transfer_function.h"
#include "bvh/interrupt.h"

namespace bvh {

constexpr int kMaxValueRuns = 8;  // most threshold runs the vectorised tests take

// Value thresholds of one mode and transfer function, as doubles (exact for every voxel type):
// a test passes iff for some m, lower[m] <= (cmax or v) and (cmin or v) <= upper[m].
// count < 0: the thresholds do not apply (use another path); exact: no look-up needed after
// the test (false only for float paper, where the test is a screen).
struct ValueThresholds {
    int count = -1;
    bool exact = true;
    double lower[kMaxValueRuns], upper[kMaxValueRuns];
};

// Ordered enumeration of a voxel type's non-NaN values: key(first()) .. key(last()) ascending.
template <class T>
struct ValueOrder {
    static int64_t first() { return std::numeric_limits<T>::lowest(); }
    static int64_t last() { return std::numeric_limits<T>::max(); }
    static float value(int64_t key) { return static_cast<float>(key); }
};
template <>
struct ValueOrder<float> {
    // Float bits as int32, negatives mirrored, order like the values (-0 just below +0).
    static int32_t key_of(float f) {
        int32_t i;
        std::memcpy(&i, &f, 4);
        return i >= 0 ? i : (i ^ 0x7fffffff);
    }
    static int64_t first() { return key_of(-INFINITY); }
    static int64_t last() { return key_of(INFINITY); }
    static float value(int64_t key) {
        int32_t i = static_cast<int32_t>(key);
        i = i >= 0 ? i : (i ^ 0x7fffffff);
        float f;
        std::memcpy(&f, &i, 4);
        return f;
    }
};

// Last key in [lo, hi] where a predicate true-then-false holds, or lo - 1 if none.
template <class P>
int64_t last_true(int64_t lo, int64_t hi, P pred) {
    if (!pred(lo)) return lo - 1;
    while (lo < hi) {  // pred(lo) holds
        int64_t mid = lo + (hi - lo + 1) / 2;
        if (pred(mid))
            lo = mid;
        else
            hi = mid - 1;
    }
    return lo;
}

// Vote thresholds (and the float paper screen) of a classification table.
template <class T>
ValueThresholds vote_thresholds(const TFTable& tf) {
    ValueThresholds out;
    if (!(tf.scale > 0.0f) || !std::isfinite(tf.scale) || !std::isfinite(tf.lo) || tf.n < 2) return out;
    using O = ValueOrder<T>;
    out.count = 0;
    for (int a = 0; a < tf.n; ++a) {
        if (tf.nonzero[a + 1] == tf.nonzero[a]) continue;
        int b = a;
        while (b + 1 < tf.n && tf.nonzero[b + 2] > tf.nonzero[b + 1]) ++b;
        int64_t up = last_true(O::first(), O::last(), [&](int64_t k) { return tf.first_entry(O::value(k)) <= b; });
        int64_t below = last_true(O::first(), O::last(), [&](int64_t k) { return tf.last_entry(O::value(k)) < a; });
        if (up >= O::first() && below < O::last()) {
            if (out.count == kMaxValueRuns) return ValueThresholds{};
            out.upper[out.count] = O::value(up);
            out.lower[out.count] = O::value(below + 1);
            ++out.count;
        }
        a = b;
    }
    return out;
}

// Paper thresholds: exact runs of voting values for integer types, the vote screen for float.
template <class T>
ValueThresholds paper_thresholds(const TFTable& tf) {
    if constexpr (std::is_same<T, float>::value) {
        ValueThresholds out = vote_thresholds<float>(tf);
        out.exact = false;
        return out;
    } else {
        ValueThresholds out;
        out.count = 0;
        using O = ValueOrder<T>;
        for (int64_t v = O::first(); v <= O::last(); ++v) {
            if (!(tf.lookup(O::value(v)).a > 0.0f)) continue;
            int64_t e = v;
            while (e < O::last() && tf.lookup(O::value(e + 1)).a > 0.0f) ++e;
            if (out.count == kMaxValueRuns) return ValueThresholds{};
            out.lower[out.count] = static_cast<double>(v);
            out.upper[out.count] = static_cast<double>(e);
            ++out.count;
            v = e;
        }
        return out;
    }
}

// Thresholds in the voxel type, K runs (unused ones repeat run 0: the OR is unchanged).
template <class T, int K>
struct TypedRuns {
    T lower[K], upper[K];
    explicit TypedRuns(const ValueThresholds& t) {
        for (int m = 0; m < K; ++m) {
            lower[m] = static_cast<T>(t.lower[m < t.count ? m : 0]);
            upper[m] = static_cast<T>(t.upper[m < t.count ? m : 0]);
        }
    }
    // Vote: cell [cmin, cmax] passes.
    inline uint8_t cell(T cmin, T cmax) const {
        uint8_t p = 0;
        for (int m = 0; m < K; ++m) p |= static_cast<uint8_t>((cmin <= upper[m]) & (cmax >= lower[m]));
        return p;
    }
};

// Per-thread rows of one slab pass.
template <class T>
struct SlabRows {
    std::vector<T> zmin[2], zmax[2], ymin, ymax;
    std::vector<uint8_t> pass;  // one row's tests
    std::vector<uint8_t> acc;   // per brick row of the slab: OR of the tests of its rows (stride nx + B)
    // pass and acc rows hold a brick of zeros past nx, so brick tests read whole bricks.
    SlabRows(int nx, int B, int bny)
        : ymin(nx + 1), ymax(nx + 1), pass(nx + B, 0), acc(static_cast<size_t>(bny) * (nx + B), 0) {
        for (int r = 0; r < 2; ++r) {
            zmin[r].resize(nx);
            zmax[r].resize(nx);
        }
    }
};

// Sets out[bx] for every brick whose x range [bx*B, bx*B + B) of pass (zero past nx) holds a
// set byte; cells: also byte bx*B - 1 (the brick's vote cell -1). B is a multiple of 4.
inline void mark_row_bricks(const uint8_t* pass, const BrickGrid& bg, bool cells, uint8_t* out) {
    const int B = bg.B;
    if (B == 8) {  // the default brick: one word per brick
        uint64_t prev = 0;
        for (int bx = 0; bx < bg.bnx; ++bx) {
            uint64_t w;
            std::memcpy(&w, pass + 8 * static_cast<size_t>(bx), 8);
            out[bx] |= static_cast<uint8_t>((w | (cells ? prev >> 56 : 0)) != 0);
            prev = w;
        }
        return;
    }
    for (int bx = 0; bx < bg.bnx; ++bx) {
        const uint8_t* p = pass + static_cast<size_t>(bx) * B;
        uint32_t any = cells && bx > 0 ? p[-1] : 0u;
        for (int q = 0; q < B; q += 4) {
            uint32_t w;
            std::memcpy(&w, p + q, 4);
            any |= w;
        }
        out[bx] |= static_cast<uint8_t>(any != 0);
    }
}

// Row loops (separate functions so that restrict holds and the compiler vectorises them),
// cloned for AVX2 where the compiler can dispatch at load time (GCC/Clang on x86-64 ELF).
#if defined(__x86_64__) && defined(__ELF__) && (defined(__GNUC__) || defined(__clang__))
#define BVH_ROW_LOOP __attribute__((target_clones("avx2", "default"))) inline
#else
#define BVH_ROW_LOOP inline
#endif
// z-pair of two voxel rows: per-column min/max.
template <class T>
BVH_ROW_LOOP void z_pair_row(const T* __restrict__ a, const T* __restrict__ b, T* __restrict__ lo, T* __restrict__ hi,
                             int n) {
    for (int i = 0; i < n; ++i) {
        lo[i] = min_of(a[i], b[i]);
        hi[i] = max_of(a[i], b[i]);
    }
}

// Next row's z-pair (into lo, hi) and its y-pair with the current one (into ylo, yhi).
template <class T>
BVH_ROW_LOOP void y_pair_row(const T* __restrict__ a, const T* __restrict__ b, const T* __restrict__ clo,
                             const T* __restrict__ chi, T* __restrict__ lo, T* __restrict__ hi, T* __restrict__ ylo,
                             T* __restrict__ yhi, int n) {
    for (int i = 0; i < n; ++i) {
        T l = min_of(a[i], b[i]), h = max_of(a[i], b[i]);
        lo[i] = l;
        hi[i] = h;
        ylo[i] = min_of(clo[i], l);
        yhi[i] = max_of(chi[i], h);
    }
}

// Vote tests of a row of cells (x-pair of the y-pairs; ylo/yhi hold n + 1 entries); any set?
template <class T, int K>
BVH_ROW_LOOP uint8_t cell_row(const T* __restrict__ ylo, const T* __restrict__ yhi, const TypedRuns<T, K>& runs,
                              uint8_t* __restrict__ pass, int n) {
    uint8_t any = 0;
    for (int i = 0; i < n; ++i) {
        uint8_t p = runs.cell(min_of(ylo[i], ylo[i + 1]), max_of(yhi[i], yhi[i + 1]));
        pass[i] = p;
        any |= p;
    }
    return any;
}

// Vote tests of a row of cells OR-ed into a brick row's accumulator.
template <class T, int K>
BVH_ROW_LOOP void cell_row_or(const T* __restrict__ ylo, const T* __restrict__ yhi, const TypedRuns<T, K>& runs,
                              uint8_t* __restrict__ acc, int n) {
    for (int i = 0; i < n; ++i) acc[i] |= runs.cell(min_of(ylo[i], ylo[i + 1]), max_of(yhi[i], yhi[i + 1]));
}

// Paper tests of a row of voxels OR-ed into a brick row's accumulator.
template <class T, int K>
BVH_ROW_LOOP void value_row_or(const T* __restrict__ row, const TypedRuns<T, K>& runs, uint8_t* __restrict__ acc,
                               int n) {
    for (int i = 0; i < n; ++i) acc[i] |= runs.cell(row[i], row[i]);
}

// acc |= pass over n bytes.
BVH_ROW_LOOP void or_row(const uint8_t* __restrict__ pass, uint8_t* __restrict__ acc, int n) {
    for (int i = 0; i < n; ++i) acc[i] |= pass[i];
}

// Marks the slab's bricks from its accumulator rows (cells: vote mode) and clears them.
inline void mark_slab_bricks(uint8_t* acc, int nx, const BrickGrid& bg, bool cells, uint8_t* out) {
    const size_t stride = static_cast<size_t>(nx) + bg.B;
    for (int by = 0; by < bg.bny; ++by)
        mark_row_bricks(acc + by * stride, bg, cells, out + static_cast<size_t>(by) * bg.bnx);
    std::memset(acc, 0, stride * bg.bny);
}

// Paper tests of a row of voxels; any set?
template <class T, int K>
BVH_ROW_LOOP uint8_t value_row(const T* __restrict__ row, const TypedRuns<T, K>& runs, uint8_t* __restrict__ pass,
                               int n) {
    uint8_t any = 0;
    for (int i = 0; i < n; ++i) {
        uint8_t p = runs.cell(row[i], row[i]);
        pass[i] = p;
        any |= p;
    }
    return any;
}

// Vote mode over brick slab bz: out holds the slab's bny*bnx flags.
template <class T, int K>
void vote_slab(const T* data, const BrickGrid& bg, int bz, const TypedRuns<T, K>& runs, SlabRows<T>& r, uint8_t* out) {
    const int nx = bg.nx, ny = bg.ny, nz = bg.nz, B = bg.B;
    const size_t plane = static_cast<size_t>(nx) * ny;
    const size_t stride = static_cast<size_t>(nx) + B;
    std::memset(out, 0, static_cast<size_t>(bg.bny) * bg.bnx);
    // Cell plane k blends voxel planes k and k+1 (clamped); cell -1 equals cell 0 and is skipped.
    for (int k = max_of(bz * B - 1, 0); k <= min_of(bz * B + B, nz) - 1; ++k) {
        const T* p0 = data + static_cast<size_t>(k) * plane;
        const T* p1 = data + static_cast<size_t>(min_of(k + 1, nz - 1)) * plane;
        z_pair_row(p0, p1, r.zmin[0].data(), r.zmax[0].data(), nx);
        int cur = 0;
        for (int j = 0; j < ny; ++j) {
            const int j1 = min_of(j + 1, ny - 1);
            T* ylo = r.ymin.data();
            T* yhi = r.ymax.data();
            y_pair_row(p0 + static_cast<size_t>(j1) * nx, p1 + static_cast<size_t>(j1) * nx, r.zmin[cur].data(),
                       r.zmax[cur].data(), r.zmin[cur ^ 1].data(), r.zmax[cur ^ 1].data(), ylo, yhi, nx);
            ylo[nx] = ylo[nx - 1];
            yhi[nx] = yhi[nx - 1];
            cur ^= 1;
            // Cell row j belongs to brick j / B, and to the next one when it is that one's cell -1.
            const int by = j / B;
            uint8_t* acc = r.acc.data() + static_cast<size_t>(by) * stride;
            if ((j + 1) % B == 0 && by + 1 < bg.bny) {
                if (cell_row(ylo, yhi, runs, r.pass.data(), nx)) {
                    or_row(r.pass.data(), acc, nx);
                    or_row(r.pass.data(), acc + stride, nx);
                }
            } else {
                cell_row_or(ylo, yhi, runs, acc, nx);
            }
        }
    }
    mark_slab_bricks(r.acc.data(), nx, bg, true, out);
}

// Paper mode over brick slab bz (see the header comment for the float look-up).
template <class T, int K>
void paper_slab(const T* data, const BrickGrid& bg, int bz, const TypedRuns<T, K>& runs, bool exact, const TFTable& tf,
                SlabRows<T>& r, uint8_t* out) {
    const int nx = bg.nx, ny = bg.ny, nz = bg.nz, B = bg.B;
    const size_t plane = static_cast<size_t>(nx) * ny;
    const size_t stride = static_cast<size_t>(nx) + B;
    std::memset(out, 0, static_cast<size_t>(bg.bny) * bg.bnx);
    for (int k = bz * B; k <= min_of(bz * B + B, nz) - 1; ++k) {
        for (int j = 0; j < ny; ++j) {
            const T* row = data + static_cast<size_t>(k) * plane + static_cast<size_t>(j) * nx;
            if (exact) {
                value_row_or(row, runs, r.acc.data() + static_cast<size_t>(j / B) * stride, nx);
                continue;
            }
            const uint8_t* pass = r.pass.data();
            if (!value_row(row, runs, r.pass.data(), nx)) continue;
            uint8_t* flags = out + static_cast<size_t>(j / B) * bg.bnx;
            for (int bx = 0; bx < bg.bnx; ++bx) {
                if (flags[bx]) continue;
                for (int i = bx * B; i < min_of(bx * B + B, nx); ++i) {
                    if (pass[i] && tf.lookup(static_cast<float>(row[i])).a > 0.0f) {
                        flags[bx] = 1;
                        break;
                    }
                }
            }
        }
    }
    if (exact) mark_slab_bricks(r.acc.data(), nx, bg, false, out);
}

// Classifies every slab into flags (vote: true, paper: false), K runs per test.
template <class T, int K>
void classify_slabs_k(const T* data, const BrickGrid& bg, bool vote, const ValueThresholds& t, const TFTable& tf,
                      uint8_t* flags) {
    const TypedRuns<T, K> runs(t);
    const size_t slab = static_cast<size_t>(bg.bny) * bg.bnx;
    // Bands of slabs between polls for interruption (interrupt.h), each enough for every thread.
    int64_t band = interrupt_band(kClassifyWorkPerVoxel * bg.nx * bg.ny * bg.B);
    band = band > 4 * omp_get_max_threads() ? band : 4 * omp_get_max_threads();
    run_banded(bg.bnz, band, [&](int64_t first, int64_t last) {
#pragma omp parallel
        {
            SlabRows<T> rows(bg.nx, bg.B, bg.bny);
#pragma omp for schedule(dynamic, 1)
            for (int bz = static_cast<int>(first); bz < static_cast<int>(last); ++bz) {
                if (vote)
                    vote_slab<T, K>(data, bg, bz, runs, rows, flags + bz * slab);
                else
                    paper_slab<T, K>(data, bg, bz, runs, t.exact, tf, rows, flags + bz * slab);
            }
        }
    });
}

// Classifies by slabs (t.count >= 0 must hold): no runs clears every flag.
template <class T>
void classify_slabs(const T* data, const BrickGrid& bg, bool vote, const ValueThresholds& t, const TFTable& tf,
                    uint8_t* flags) {
    if (t.count == 0)
        std::memset(flags, 0, static_cast<size_t>(bg.count()));
    else if (t.count == 1)
        classify_slabs_k<T, 1>(data, bg, vote, t, tf, flags);
    else if (t.count == 2)
        classify_slabs_k<T, 2>(data, bg, vote, t, tf, flags);
    else if (t.count <= 4)
        classify_slabs_k<T, 4>(data, bg, vote, t, tf, flags);
    else
        classify_slabs_k<T, 8>(data, bg, vote, t, tf, flags);
}

// True if a float volume holds a NaN (the thresholds cannot order it).
inline bool has_nan(const float* data, int64_t n) {
    int found = 0;
#pragma omp parallel for schedule(static) reduction(| : found)
    for (int64_t i = 0; i < n; ++i) found |= data[i] != data[i];
    return found != 0;
}

}  // namespace bvh
