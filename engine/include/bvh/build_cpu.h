// build_cpu.h — the CPU backend's build primitives, where Thrust's OpenMP backend (generic
// algorithms, one fork/join per call) or the GPU-shaped functors cost more than the work:
//  - an LSD radix sort of (key, value) pairs over the used key bits only (what CUB does on CUDA);
//  - the compaction of non-empty brick flags into ids;
//  - the Karras hierarchy in O(n), chunked over the threads: the binary radix tree over sorted
//    unique keys is the Cartesian tree of delta(i) = common_prefix(i, i+1) (the split of a
//    node's range is the unique minimum of delta over it), so each split's parent is one of
//    its nearest smaller neighbours, found with a stack pass per chunk and one short pass over
//    the chunks' open ends; node indices follow Karras's layout (a left internal child of split
//    g is node g, a right one node g+1, the root node 0), so nodes and parents equal
//    KarrasSplit's bit for bit, for any chunk count;
//  - the bottom-up refit per chunk in the post order its stack pass popped the nodes in, then
//    the few nodes that cross a chunk edge (no atomics).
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

#include "karras.h"
#include "platform.h"
#include "records.h"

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

// Stable LSD radix sort of n (key, value) pairs by key bits [0, end_bit), ping-ponging with
// the alternate buffers; returns where the sorted pairs are (the inputs or the alternates).
template <class Key>
std::pair<Key*, int32_t*> radix_sort_pairs_cpu(Key* keys, int32_t* values, Key* keys_alt, int32_t* values_alt,
                                               int64_t n, int end_bit) {
    if (n <= 1 || end_bit <= 0) return {keys, values};
    const int passes = (end_bit + kRadixMaxBits - 1) / kRadixMaxBits;
    const int bits = (end_bit + passes - 1) / passes;
    const int64_t buckets = int64_t{1} << bits;
    const int max_threads = n >= parallel_min_items() ? omp_get_max_threads() : 1;
    int64_t* hist = reuse_counters(static_cast<size_t>(buckets) * max_threads);
    Key* src_k = keys;
    int32_t* src_v = values;
    Key* dst_k = keys_alt;
    int32_t* dst_v = values_alt;
#pragma omp parallel num_threads(max_threads) firstprivate(src_k, src_v, dst_k, dst_v)
    {
        const int t = omp_get_thread_num(), threads = omp_get_num_threads();
        const int64_t lo = n * t / threads, hi = n * (t + 1) / threads;
        int64_t* h = hist + buckets * t;
        for (int pass = 0; pass < passes; ++pass) {
            const int shift = pass * bits;
            const Key mask = static_cast<Key>(buckets - 1);
            std::memset(h, 0, sizeof(int64_t) * buckets);
            for (int64_t i = lo; i < hi; ++i) ++h[(src_k[i] >> shift) & mask];
#pragma omp barrier
#pragma omp single
            {
                int64_t sum = 0;
                for (int64_t b = 0; b < buckets; ++b)
                    for (int q = 0; q < threads; ++q) {
                        int64_t c = hist[buckets * q + b];
                        hist[buckets * q + b] = sum;
                        sum += c;
                    }
            }
            for (int64_t i = lo; i < hi; ++i) {
                int64_t pos = h[(src_k[i] >> shift) & mask]++;
                dst_k[pos] = src_k[i];
                dst_v[pos] = src_v[i];
            }
#pragma omp barrier
            std::swap(src_k, dst_k);
            std::swap(src_v, dst_v);
        }
    }
    return passes % 2 == 0 ? std::make_pair(keys, values) : std::make_pair(keys_alt, values_alt);
}

// Writes the indices of the non-zero bytes of flags[0, count) to out, ascending; returns how many.
inline int64_t compact_flags_cpu(const uint8_t* flags, int64_t count, int32_t* out) {
    const int max_threads = count >= parallel_min_items() ? omp_get_max_threads() : 1;
    int64_t* offsets = reuse_counters(static_cast<size_t>(max_threads) + 1);
    int64_t total = 0;
#pragma omp parallel num_threads(max_threads)
    {
        const int t = omp_get_thread_num(), threads = omp_get_num_threads();
        // Chunk bounds on multiples of 8, so the word scan below never straddles a chunk.
        const int64_t words = (count + 7) / 8;
        const int64_t lo = 8 * (words * t / threads), hi = std::min(count, 8 * (words * (t + 1) / threads));
        auto scan = [&](auto&& visit) {
            int64_t i = lo;
            for (; i + 8 <= hi; i += 8) {
                uint64_t w;
                std::memcpy(&w, flags + i, 8);
                if (w == 0) continue;
                for (int q = 0; q < 8; ++q)
                    if (flags[i + q]) visit(i + q);
            }
            for (; i < hi; ++i)
                if (flags[i]) visit(i);
        };
        int64_t mine = 0;
        scan([&](int64_t) { ++mine; });
        offsets[t + 1] = mine;
#pragma omp barrier
#pragma omp single
        {
            offsets[0] = 0;
            for (int q = 0; q < threads; ++q) offsets[q + 1] += offsets[q];
            total = offsets[threads];
        }
        int32_t* dst = out + offsets[t];
        scan([&](int64_t i) { *dst++ = static_cast<int32_t>(i); });
    }
    return total;
}

// Calls f(i) for i in [0, n), in parallel from parallel_min_items() items on (one fork/join).
template <class F>
void for_n_cpu(int64_t n, const F& f) {
#pragma omp parallel for schedule(static) if (n >= parallel_min_items())
    for (int64_t i = 0; i < n; ++i) f(static_cast<int>(i));
}

// Where the chunked Karras split (karras_split_cpu) leaves the state its refit reuses: the
// splits 0..n-2 cut into `count` chunks, each run by one thread. One per calling thread,
// grow-only (no allocation per build).
struct SplitChunks {
    int count = 0;                    // chunks: the OpenMP threads, 1 below parallel_min_items() splits
    std::vector<int32_t> bounds;      // count+1 split indices
    std::vector<int32_t> popped;      // per chunk: splits completed inside it, in post order at post + bounds[c]
    std::vector<int32_t> open_left;   // per chunk: its prefix minima (at P + bounds[c]), nearest smaller left unknown
    std::vector<int32_t> open_right;  // per chunk: its final stack (at stack + bounds[c]), nearest smaller right unknown
    std::vector<int32_t> deferred;    // internal node indices of the splits of a chunk's prefix minima or final
                                      // stack (their subtrees cross a chunk edge), smaller leaf ranges first

    // The calling thread's instance.
    static SplitChunks& mine() {
        static thread_local SplitChunks chunks;
        return chunks;
    }
};

// Work tables of karras_split_cpu over m = n-1 splits, five arrays of m ints in one buffer:
// delta(g) = common prefix of keys g and g+1, the nearest split to the left with delta <= delta(g)
// (-1: none) and to the right with delta < delta(g) (m: none), and per-chunk stacks and prefix minima.
struct SplitTables {
    int32_t* delta;
    int32_t* left;
    int32_t* right;
    int32_t* stack;
    int32_t* minima;
    int m;

    SplitTables(int32_t* work, int splits)
        : delta(work), left(work + splits), right(work + 2 * static_cast<int64_t>(splits)),
          stack(work + 3 * static_cast<int64_t>(splits)), minima(work + 4 * static_cast<int64_t>(splits)), m(splits) {}

    // Karras node index of split g: its parent is the nearer-in-depth of its two neighbours (the
    // deeper one, larger delta; the right one on a tie, as the stack pass pops); a left child of
    // split p is node p, a right child node p+1, the root node 0.
    int node_of(int g) const {
        const int l = left[g], r = right[g];
        if (l < 0 && r >= m) return 0;
        return (r < m && (l < 0 || delta[l] <= delta[r])) ? r : l + 1;
    }
};

// Karras hierarchy of n >= 2 sorted unique keys (see the header comment): writes the child
// links of the n-1 internal nodes and parent[] of every node (parent[0] = -1), and the leaf
// range of each internal node when `ranges` is set; `chunks` receives what the refit
// (refit_chunks_cpu) walks. The binary radix tree is the Cartesian tree of delta: each split's
// parent is one of its nearest smaller neighbours. Each chunk finds them with the stack pass
// where they lie inside it; a sequential pass over the chunks' open ends (at most key bits + 1
// per chunk, since deltas on a stack strictly increase for unique keys) finds the others, so
// links, parents and ranges do not depend on the chunk count. work: 5(n-1) ints.
template <class Key>
void karras_split_cpu(const Key* keys, int n, Node* nodes, int32_t* parent, LeafRange* ranges, int32_t* post,
                      int32_t* work, SplitChunks& chunks) {
    const int m = n - 1;
    SplitTables tab(work, m);
    const int count = m >= parallel_min_items() ? omp_get_max_threads() : 1;
    chunks.count = count;
    for (auto* v : {&chunks.bounds, &chunks.popped, &chunks.open_left, &chunks.open_right})
        if (v->size() < static_cast<size_t>(count) + 1) v->resize(count + 1);
    for (int c = 0; c <= count; ++c) chunks.bounds[c] = static_cast<int32_t>(int64_t{m} * c / count);
#pragma omp parallel num_threads(count)
    {
        // Stack pass over this thread's chunk: a split popped by g has g as its nearest smaller
        // right neighbour; the top left after the pops is g's nearest smaller-or-equal left one.
#pragma omp for schedule(static, 1)
        for (int c = 0; c < count; ++c) {
            const int a = chunks.bounds[c], b = chunks.bounds[c + 1];
            int32_t* stack = tab.stack + a;
            int32_t* minima = tab.minima + a;
            int top = 0, done = 0, open = 0;
            for (int g = a; g < b; ++g) {
                const int d = clz_key(static_cast<Key>(keys[g] ^ keys[g + 1]));
                tab.delta[g] = d;
                while (top > 0 && tab.delta[stack[top - 1]] > d) {
                    const int x = stack[--top];
                    tab.right[x] = g;
                    post[a + done++] = x;
                }
                if (top > 0) {
                    tab.left[g] = stack[top - 1];
                } else {
                    tab.left[g] = -1;
                    minima[open++] = g;
                }
                stack[top++] = g;
            }
            chunks.popped[c] = done;
            chunks.open_left[c] = open;
            chunks.open_right[c] = top;
        }
        // The chunks' open ends, in order, against the stack of everything left of them.
#pragma omp single
        {
            std::vector<int32_t>& deferred = chunks.deferred;
            deferred.clear();
            // The stack of all splits left of chunk c, kept in the stack table from its start: it holds
            // at most the open right ends of chunks 0..c-1, so its top never passes the entry of chunk
            // c's stack being read.
            int32_t* global = tab.stack;
            int top = 0;
            for (int c = 0; c < count; ++c) {
                const int a = chunks.bounds[c];
                for (int q = 0; q < chunks.open_left[c]; ++q) {
                    const int p = tab.minima[a + q];
                    while (top > 0 && tab.delta[global[top - 1]] > tab.delta[p]) tab.right[global[--top]] = p;
                    tab.left[p] = top > 0 ? global[top - 1] : -1;
                    deferred.push_back(p);
                }
                for (int q = 0; q < chunks.open_right[c]; ++q) {
                    const int x = tab.stack[a + q];
                    if (q > 0) deferred.push_back(x);  // the bottom is the chunk's last prefix minimum
                    global[top++] = x;
                }
            }
            while (top > 0) tab.right[global[--top]] = m;
            std::sort(deferred.begin(), deferred.end(), [&](int32_t x, int32_t y) {
                const int sx = tab.right[x] - tab.left[x], sy = tab.right[y] - tab.left[y];
                return sx != sy ? sx < sy : x < y;
            });
            for (int32_t& x : deferred) x = tab.node_of(x);
        }
        // Links, parents and ranges of every split from its two neighbours alone.
#pragma omp for schedule(static)
        for (int g = 0; g < m; ++g) {
            const int i = tab.node_of(g);
            const int l = tab.left[g], r = tab.right[g];
            Node& node = nodes[i];
            node.left = l < g - 1 ? g : m + g;       // an internal left child iff a split lies between l and g
            node.right = r > g + 1 ? g + 1 : m + g + 1;
            parent[node.left] = i;
            parent[node.right] = i;
            if (ranges) ranges[i] = {l + 1, r};
        }
    }
    parent[0] = -1;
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

// Internal node boxes from their children's (leaf boxes set) after karras_split_cpu over the
// same work tables: each chunk's subtrees in its post order (one thread per chunk), then the
// few nodes crossing a chunk edge, smaller ranges (so children) first.
inline void refit_chunks_cpu(Node* nodes, const int32_t* post, int32_t* work, int n, const SplitChunks& chunks) {
    const SplitTables tab(work, n - 1);
#pragma omp parallel for schedule(static, 1) num_threads(chunks.count)
    for (int c = 0; c < chunks.count; ++c) {
        const int a = chunks.bounds[c];
        for (int q = 0; q < chunks.popped[c]; ++q) {
            const int x = post[a + q];
            if (tab.left[x] >= a) refit_node_cpu(nodes, tab.node_of(x));  // else its subtree crosses the edge at a
        }
    }
    for (int32_t i : chunks.deferred) refit_node_cpu(nodes, i);
}

}  // namespace bvh
