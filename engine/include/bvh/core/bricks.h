// bricks.h — the brick grid: bricks of B^3 voxels tile the volume from voxel 0, partial
// at the far faces. A brick's box in voxel space is [b*B, min((b+1)*B, n)] per axis; its
// apron range is the voxels whose values any sample inside that box can touch.
#pragma once

#include "bvh/core/vec.h"

namespace bvh {

// Integer brick coordinates (x, y, z).
struct BrickCoord {
    int x, y, z;
};

// Brick-unit range [blo, bhi) per axis of a voxel-space box [lo, hi] on the brick grid of edge B.
BVH_HDI void brick_range(const float lo[3], const float hi[3], int B, int blo[3], int bhi[3]) {
    for (int a = 0; a < 3; ++a) {
        blo[a] = static_cast<int>(lo[a]) / B;
        bhi[a] = (static_cast<int>(hi[a]) + B - 1) / B;
    }
}

// Bricks in the brick-unit box [lo, hi).
BVH_HDI int64_t brick_range_volume(const int lo[3], const int hi[3]) {
    return static_cast<int64_t>(hi[0] - lo[0]) * (hi[1] - lo[1]) * (hi[2] - lo[2]);
}

// Brick grid geometry of one volume.
struct BrickGrid {
    int nx, ny, nz;     // voxels per axis
    int B;              // brick edge in voxels
    int bnx, bny, bnz;  // bricks per axis

    static BVH_HDI BrickGrid make(int nx, int ny, int nz, int B) {
        return {nx, ny, nz, B, (nx + B - 1) / B, (ny + B - 1) / B, (nz + B - 1) / B};
    }

    BVH_HDI int64_t count() const { return static_cast<int64_t>(bnx) * bny * bnz; }

    // Coordinates of the brick with linear index id (x fastest).
    BVH_HDI BrickCoord coord(int64_t id) const {
        int x = static_cast<int>(id % bnx);
        int64_t r = id / bnx;
        return {x, static_cast<int>(r % bny), static_cast<int>(r / bny)};
    }

    BVH_HDI int64_t linear(BrickCoord c) const { return (static_cast<int64_t>(c.z) * bny + c.y) * bnx + c.x; }

    // Voxel-space box of a brick (exact integers).
    BVH_HDI void box(BrickCoord c, float lo[3], float hi[3]) const {
        lo[0] = static_cast<float>(c.x * B);
        lo[1] = static_cast<float>(c.y * B);
        lo[2] = static_cast<float>(c.z * B);
        hi[0] = static_cast<float>(min_of(c.x * B + B, nx));
        hi[1] = static_cast<float>(min_of(c.y * B + B, ny));
        hi[2] = static_cast<float>(min_of(c.z * B + B, nz));
    }

    // Inclusive voxel index range of the brick plus a one-voxel apron, clamped to the volume.
    BVH_HDI void apron(BrickCoord c, int lo[3], int hi[3]) const {
        lo[0] = max_of(c.x * B - 1, 0);
        lo[1] = max_of(c.y * B - 1, 0);
        lo[2] = max_of(c.z * B - 1, 0);
        hi[0] = min_of(c.x * B + B, nx - 1);
        hi[1] = min_of(c.y * B + B, ny - 1);
        hi[2] = min_of(c.z * B + B, nz - 1);
    }

    // Inclusive voxel index range of the brick alone (no apron).
    BVH_HDI void interior(BrickCoord c, int lo[3], int hi[3]) const {
        lo[0] = c.x * B;
        lo[1] = c.y * B;
        lo[2] = c.z * B;
        hi[0] = min_of(c.x * B + B, nx) - 1;
        hi[1] = min_of(c.y * B + B, ny) - 1;
        hi[2] = min_of(c.z * B + B, nz) - 1;
    }
};

}  // namespace bvh
