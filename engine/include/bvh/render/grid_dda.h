// grid_dda.h — empty-space skipping on the brick grid itself (a value-range macrocell grid, as
// in Open VKL), with optional distance-field jumps; CPU and CUDA from this one source.
//
// Cells. One byte per brick: 0 for a non-empty brick, else a radius r >= 1 such that every
// brick within Chebyshev distance r - 1 is empty (r = min(cap, distance to the nearest
// non-empty brick)). cap 1 is the plain macrocell grid; cap > 1 the distance field, computed
// from the classification flags by three separable passes (`ChebyshevPass`, one per axis, one
// thread per brick on CUDA; on the CPU the same passes as `ChebyshevColumnSweep` and
// `ChebyshevRunPass`, which vectorise and give the same bytes).
//
// Traversal (`traverse_grid`): a 3-D DDA in the manner of Amanatides and Woo, made exactly
// conservative. For each axis with a non-zero direction component the slabs of the brick grid
// have widened intervals [tn, tf] (`slab_interval`, the very formula of `box_interval`), and
// a brick is hit by `box_interval` iff its three slab intervals and [0, L] share a point. The
// sweep keeps, per axis, the window of slabs whose interval contains the current time (one
// slab, two near a plane crossing) and moves time from event to event: a slab joins at its
// tn, leaves after its tf (joins first on equal times). When a slab joins, the bricks it
// forms with the other axes' windows are exactly those whose box_interval entry t0 is this
// time, so every hit brick is emitted once, in non-decreasing t0; an axis with a zero
// component holds the one slab of the half-open rule (ray.h). Non-empty emitted bricks are
// marched with `march_box`; since their entries, hence their first samples floor(t0/dt) - 1,
// never decrease, every sample any of them covers is taken once, in increasing k, and the
// image equals naive marching bit for bit (as for a BVH with one brick per leaf).
//
// Jumps. After a join, if every brick of the current windows has radius >= 2, let R be the
// least radius minus 1: the windows widened by R on every side are all empty, so the sweep
// processes every event before the first join of a slab outside that box without emitting
// anything (same state as stepping through, fewer cell reads).
//
// Counters (TraversalCounts): fetches = cell bytes read, tests = sweep steps (events and
// jumps), leaves = bricks marched.
#pragma once

#include "bvh/core/bricks.h"
#include "bvh/render/marcher.h"
#include "bvh/render/traversal.h"

namespace bvh {

// Largest radius a distance field may store.
constexpr int kMaxGridRadius = 255;

// One axis of the sweep: slab u (traversal order) is brick index u (step +1) or n-1-u
// (step -1); a zero direction component holds one slab (step 0). Active window [first, next).
struct SweepAxis {
    int n, step, B, ext;
    int first, next;
    float join, leave;  // tn of slab `next`, tf of slab `first` (kNoEvent when none)
};

constexpr float kNoEvent = 3.0e38f;

// Brick index of slab u.
BVH_HDI int sweep_brick(const SweepAxis& ax, int u) { return ax.step < 0 ? ax.n - 1 - u : u; }

// Widened interval of slab u on axis a.
BVH_HDI void sweep_slab(const RaySegment& r, int a, const SweepAxis& ax, int u, float& tn, float& tf) {
    int i = sweep_brick(ax, u);
    slab_interval(r, a, static_cast<float>(i * ax.B), static_cast<float>(min_of(i * ax.B + ax.B, ax.ext)), tn, tf);
}

// Refreshes the event times of an axis after its window moved.
BVH_HDI void sweep_events(const RaySegment& r, int a, SweepAxis& ax) {
    if (ax.step == 0) return;
    float tn, tf;
    ax.join = kNoEvent;
    if (ax.next < ax.n) {
        sweep_slab(r, a, ax, ax.next, tn, tf);
        ax.join = tn;
    }
    ax.leave = kNoEvent;
    if (ax.first < ax.next) {
        sweep_slab(r, a, ax, ax.first, tn, tf);
        ax.leave = tf;
    }
}

// What sweep_search looks for: slabs joined by time t (tn < t, or tn <= t), or left (tf < t).
enum class SweepTest { joined, joined_inclusive, left };

// The two slab intervals of one axis that sweep_advance used last (slab -1: none); a new one
// replaces the less recently used. Scalars, not arrays, so that CUDA keeps them in registers.
struct SlabMemo {
    int u0 = -1, u1 = -1;
    float tn0, tf0, tn1, tf1;
    bool last1 = false;  // entry 1 used most recently
};

// Whether slab u passes `test` at time t; `ev` gets its event time (tn, or tf for `left`).
BVH_HDI bool sweep_passes(const RaySegment& r, int a, const SweepAxis& ax, int u, float t, SweepTest test, SlabMemo& m,
                          float& ev) {
    bool one = m.u1 == u;
    if (!one && m.u0 != u) {  // miss: replace the less recently used entry
        one = !m.last1;
        float tn, tf;
        sweep_slab(r, a, ax, u, tn, tf);
        if (one) {
            m.u1 = u, m.tn1 = tn, m.tf1 = tf;
        } else {
            m.u0 = u, m.tn0 = tn, m.tf0 = tf;
        }
    }
    m.last1 = one;
    ev = test == SweepTest::left ? (one ? m.tf1 : m.tf0) : (one ? m.tn1 : m.tn0);
    return test == SweepTest::joined_inclusive ? ev <= t : ev < t;
}

// First slab u in [lo, hi) that fails `test` at time t, or hi; `ev` gets its event time
// (kNoEvent for hi). tn and tf never decrease along the traversal order (each is a monotone
// float function of the slab's plane), so the slabs passing a test form a prefix and the search
// may start anywhere: from `guess`, near the answer, it takes a step or two however far the
// window moves, and finds what stepping slab by slab from lo would.
BVH_HDI int sweep_search(const RaySegment& r, int a, const SweepAxis& ax, int lo, int hi, int guess, float t,
                         SweepTest test, SlabMemo& m, float& ev) {
    int u = clamp_to(guess, lo, hi);
    while (u > lo && !sweep_passes(r, a, ax, u - 1, t, test, m, ev)) --u;
    for (; u < hi; ++u)
        if (!sweep_passes(r, a, ax, u, t, test, m, ev)) return u;
    ev = kNoEvent;
    return hi;
}

// Moves an axis's window to time t: every slab with tn < t (or tn <= t with `inclusive`) has
// joined, every slab with tf < t has left, and the event times are refreshed. Windows only
// move forward. The search for `next` starts after the slab u holding the ray's position at t,
// the one for `first` at the new `next`; they share their slab intervals, typically those of
// u + 1, u and u - 1 (three per axis however far the window moved).
BVH_HDI void sweep_advance(const RaySegment& r, int a, SweepAxis& ax, float t, bool inclusive) {
    if (ax.step == 0) return;
    float p = (r.e[a] + t * r.d[a]) / static_cast<float>(ax.B);
    int i = static_cast<int>(clamp_to(floorf(p), -1.0f, static_cast<float>(ax.n)));
    int u = ax.step > 0 ? i : ax.n - 1 - i;
    SlabMemo m;
    ax.next = sweep_search(r, a, ax, ax.next, ax.n, u + 1, t,
                           inclusive ? SweepTest::joined_inclusive : SweepTest::joined, m, ax.join);
    ax.first = sweep_search(r, a, ax, ax.first, ax.next, ax.next, t, SweepTest::left, m, ax.leave);
}

// Sets up the axes of a ray: the window of each is the slabs active at time 0.
BVH_HDI void sweep_start(const RaySegment& r, const BrickGrid& bg, SweepAxis ax[3]) {
    int n[3] = {bg.bnx, bg.bny, bg.bnz};
    int ext[3] = {bg.nx, bg.ny, bg.nz};
    for (int a = 0; a < 3; ++a) {
        float d = r.d[a];
        ax[a] = {n[a], d > 0.0f ? 1 : (d < 0.0f ? -1 : 0), bg.B, ext[a], 0, 0, kNoEvent, kNoEvent};
        // The brick holding the entry point (clamped); one slab before it in traversal order
        // is where the windows may start (every earlier slab lies a whole brick behind e).
        int i = clamp_to(static_cast<int>(floorf(r.e[a] / static_cast<float>(bg.B))), 0, n[a] - 1);
        if (ax[a].step == 0) {
            ax[a].first = i;
            ax[a].next = i + 1;
            continue;
        }
        int u = ax[a].step > 0 ? i : n[a] - 1 - i;
        ax[a].first = ax[a].next = max_of(u - 1, 0);
        sweep_advance(r, a, ax[a], 0.0f, true);
    }
}

// Linear brick id of window coordinates (u per axis).
BVH_HDI int64_t sweep_cell(const SweepAxis ax[3], const BrickGrid& bg, int ux, int uy, int uz) {
    return bg.linear({sweep_brick(ax[0], ux), sweep_brick(ax[1], uy), sweep_brick(ax[2], uz)});
}

// Visits the bricks of the windows with slab `u_fixed` on axis `a_fixed` (or every brick of
// the windows when a_fixed < 0): marches the non-empty ones; returns the least radius seen
// over the whole windows (0 when one is non-empty or the windows hold no brick).
template <class T, class Table>
BVH_HDI int sweep_visit(const uint8_t* cells, const BrickGrid& bg, const SweepAxis ax[3], int a_fixed, int u_fixed,
                        const RaySegment& r, const Sampler<T, Table>& smp, MarchState& st, TraversalCounts& cnt) {
    int least = kMaxGridRadius + 1;
    for (int uz = ax[2].first; uz < ax[2].next; ++uz)
        for (int uy = ax[1].first; uy < ax[1].next; ++uy)
            for (int ux = ax[0].first; ux < ax[0].next; ++ux) {
                int64_t id = sweep_cell(ax, bg, ux, uy, uz);
                ++cnt.fetches;
                int rad = cells[id];
                least = min_of(least, rad);
                int u = a_fixed == 0 ? ux : (a_fixed == 1 ? uy : uz);
                if (rad != 0 || (a_fixed >= 0 && u != u_fixed) || st.done) continue;
                float lo[3], hi[3];
                bg.box(bg.coord(id), lo, hi);
                ++cnt.leaves;
                march_box(r, lo, hi, smp, st);
            }
    return least > kMaxGridRadius ? 0 : least;
}

// After a join: if every brick of the windows has radius >= 2, processes (silently) every
// event before the first join of a slab outside the windows widened by radius - 1. Returns
// false when that time lies past the segment (nothing left to march).
BVH_HDI bool sweep_jump(const RaySegment& r, SweepAxis ax[3], int least, TraversalCounts& cnt) {
    if (least < 2) return true;
    int R = least - 1;
    float t_out = kNoEvent;
    for (int a = 0; a < 3; ++a) {
        int past = ax[a].next + R;  // first slab beyond the widened window
        if (ax[a].step == 0 || past >= ax[a].n) continue;
        float tn, tf;
        sweep_slab(r, a, ax[a], past, tn, tf);
        t_out = min_of(t_out, tn);
    }
    ++cnt.tests;
    if (t_out > r.L) return false;
    for (int a = 0; a < 3; ++a) sweep_advance(r, a, ax[a], t_out, false);
    return true;
}

// Marches one ray through the cell grid (one byte per brick, see above), front to back.
template <class T, class Table>
BVH_HDI void traverse_grid(const uint8_t* cells, const BrickGrid& bg, const RaySegment& r, const Sampler<T, Table>& smp,
                           MarchState& st, TraversalCounts& cnt) {
    if (r.K == 0 || bg.count() == 0) return;
    SweepAxis ax[3];
    sweep_start(r, bg, ax);
    ++cnt.tests;
    int least = sweep_visit(cells, bg, ax, -1, 0, r, smp, st, cnt);
    if (!sweep_jump(r, ax, least, cnt)) return;
    while (!st.done) {
        int aj = 0, al = 0;
        for (int a = 1; a < 3; ++a) {
            if (ax[a].join < ax[aj].join) aj = a;
            if (ax[a].leave < ax[al].leave) al = a;
        }
        ++cnt.tests;
        if (ax[aj].join <= ax[al].leave) {
            if (ax[aj].join > r.L) return;
            int u = ax[aj].next++;
            sweep_events(r, aj, ax[aj]);
            least = sweep_visit(cells, bg, ax, aj, u, r, smp, st, cnt);
            if (!sweep_jump(r, ax, least, cnt)) return;
        } else {
            ++ax[al].first;
            sweep_events(r, al, ax[al]);
        }
    }
}

// cells[i] = 0 for a non-empty brick (flag set), cap otherwise.
struct CellsFromFlags {
    const uint8_t* flags;
    uint8_t* cells;
    uint8_t cap;
    BVH_HD void operator()(int64_t i) const { cells[i] = flags[i] ? uint8_t(0) : cap; }
};

// One axis pass of the capped Chebyshev distance: out[c] = min over |k| < in[c] of
// max(|k|, in[c + k along axis]) (bricks outside the grid do not count). Three passes (x, y,
// z) over CellsFromFlags give min(cap, Chebyshev distance to the nearest non-empty brick).
struct ChebyshevPass {
    BrickGrid bg;
    int axis;
    const uint8_t* in;
    uint8_t* out;
    BVH_HD void operator()(int64_t id) const {
        BrickCoord c = bg.coord(id);
        int x = axis == 0 ? c.x : (axis == 1 ? c.y : c.z);
        int n = axis == 0 ? bg.bnx : (axis == 1 ? bg.bny : bg.bnz);
        int64_t stride = axis == 0 ? 1 : (axis == 1 ? bg.bnx : static_cast<int64_t>(bg.bnx) * bg.bny);
        int best = in[id];
        for (int k = 1; k < best; ++k) {  // max(k, .) >= k: no farther brick can do better
            if (x - k >= 0) best = min_of(best, max_of(k, static_cast<int>(in[id - k * stride])));
            if (x + k < n) best = min_of(best, max_of(k, static_cast<int>(in[id + k * stride])));
        }
        out[id] = static_cast<uint8_t>(best);
    }
};

// Bricks along x per work item of ChebyshevRunPass and ChebyshevColumnSweep.
constexpr int kChebyshevRun = 64;

// Runs of up to kChebyshevRun bricks per x row of the grid.
BVH_HDI int x_runs(const BrickGrid& bg) { return (bg.bnx + kChebyshevRun - 1) / kChebyshevRun; }

// The z pass of ChebyshevPass for the CPU on cells that are 0 or cap (as CellsFromFlags writes
// them): out[c] = min(cap, |dz| to the nearest 0 of c's z column), which is what ChebyshevPass
// gives on such input, from one forward and one backward sweep per column. Columns go run by
// run along x so that the inner loops vectorise; items: x_runs per y.
struct ChebyshevColumnSweep {
    BrickGrid bg;
    uint8_t cap;
    const uint8_t* in;
    uint8_t* out;

    BVH_HDI int64_t items() const { return static_cast<int64_t>(bg.bny) * x_runs(bg); }

    // Distance so far after one more brick of the column: 0 on a zero cell, else one more (capped).
    BVH_HDI uint8_t step(uint8_t d, uint8_t cell) const {
        return cell == 0 ? uint8_t(0) : (d < cap ? static_cast<uint8_t>(d + 1) : cap);
    }

    BVH_HD void operator()(int64_t item) const {
        int x0 = static_cast<int>(item % x_runs(bg)) * kChebyshevRun;
        int w = min_of(kChebyshevRun, bg.bnx - x0);
        int64_t plane = static_cast<int64_t>(bg.bnx) * bg.bny;
        int64_t base = (item / x_runs(bg)) * bg.bnx + x0;
        uint8_t d[kChebyshevRun];
        for (int i = 0; i < w; ++i) d[i] = cap;
        for (int z = 0; z < bg.bnz; ++z) {
            int64_t p = base + z * plane;
            for (int i = 0; i < w; ++i) {
                d[i] = step(d[i], in[p + i]);
                out[p + i] = d[i];
            }
        }
        for (int i = 0; i < w; ++i) d[i] = cap;
        for (int z = bg.bnz - 1; z >= 0; --z) {
            int64_t p = base + z * plane;
            for (int i = 0; i < w; ++i) {
                d[i] = step(d[i], in[p + i]);
                out[p + i] = min_of(out[p + i], d[i]);
            }
        }
    }
};

// ChebyshevPass over a run of up to kChebyshevRun bricks along x (one y, one z) per work item,
// for the CPU: the same out[c] brick for brick, with the offset k outermost so that the inner
// loops are plain byte min/max over the run (vectorised, no division per brick). The run
// stops at offset K once K >= out[c] for every brick of the run: as in ChebyshevPass, no
// farther brick can lower any of them. Items: x_runs per x row, rows in linear order.
struct ChebyshevRunPass {
    BrickGrid bg;
    int axis;
    const uint8_t* in;
    uint8_t* out;

    BVH_HDI int64_t items() const { return static_cast<int64_t>(bg.bny) * bg.bnz * x_runs(bg); }

    BVH_HD void operator()(int64_t item) const {
        int64_t row = item / x_runs(bg);
        int x0 = static_cast<int>(item % x_runs(bg)) * kChebyshevRun;
        int w = min_of(kChebyshevRun, bg.bnx - x0);
        int64_t base = row * bg.bnx + x0;
        uint8_t best[kChebyshevRun];
        int K = 0;
        for (int i = 0; i < w; ++i) {
            best[i] = in[base + i];
            K = max_of(K, static_cast<int>(best[i]));
        }
        int pos = axis == 0 ? x0 : (axis == 1 ? static_cast<int>(row % bg.bny) : static_cast<int>(row / bg.bny));
        int n = axis == 0 ? bg.bnx : (axis == 1 ? bg.bny : bg.bnz);
        int64_t stride = axis == 0 ? 1 : (axis == 1 ? bg.bnx : static_cast<int64_t>(bg.bnx) * bg.bny);
        for (int k = 1; k < K; ++k) {
            uint8_t kk = static_cast<uint8_t>(k);
            // Bricks i of the run whose neighbour at -k / +k lies inside the grid: i in [lo, w) / [0, hi).
            int lo = axis == 0 ? min_of(max_of(k - x0, 0), w) : (pos - k >= 0 ? 0 : w);
            int hi = axis == 0 ? max_of(min_of(n - x0 - k, w), 0) : (pos + k < n ? w : 0);
            int64_t below = base - k * stride, above = base + k * stride;
            for (int i = lo; i < w; ++i) best[i] = min_of(best[i], max_of(kk, in[below + i]));
            for (int i = 0; i < hi; ++i) best[i] = min_of(best[i], max_of(kk, in[above + i]));
            uint8_t m = 0;
            for (int i = 0; i < w; ++i) m = max_of(m, best[i]);
            K = m;
        }
        for (int i = 0; i < w; ++i) out[base + i] = best[i];
    }
};

}  // namespace bvh
