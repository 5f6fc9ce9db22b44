// records.h — the fixed-size records shared by every builder and traverser: BVH nodes and
// per-brick value ranges, and the decoding of a wide node's child order. Layouts are part of the
// Python API (engine.tree mirrors them).
#pragma once

#include <cstddef>
#include "bvh/core/platform.h"

namespace bvh {

// One node of the common Tree. Boxes are in voxel space (volume box [0,nx]x[0,ny]x[0,nz]).
// Node 0 is the root. An internal node has right >= 0; a leaf has right < 0 and covers
// prims[left .. left - right - 1] (indices into the BrickSet).
struct Node {
    float lo[3];    // 0:  box minimum
    float hi[3];    // 12: box maximum
    int32_t left;   // 24: internal: left child node index; leaf: first index into prims
    int32_t right;  // 28: internal: right child node index; leaf: -(number of prims)
};
static_assert(sizeof(Node) == 32, "Node must stay 32 bytes");
static_assert(offsetof(Node, hi) == 12, "Node.hi at byte 12");
static_assert(offsetof(Node, left) == 24, "Node.left at byte 24");
static_assert(offsetof(Node, right) == 28, "Node.right at byte 28");

BVH_HDI bool is_leaf(const Node& n) { return n.right < 0; }

// Bricks per volume axis a wide tree can address (its child boxes are uint16 brick coordinates).
constexpr int kMaxWideBricksPerAxis = 65535;

// One node of a wide BVH (W = 4 or 8 children) collapsed from a binary LBVH (shape.h). Child
// boxes lie on the brick grid, so they are stored exactly as brick coordinates, structure of
// arrays (the W tests of one node read consecutive words); in voxels a child box is
// [lo*B, min(hi*B, n)] per axis. `order[o]` lists the child slots front to back for rays of
// direction octant o (bit a set: d[a] < 0), log2(W) bits per position, first position lowest.
// Internal children are consecutive wide nodes from `first_child`, in slot order.
template <int W>
struct WideNode {
    static_assert(W == 4 || W == 8, "wide nodes have 4 or 8 children");
    static constexpr int kOrderBits = W == 4 ? 2 : 3;   // bits per order position
    static constexpr int kOrderBytes = W == 4 ? 1 : 3;  // bytes per octant
    uint16_t lo[3][W];                                  // 0:      child box minimum, bricks, per axis
    uint16_t hi[3][W];                                  // 6W:     child box maximum (exclusive), bricks, per axis
    uint8_t order[8][kOrderBytes];                      // 12W:    per octant, slots front to back
    int32_t first_child;                                // 12W+8*kOrderBytes: wide index of the first internal child
    uint8_t count;                                      // +4: number of children (1..W)
    uint8_t internal_mask;                              // +5: bit s set: slot s is a wide node, else a leaf
    uint8_t sparse_mask;                                // +6: bit s set: slot s is a leaf holding empty bricks
    uint8_t pad;                                        // +7: zero
};
static_assert(sizeof(WideNode<4>) == 64, "WideNode<4> must stay 64 bytes");
static_assert(sizeof(WideNode<8>) == 128, "WideNode<8> must stay 128 bytes");
static_assert(offsetof(WideNode<4>, first_child) == 56, "WideNode<4>.first_child at byte 56");
static_assert(offsetof(WideNode<8>, first_child) == 120, "WideNode<8>.first_child at byte 120");

// Packed child order of a wide node for octant o: position p's slot at bits [p*b, p*b + b).
template <int W>
BVH_HDI uint32_t order_word(const WideNode<W>& nd, int o) {
    uint32_t packed = nd.order[o][0];
    if (WideNode<W>::kOrderBytes == 3)
        packed |= static_cast<uint32_t>(nd.order[o][1]) << 8 | static_cast<uint32_t>(nd.order[o][2]) << 16;
    return packed;
}

// Slot at order position p of a packed order.
template <int W>
BVH_HDI int order_slot(uint32_t packed, int p) {
    return static_cast<int>(packed >> (p * WideNode<W>::kOrderBits)) & (W - 1);
}

// Bricks of one leaf slot of a wide node: prims[first .. first + count - 1] (count 0: no slot).
struct WideLeaf {
    int32_t first;  // 0: first index into prims
    int32_t count;  // 4: number of prims
};
static_assert(sizeof(WideLeaf) == 8, "WideLeaf must stay 8 bytes");

// Value range of one brick over its voxels plus a one-voxel apron (clamped to the volume).
struct BrickRange {
    float vmin;  // 0: smallest voxel value
    float vmax;  // 4: largest voxel value
};
static_assert(sizeof(BrickRange) == 8, "BrickRange must stay 8 bytes");

// RGBA entry of a transfer-function table (colour not premultiplied; alpha per step).
struct Rgba {
    float r, g, b, a;  // 0, 4, 8, 12
};
static_assert(sizeof(Rgba) == 16, "Rgba must stay 16 bytes");

}  // namespace bvh
