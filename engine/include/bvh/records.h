// records.h — the fixed-size records shared by every builder and traverser: BVH nodes and
// per-brick value ranges. Layouts are part of the Python API (engine.tree mirrors them).
#pragma once

#include <cstddef>
#include "platform.h"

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
