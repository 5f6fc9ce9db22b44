// build_cpu.h — the CPU backend's build primitives, where Thrust's OpenMP backend (generic
// algorithms, one fork/join per call) or the GPU-shaped functors cost more than the work:
//  - an LSD radix sort of (key, value) pairs over the used key bits only (what CUB does on CUDA);
//  - the compaction of non-empty brick flags into ids;
//  - the Karras hierarchy in one O(n) sequential pass: the binary radix tree over sorted
//    unique keys is the Cartesian tree of delta(i) = common_prefix(i, i+1) (the split of a
//    node's range is the unique minimum of delta over it), built with a stack; node indices
//    follow Karras's layout (a left internal child of split g is node g, a right one node
//    g+1, the root node 0), so nodes and parents equal KarrasSplit's bit for bit;
//  - the bottom-up refit as one pass over the internal nodes in the post-order the stack
//    pops them in (no atomics).
// The parallel ones run in one OpenMP region, on one thread below kParallelMinItems; their
// small per-thread tables are grown once and reused (no allocation per build). Host-only,
// included from build.cu and ceilings.cu.
#pragma once

#include <omp.h>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <utility>
#include <vector>

#include "karras.h"
#include "platform.h"
#include "records.h"

namespace bvh {

constexpr int kRadixMaxBits = 11;             // digit width: 2048 buckets per thread fit in L1
constexpr int64_t kParallelMinItems = 16384;  // below this one thread is faster than a fork/join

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
    const int max_threads = n >= kParallelMinItems ? omp_get_max_threads() : 1;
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
    const int max_threads = count >= kParallelMinItems ? omp_get_max_threads() : 1;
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

// Calls f(i) for i in [0, n), in parallel from kParallelMinItems items on (one fork/join).
template <class F>
void for_n_cpu(int64_t n, const F& f) {
#pragma omp parallel for schedule(static) if (n >= kParallelMinItems)
    for (int64_t i = 0; i < n; ++i) f(static_cast<int>(i));
}

// Karras hierarchy of n >= 2 sorted unique keys (see the header comment): writes the child
// links of the n-1 internal nodes and parent[] of every node (parent[0] = -1); post receives
// the n-1 internal node indices, children before parents. work: 4(n-1) ints.
template <class Key>
void karras_split_cpu(const Key* keys, int n, Node* nodes, int32_t* parent, int32_t* post, int32_t* work) {
    const int m = n - 1;                // splits g = 0 .. n-2
    int32_t* index = work;              // Karras node index of split g
    int32_t* kids = work + m;           // bit 0: split g has an internal left child, bit 1: right
    int32_t* stack = work + 2 * m;      // splits whose right spine is still open ...
    int32_t* stack_delta = work + 3 * m;  // ... and their delta
    int top = 0, done = 0;
    for (int g = 0; g < m; ++g) {
        const int d = clz_key(static_cast<Key>(keys[g] ^ keys[g + 1]));
        kids[g] = 0;
        int last = -1;
        // Deeper splits on the stack are complete: the last one popped is g's left child (node
        // g), each other one the right child of the one popped after it.
        while (top > 0 && stack_delta[top - 1] > d) {
            last = stack[--top];
            post[done++] = last;
        }
        if (last >= 0) {
            kids[g] |= 1;
            index[last] = g;
        }
        if (top > 0) {  // g is (for now) the right child of the open split below it
            kids[stack[top - 1]] |= 2;
            index[g] = stack[top - 1] + 1;
        }
        stack[top] = g;
        stack_delta[top++] = d;
    }
    index[stack[0]] = 0;  // the bottom of the stack is the root
    while (top > 0) post[done++] = stack[--top];
    parent[0] = -1;
    for_n_cpu(m, [&](int g) {
        Node& node = nodes[index[g]];
        node.left = (kids[g] & 1) ? g : m + g;
        node.right = (kids[g] & 2) ? g + 1 : m + g + 1;
        parent[node.left] = index[g];
        parent[node.right] = index[g];
    });
    for_n_cpu(m, [&](int q) { post[q] = index[post[q]]; });
}

// Internal node boxes from their children's, over the internal nodes in post order.
inline void refit_post_order_cpu(Node* nodes, const int32_t* post, int m) {
    for (int q = 0; q < m; ++q) {
        Node& node = nodes[post[q]];
        const Node& a = nodes[node.left];
        const Node& b = nodes[node.right];
        for (int k = 0; k < 3; ++k) {
            node.lo[k] = min_of(a.lo[k], b.lo[k]);
            node.hi[k] = max_of(a.hi[k], b.hi[k]);
        }
    }
}

// Leaf range [first, last] of every internal node of a Karras tree (leaf m is node n-1+m), in
// the post order `post` of its n-1 internal nodes (children first), as KarrasSplit writes them.
inline void leaf_ranges_post_order_cpu(const Node* nodes, const int32_t* post, int n, LeafRange* ranges) {
    auto range = [&](int x) { return x >= n - 1 ? LeafRange{x - (n - 1), x - (n - 1)} : ranges[x]; };
    for (int q = 0; q < n - 1; ++q) {
        int x = post[q];
        ranges[x] = {range(nodes[x].left).first, range(nodes[x].right).last};
    }
}

}  // namespace bvh
