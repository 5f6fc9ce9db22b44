// morton.h — Morton (Z-order) codes of brick coordinates: 30-bit codes (10 bits per axis,
// up to 1024 bricks per axis) and 63-bit codes (21 bits per axis) for larger grids.
// Bit order: x in the most significant position of each triple (x, y, z).
// Reference: Karras, "Maximizing Parallelism in the Construction of BVHs, Octrees, and
// k-d Trees", HPG 2012, section 4 (the bit-interleaving expansion).
#pragma once

#include "bvh/core/bricks.h"

namespace bvh {

// Spread the low 10 bits of v so that two zero bits separate each pair.
BVH_HDI uint32_t spread_bits_10(uint32_t v) {
    v &= 0x3ffu;
    v = (v | (v << 16)) & 0x030000FFu;
    v = (v | (v << 8)) & 0x0300F00Fu;
    v = (v | (v << 4)) & 0x030C30C3u;
    v = (v | (v << 2)) & 0x09249249u;
    return v;
}

// Spread the low 21 bits of v so that two zero bits separate each pair.
BVH_HDI uint64_t spread_bits_21(uint64_t v) {
    v &= 0x1fffffull;
    v = (v | (v << 32)) & 0x001F00000000FFFFull;
    v = (v | (v << 16)) & 0x001F0000FF0000FFull;
    v = (v | (v << 8)) & 0x100F00F00F00F00Full;
    v = (v | (v << 4)) & 0x10C30C30C30C30C3ull;
    v = (v | (v << 2)) & 0x1249249249249249ull;
    return v;
}

// 30-bit Morton code of brick coordinates (each < 1024).
BVH_HDI uint32_t morton30(BrickCoord c) {
    return (spread_bits_10(c.x) << 2) | (spread_bits_10(c.y) << 1) | spread_bits_10(c.z);
}

// 63-bit Morton code of brick coordinates (each < 2^21).
BVH_HDI uint64_t morton63(BrickCoord c) {
    return (spread_bits_21(c.x) << 2) | (spread_bits_21(c.y) << 1) | spread_bits_21(c.z);
}

// Most bricks per axis that 30-bit codes can hold.
constexpr int kMorton30MaxBricksPerAxis = 1024;

}  // namespace bvh
