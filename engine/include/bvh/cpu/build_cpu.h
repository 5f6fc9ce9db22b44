// build_cpu.h — the CPU backend's build primitives, where Thrust's OpenMP backend (generic
// algorithms, one fork/join per call) or the GPU-shaped functors cost more than the work:
//  - an LSD radix sort of (key, value) pairs over the used key bits only (what CUB does on CUDA),
//    and for the unique Morton codes of a dense brick set a rank sort in a bitmap of the key
//    space; both compute the codes in their first pass (no Morton pass of its own);
//  - the compaction of non-empty brick flags into ids;
//  - the Karras hierarchy in O(n), chunked over the threads: the binary radix tree over sorted
//    unique keys is the Cartesian tree of delta(i) = common_prefix(i, i+1) (the split of a
//    node's range is the unique minimum of delta over it), so each split's parent is one of
//    its nearest smaller neighbours, found with a stack pass per chunk and one short pass over
//    the chunks' open ends; node indices follow Karras's layout (a left internal child of split
//    g is node g, a right one node g+1, the root node 0), so nodes and parents equal
//    KarrasSplit's bit for bit, for any chunk count;
//  - the bottom-up refit fused into that split pass: a node's leaf children, box and world box
//    are written when the stack pass pops it, its children being complete by then, and the few
//    nodes that cross a chunk edge after the chunks, children first (no atomics, no second pass).
// The parallel ones run in one OpenMP region, on one thread below parallel_min_items(); their
// small per-thread tables are grown once and reused (no allocation per build). Host-only,
// included from build.cu and ceilings.cu.
#pragma once

#include <omp.h>

#include <algorithm>
#include <atomic>
#include <cstdint>
#include <cstring>
#include <utility>
#include <vector>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "bvh/build/karras.h"
#include "bvh/build/morton.h"
#include "bvh/build/refit.h"
#include "bvh/core/bricks.h"
#include "bvh/core/platform.h"
#include "bvh/core/records.h"

namespace bvh {

constexpr int kRadixMaxBits = 11;             // digit width: 2048 buckets per thread fit in L1
constexpr int64_t kParallelMinItems = 16384;  // default: below this one thread is faster than a fork/join

// Items from which the primitives below run in parallel (kParallelMinItems unless a test lowers it).
inline std::atomic<int64_t>& parallel_min_items_setting() {
    static std::atomic<int64_t> items{kParallelMinItems};
    return items;
}
inline int64_t parallel_min_items() { return parallel_min_items_setting().load(std::memory_order_relaxed); }

// Grow-only per-calling-thread table of int64 counters (at least n entries).
inline int64_t* reuse_counters(size_t n) {
    static thread_local std::vector<int64_t> table;
    if (table.size() < n) table.resize(n);
    return table.data();
}

// Writes nothing: radix_sort_pairs_cpu's fill when the pairs are in place already.
struct NoFill {
    void operator()(int64_t) const {}
};

// Stable LSD radix sort of n (key, value) pairs by key bits [0, end_bit), ping-ponging with
// the alternate buffers; returns where the sorted pairs are (the inputs or the alternates).
// fill(i) first writes pair i (keys[i], values[i]), inside the sort's first pass over its chunk
// (so a Morton pass costs no loop of its own). Each thread derives its own bucket offsets from
// all threads' counts, so a pass costs two barriers (counted, scattered) and no serial section.
template <class Key, class Fill = NoFill>
std::pair<Key*, int32_t*> radix_sort_pairs_cpu(Key* keys, int32_t* values, Key* keys_alt, int32_t* values_alt,
                                               int64_t n, int end_bit, const Fill& fill = Fill{}) {
    if (n <= 1 || end_bit <= 0) {
        for (int64_t i = 0; i < n; ++i) fill(i);
        return {keys, values};
    }
    const int passes = (end_bit + kRadixMaxBits - 1) / kRadixMaxBits;
    const int bits = (end_bit + passes - 1) / passes;
    const int64_t buckets = int64_t{1} << bits;
    const int max_threads = n >= parallel_min_items() ? omp_get_max_threads() : 1;
    int64_t* table = reuse_counters(static_cast<size_t>(buckets) * 2 * max_threads);  // counts, then offsets
#pragma omp parallel num_threads(max_threads)
    {
        const int t = omp_get_thread_num(), threads = omp_get_num_threads();
        const int64_t lo = n * t / threads, hi = n * (t + 1) / threads;
        int64_t* h = table + buckets * t;
        int64_t* offset = table + buckets * (threads + t);
        Key* src_k = keys;
        int32_t* src_v = values;
        Key* dst_k = keys_alt;
        int32_t* dst_v = values_alt;
        const Key mask = static_cast<Key>(buckets - 1);
        for (int pass = 0; pass < passes; ++pass) {
            const int shift = pass * bits;
            std::memset(h, 0, sizeof(int64_t) * buckets);
            if (pass == 0)
                for (int64_t i = lo; i < hi; ++i) {
                    fill(i);
                    ++h[(src_k[i] >> shift) & mask];
                }
            else
                for (int64_t i = lo; i < hi; ++i) ++h[(src_k[i] >> shift) & mask];
#pragma omp barrier
            // Bucket b of thread t starts after all smaller buckets and after bucket b of threads before t.
            int64_t sum = 0;
            for (int64_t b = 0; b < buckets; ++b) {
                for (int q = 0; q < threads; ++q) {
                    if (q == t) offset[b] = sum;
                    sum += table[buckets * q + b];
                }
            }
            for (int64_t i = lo; i < hi; ++i) {
                int64_t pos = offset[(src_k[i] >> shift) & mask]++;
                dst_k[pos] = src_k[i];
                dst_v[pos] = src_v[i];
            }
            if (pass + 1 < passes) {
#pragma omp barrier
            }
            std::swap(src_k, dst_k);
            std::swap(src_v, dst_v);
        }
    }
    return passes % 2 == 0 ? std::make_pair(keys, values) : std::make_pair(keys_alt, values_alt);
}

// Bits per word of the key bitmaps of rank_sort_unique_cpu.
constexpr int kRankWordBits = 64;

// Whether rank_sort_unique_cpu suits n keys below 2^end_bit: a bitmap of the key space no
// larger than about two words per key (the dense brick sets of a volume), so that its prefix
// counts cost less than a radix pass.
inline bool rank_sort_fits(int64_t n, int end_bit) {
    return end_bit <= 32 && (int64_t{1} << end_bit) / kRankWordBits <= 2 * n + 1024;
}

// Sorts n pairs whose keys below 2^end_bit are unique (Morton codes of distinct bricks) by
// rank in a bitmap of the key space instead of radix passes: fill(i) writes pair i (keys[i],
// values[i]) and sets its key's bit in the thread's bitmap; the bitmaps are merged and
// prefix-counted per word, each chunk of words on its thread; then pair i goes to the rank of
// its key, the set bits below it. Unique keys have one sorted order, so the result equals any
// sort's. Writes the sorted pairs to the alternates and returns them. Three barriers, no
// serial section.
template <class Key, class Fill>
std::pair<Key*, int32_t*> rank_sort_unique_cpu(Key* keys, int32_t* values, Key* keys_alt, int32_t* values_alt,
                                               int64_t n, int end_bit, const Fill& fill) {
    const int64_t words = ((int64_t{1} << end_bit) + kRankWordBits - 1) / kRankWordBits;
    const int max_threads = n >= parallel_min_items() ? omp_get_max_threads() : 1;
    // Per thread: its bitmap; then the merged bitmap, the rank of each word's first bit, per-thread sums.
    auto* table = reinterpret_cast<uint64_t*>(reuse_counters(static_cast<size_t>(words) * (max_threads + 2) + 64));
    uint64_t* merged = table + words * max_threads;
    auto* rank = reinterpret_cast<int64_t*>(merged + words);
    auto* sums = rank + words;
#pragma omp parallel num_threads(max_threads)
    {
        const int t = omp_get_thread_num(), threads = omp_get_num_threads();
        const int64_t lo = n * t / threads, hi = n * (t + 1) / threads;
        uint64_t* mine = table + words * t;
        std::memset(mine, 0, sizeof(uint64_t) * words);
        for (int64_t i = lo; i < hi; ++i) {
            fill(i);
            const uint64_t k = static_cast<uint64_t>(keys[i]);
            mine[k / kRankWordBits] |= uint64_t{1} << (k % kRankWordBits);
        }
#pragma omp barrier
        const int64_t wlo = words * t / threads, whi = words * (t + 1) / threads;
        int64_t count = 0;
        for (int64_t w = wlo; w < whi; ++w) {
            uint64_t bits = 0;
            for (int q = 0; q < threads; ++q) bits |= table[words * q + w];
            merged[w] = bits;
            rank[w] = count;
            count += __builtin_popcountll(bits);
        }
        sums[t] = count;
#pragma omp barrier
        int64_t base = 0;
        for (int q = 0; q < t; ++q) base += sums[q];
        for (int64_t w = wlo; w < whi; ++w) rank[w] += base;
#pragma omp barrier
        for (int64_t i = lo; i < hi; ++i) {
            const uint64_t k = static_cast<uint64_t>(keys[i]);
            const uint64_t below = merged[k / kRankWordBits] & ((uint64_t{1} << (k % kRankWordBits)) - 1);
            const int64_t pos = rank[k / kRankWordBits] + __builtin_popcountll(below);
            keys_alt[pos] = keys[i];
            values_alt[pos] = values[i];
        }
    }
    return {keys_alt, values_alt};
}

// Bit b set where byte b of w is non-zero.
inline unsigned nonzero_byte_mask(uint64_t w) {
    constexpr uint64_t low7 = 0x7F7F7F7F7F7F7F7Full;
    const uint64_t high = ((((w & low7) + low7) | w) & ~low7) >> 7;      // bit 8b: byte b non-zero
    return static_cast<unsigned>((high * 0x0102040810204080ull) >> 56);  // gathers bit 8b at bit b, no carries
}

// Per 8-bit mask: the positions of its set bits, ascending (the rest 0), and how many there are.
struct ByteMaskTable {
    int32_t positions[256][8];  // int32, so the 8 writes of a word vectorise
    uint8_t count[256];
    constexpr ByteMaskTable() : positions{}, count{} {
        for (int mask = 0; mask < 256; ++mask) {
            int c = 0;
            for (int b = 0; b < 8; ++b)
                if (mask >> b & 1) positions[mask][c++] = b;
            count[mask] = static_cast<uint8_t>(c);
        }
    }
};
inline constexpr ByteMaskTable kByteMasks{};

// nonzero_byte_mask of the 8 flags at p.
inline unsigned flag_word_mask(const uint8_t* p) {
    uint64_t w;
    std::memcpy(&w, p, 8);
    return nonzero_byte_mask(w);
}

// The non-zero bytes among flags[lo, hi), hi - lo a multiple of 8: 16 at a time with SSE2 (each
// byte clamped to 0/1 and summed by psadbw), else and for a last word of 8 by the mask table.
inline int64_t count_nonzero_flags(const uint8_t* flags, int64_t lo, int64_t hi) {
    int64_t i = lo, total = 0;
#if defined(__SSE2__)
    const __m128i zero = _mm_setzero_si128(), one = _mm_set1_epi8(1);
    __m128i sums = zero;
    for (; i + 16 <= hi; i += 16) {
        const __m128i v = _mm_loadu_si128(reinterpret_cast<const __m128i*>(flags + i));
        sums = _mm_add_epi64(sums, _mm_sad_epu8(_mm_min_epu8(v, one), zero));
    }
    total = _mm_cvtsi128_si64(sums) + _mm_cvtsi128_si64(_mm_unpackhi_epi64(sums, sums));
#endif
    for (; i < hi; i += 8) total += kByteMasks.count[flag_word_mask(flags + i)];
    return total;
}

// Writes the indices i + b of the set bits b of the 8-bit mask to dst (all 8 table slots are
// written, vectorised; at least 8 must remain); returns dst advanced past them.
inline int32_t* write_mask_positions(int32_t* dst, int64_t i, unsigned mask) {
    const int32_t* pos = kByteMasks.positions[mask];
    for (int q = 0; q < 8; ++q) dst[q] = static_cast<int32_t>(i) + pos[q];
    return dst + kByteMasks.count[mask];
}

// Writes the indices of the non-zero bytes of flags[0, count) ascending to out(total), which
// receives their number and returns where they go (called between the two parallel loops, on
// the calling thread: out may allocate, Thrust's fill then opens no nested team); returns the
// number. One chunk of words per thread: a counting loop, then a writing loop, branch-free per
// word of 8 flags (16 with SSE2, their masks from one compare): its mask selects 8 table
// positions, all 8 are written (vectorised) and the output advances by the mask's count, while
// at least 8 (16) of the chunk's slots remain (so no write passes them); the rest byte by byte.
template <class Out>
int64_t compact_flags_cpu(const uint8_t* flags, int64_t count, const Out& out) {
    const int chunks = count >= parallel_min_items() ? omp_get_max_threads() : 1;
    int64_t* offsets = reuse_counters(static_cast<size_t>(chunks) + 1);
    // Chunk bounds on multiples of 8, so the word scan below never straddles a chunk.
    const int64_t words = (count + 7) / 8;
    auto lo_of = [&](int c) { return std::min(count, 8 * (words * c / chunks)); };
#pragma omp parallel for schedule(static, 1) num_threads(chunks) if (chunks > 1)
    for (int c = 0; c < chunks; ++c) {
        const int64_t lo = lo_of(c), hi = lo_of(c + 1), full = lo + (hi - lo) / 8 * 8;
        int64_t mine = count_nonzero_flags(flags, lo, full);
        for (int64_t i = full; i < hi; ++i) mine += flags[i] != 0;
        offsets[c + 1] = mine;
    }
    offsets[0] = 0;
    for (int c = 0; c < chunks; ++c) offsets[c + 1] += offsets[c];
    const int64_t total = offsets[chunks];
    int32_t* const dst_all = out(total);
#pragma omp parallel for schedule(static, 1) num_threads(chunks) if (chunks > 1)
    for (int c = 0; c < chunks; ++c) {
        const int64_t lo = lo_of(c), hi = lo_of(c + 1), full = lo + (hi - lo) / 8 * 8;
        int32_t* dst = dst_all + offsets[c];
        int32_t* const end = dst_all + offsets[c + 1];
        int64_t i = lo;
#if defined(__SSE2__)
        const __m128i zero = _mm_setzero_si128();
        for (; i + 16 <= full && end - dst >= 16; i += 16) {
            const __m128i v = _mm_loadu_si128(reinterpret_cast<const __m128i*>(flags + i));
            const unsigned mask = ~static_cast<unsigned>(_mm_movemask_epi8(_mm_cmpeq_epi8(v, zero))) & 0xFFFFu;
            dst = write_mask_positions(dst, i, mask & 0xFFu);
            dst = write_mask_positions(dst, i + 8, mask >> 8);
        }
#endif
        for (; i < full && end - dst >= 8; i += 8) dst = write_mask_positions(dst, i, flag_word_mask(flags + i));
        for (; i < hi; ++i)
            if (flags[i]) *dst++ = static_cast<int32_t>(i);
    }
    return total;
}

// Exact n / d for 0 <= n < 2^31 and 1 <= d < 2^31 with one 64-bit multiply: n * M >> k with
// k = 31 + ceil(log2 d) and M = ceil(2^k / d) < 2^32 + 1 (the error n (M d - 2^k) / (d 2^k) < 2^31 / 2^k
// <= 1/d cannot carry n/d past the next integer). The CPU build's brick coordinates use it in
// place of the 64-bit divisions of BrickGrid::coord.
struct FastDivide {
    uint64_t mul;
    int shift;
    explicit FastDivide(uint32_t d) {
        int l = 0;
        while ((uint64_t{1} << l) < d) ++l;
        shift = 31 + l;
        mul = ((uint64_t{1} << shift) + d - 1) / d;
    }
    uint32_t operator()(uint32_t n) const { return static_cast<uint32_t>((n * mul) >> shift); }
};

// spread_bits_10 of every 10-bit value (bit b to bit 3b), 4 KB.
struct Spread10Table {
    uint32_t bits[1024];
    constexpr Spread10Table() : bits{} {
        for (uint32_t v = 0; v < 1024; ++v)
            for (int b = 0; b < 10; ++b) bits[v] |= (v >> b & 1u) << (3 * b);
    }
};
inline constexpr Spread10Table kSpread10{};

// A BrickGrid whose coord() takes brick ids below 2^31 (the compacted int32 ids) without division;
// the CPU build's Morton and leaf functors run on it.
struct BrickGridCpu : BrickGrid {
    FastDivide by_x, by_y;
    explicit BrickGridCpu(const BrickGrid& g) : BrickGrid(g), by_x(g.bnx), by_y(g.bny) {}
    BrickCoord coord(int64_t id) const {
        const uint32_t r = by_x(static_cast<uint32_t>(id)), z = by_y(r);
        return {static_cast<int>(id) - static_cast<int>(r) * bnx, static_cast<int>(r - z * bny), static_cast<int>(z)};
    }
};

// morton30(c) by table lookups (coordinates below 1024, as 30-bit codes require).
inline uint32_t grid_morton30(const BrickGridCpu&, BrickCoord c) {
    return (kSpread10.bits[c.x] << 2) | (kSpread10.bits[c.y] << 1) | kSpread10.bits[c.z];
}

// Calls f(i) for i in [0, n), in parallel from parallel_min_items() items on (one fork/join).
template <class F>
void for_n_cpu(int64_t n, const F& f) {
#pragma omp parallel for schedule(static) if (n >= parallel_min_items())
    for (int64_t i = 0; i < n; ++i) f(static_cast<int>(i));
}

// A split whose nearest smaller neighbours are not both inside its chunk: split g, the nearest
// split left of it with delta <= delta(g) (-1: none) and right of it with delta < delta(g) (m: none).
struct OpenSplit {
    int32_t g, left, right;
};

// The chunked Karras split's (karras_split_cpu) per-thread tables: the splits 0..n-2 cut into
// `count` chunks, one per thread. One per calling thread, grow-only (no allocation per build).
struct SplitChunks {
    int count = 0;                 // chunks: the OpenMP threads, 1 below parallel_min_items() splits
    std::vector<int32_t> bounds;   // count+1 split indices
    std::vector<int32_t> minima;   // per chunk: its prefix minima (at work + bounds[c])
    std::vector<int32_t> stacked;  // per chunk: its final stack (at work + 2m + bounds[c])
    std::vector<OpenSplit> open;   // the splits of all prefix minima and final stacks
    std::vector<int32_t> global;   // the stack across chunks, as indices into open

    // The calling thread's instance.
    static SplitChunks& mine() {
        static thread_local SplitChunks chunks;
        return chunks;
    }
};

// Writes internal node i of split g with nearest smaller neighbours l and r (see OpenSplit):
// children (an internal left child iff a split lies between l and g, then node g; likewise
// right, node g+1), their parents (when `parent` is set), and its leaf range [l+1, r] (when
// `ranges` is set).
inline void write_split_cpu(Node* nodes, int32_t* parent, LeafRange* ranges, int m, int g, int l, int r, int i) {
    Node& node = nodes[i];
    node.left = l < g - 1 ? g : m + g;
    node.right = r > g + 1 ? g + 1 : m + g + 1;
    if (parent) {
        parent[node.left] = i;
        parent[node.right] = i;
    }
    if (ranges) ranges[i] = {l + 1, r};
}

// Karras hierarchy of n >= 2 sorted unique keys (see the header comment): writes the child
// links of the n-1 internal nodes, parent[] of every node (parent[0] = -1) when `parent` is set,
// and the leaf range of each internal node when `ranges` is set; then calls finish(i, g, l, r)
// for internal node i of split g with nearest smaller neighbours l and r, once per node, after
// finish has run for all internal nodes below it (children first: the stack pass pops a split
// after every split between its neighbours). A split's parent is the deeper (larger delta; the
// right one on a tie, as a stack pass pops) of its nearest smaller neighbours, and it is that
// parent's left child (node r) or right child (node l + 1). Each chunk's stack pass writes and
// finishes the splits whose neighbours both lie inside it as it pops them; one sequential pass
// over the chunks' prefix minima and final stacks (at most key bits + 1 each: deltas on a stack
// strictly increase for unique keys) does the others, smaller leaf ranges first, so the tree
// does not depend on the chunk count. work: 4(n-1) ints.
template <class Key, class Finish>
void karras_split_cpu(const Key* keys, int n, Node* nodes, int32_t* parent, LeafRange* ranges, int32_t* work,
                      SplitChunks& chunks, const Finish& finish) {
    const int m = n - 1;
    auto delta = [&](int g) { return clz_key(static_cast<Key>(keys[g] ^ keys[g + 1])); };
    const int count = m >= parallel_min_items() ? omp_get_max_threads() : 1;
    chunks.count = count;
    for (auto* v : {&chunks.bounds, &chunks.minima, &chunks.stacked})
        if (v->size() < static_cast<size_t>(count) + 1) v->resize(count + 1);
    for (int c = 0; c <= count; ++c) chunks.bounds[c] = static_cast<int32_t>(int64_t{m} * c / count);
    int32_t* minima = work;                        // prefix minima of each chunk ...
    int32_t* minima_right = work + m;              // ... and the split that popped each (-1: none in the chunk)
    int32_t* stack = work + 2 * int64_t{m};        // the stack pass's splits ...
    int32_t* stack_delta = work + 3 * int64_t{m};  // ... and their delta
#pragma omp parallel for schedule(static, 1) num_threads(count) if (count > 1)
    for (int c = 0; c < count; ++c) {
        const int a = chunks.bounds[c], b = chunks.bounds[c + 1];
        int32_t* st = stack + a;
        int32_t* sd = stack_delta + a;
        int top = 0, open = 0;
        for (int g = a; g < b; ++g) {
            const int d = delta(g);
            // g is the nearest smaller right neighbour of every split it pops; the one below a popped
            // split is its nearest smaller-or-equal left neighbour (none inside the chunk: a prefix minimum).
            while (top > 0 && sd[top - 1] > d) {
                const int x = st[--top];
                if (top == 0) {
                    minima_right[a + open - 1] = g;
                    continue;
                }
                const int l = st[top - 1];
                const int i = sd[top - 1] > d ? l + 1 : g;
                write_split_cpu(nodes, parent, ranges, m, x, l, g, i);
                finish(i, x, l, g);
            }
            if (top == 0) {
                minima[a + open] = g;
                minima_right[a + open++] = -1;
            }
            st[top] = g;
            sd[top++] = d;
        }
        chunks.minima[c] = open;
        chunks.stacked[c] = top;
    }
    // The open splits, chunk by chunk, against the stack of all splits left of the chunk.
    std::vector<OpenSplit>& open = chunks.open;
    std::vector<int32_t>& global = chunks.global;
    open.clear();
    global.clear();
    for (int c = 0; c < count; ++c) {
        const int a = chunks.bounds[c];
        for (int q = 0; q < chunks.minima[c]; ++q) {
            const int p = minima[a + q], dp = delta(p);
            while (!global.empty() && delta(open[global.back()].g) > dp) {
                open[global.back()].right = p;
                global.pop_back();
            }
            open.push_back(
                {p, global.empty() ? -1 : open[global.back()].g, minima_right[a + q] < 0 ? m : minima_right[a + q]});
        }
        for (int q = 0; q < chunks.stacked[c]; ++q) {
            // The bottom is the chunk's last prefix minimum, already open; the one below each other is its left.
            if (q > 0) open.push_back({stack[a + q], stack[a + q - 1], m});
            global.push_back(static_cast<int32_t>(open.size() - 1));
        }
    }
    std::sort(open.begin(), open.end(), [](const OpenSplit& x, const OpenSplit& y) {
        return x.right - x.left != y.right - y.left ? x.right - x.left < y.right - y.left : x.g < y.g;
    });
    for (const OpenSplit& o : open) {
        int i = 0;
        if (o.left >= 0 || o.right < m)
            i = (o.right < m && (o.left < 0 || delta(o.left) <= delta(o.right))) ? o.right : o.left + 1;
        write_split_cpu(nodes, parent, ranges, m, o.g, o.left, o.right, i);
        finish(i, o.g, o.left, o.right);
    }
    if (parent) parent[0] = -1;
}

// Internal node i's box from its children's.
inline void refit_node_cpu(Node* nodes, int i) {
    Node& node = nodes[i];
    const Node& a = nodes[node.left];
    const Node& b = nodes[node.right];
    for (int k = 0; k < 3; ++k) {
        node.lo[k] = min_of(a.lo[k], b.lo[k]);
        node.hi[k] = max_of(a.hi[k], b.hi[k]);
    }
}

// karras_split_cpu's finish for the bottom-up refit, fused into the split pass: a split's leaf
// children (leaf(p) writes the leaf of sorted position p, node m + p), then its box from its
// children's, then world(x) for every node it completed (the leaves and itself), while they are
// in cache. Each leaf is the child of exactly one split, so every node is written once.
template <class Leaf, class World>
struct RefitFinishCpu {
    Node* nodes;
    int m;  // internal nodes (n - 1)
    Leaf leaf;
    World world;

    void operator()(int i, int g, int l, int r) const {
        if (l == g - 1) {
            leaf(g);
            world(m + g);
        }
        if (r == g + 1) {
            leaf(g + 1);
            world(m + g + 1);
        }
        refit_node_cpu(nodes, i);
        world(i);
    }
};

// A finish or world callback that does nothing (karras_split_cpu without a fused refit, or a
// refit whose world boxes come after the tree shaping).
struct NoNodeWork {
    template <class... Args>
    void operator()(Args...) const {}
};

// The CPU build's split and bottom-up refit of n >= 1 sorted unique keys: karras_split_cpu's
// links (parent[] and leaf ranges where set); with `refit`, its finish writes leaf(p) for each
// sorted position p and every internal box, and with `with_world` also every node's world box
// (what LeafBoxesOn, the bottom-up refit and WorldBoxes write, bit for bit, in one pass).
// n == 1 writes only parent[0] = -1 (the caller writes the one leaf). work: 4(n-1) ints.
template <class Key, class Grid>
void split_refit_cpu(const Key* keys, int n, const LeafBoxesOn<Grid>& leaf, const WorldBoxes& world, bool refit,
                     bool with_world, int32_t* parent, LeafRange* ranges, int32_t* work) {
    if (n <= 1) {
        if (parent) parent[0] = -1;
        return;
    }
    SplitChunks& chunks = SplitChunks::mine();
    Node* nodes = leaf.nodes;
    if (!refit)
        karras_split_cpu(keys, n, nodes, parent, ranges, work, chunks, NoNodeWork{});
    else if (!with_world)
        karras_split_cpu(keys, n, nodes, parent, ranges, work, chunks,
                         RefitFinishCpu<LeafBoxesOn<Grid>, NoNodeWork>{nodes, n - 1, leaf, {}});
    else
        karras_split_cpu(keys, n, nodes, parent, ranges, work, chunks,
                         RefitFinishCpu<LeafBoxesOn<Grid>, WorldBoxes>{nodes, n - 1, leaf, world});
}

}  // namespace bvh
