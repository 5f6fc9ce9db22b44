// grid.h — voxel access and trilinear interpolation on the uniform grid, in voxel space:
// voxel (i,j,k) has its centre at (i+0.5, j+0.5, k+0.5); lookups clamp to the edge.
// Every marcher (naive, BVH, brick sequence) samples through `VoxelGrid::sample`, so the
// value at a position is the same bit pattern on every path of one backend.
#pragma once

#include "vec.h"

namespace bvh {

// Read-only view of a (nz, ny, nx) voxel array, x fastest.
template <class T>
struct VoxelGrid {
    const T* data;
    int nx, ny, nz;

    BVH_HDI float at(int i, int j, int k) const {
        return static_cast<float>(data[(static_cast<size_t>(k) * ny + j) * nx + i]);
    }

    // Trilinear interpolation (clamp to edge) at voxel-space position base + rel, where base
    // is an integer cell and rel a small float offset, so the position keeps its precision
    // far from the origin.
    BVH_HDI float sample(const int base[3], V3f rel) const {
        float ux = rel.x - 0.5f, uy = rel.y - 0.5f, uz = rel.z - 0.5f;
        float fx0 = floorf(ux), fy0 = floorf(uy), fz0 = floorf(uz);
        float fx = ux - fx0, fy = uy - fy0, fz = uz - fz0;
        int i0 = base[0] + static_cast<int>(fx0), j0 = base[1] + static_cast<int>(fy0),
            k0 = base[2] + static_cast<int>(fz0);
        int i1 = clamp_to(i0 + 1, 0, nx - 1), j1 = clamp_to(j0 + 1, 0, ny - 1), k1 = clamp_to(k0 + 1, 0, nz - 1);
        i0 = clamp_to(i0, 0, nx - 1);
        j0 = clamp_to(j0, 0, ny - 1);
        k0 = clamp_to(k0, 0, nz - 1);
        float c00 = lerp(at(i0, j0, k0), at(i1, j0, k0), fx);
        float c10 = lerp(at(i0, j1, k0), at(i1, j1, k0), fx);
        float c01 = lerp(at(i0, j0, k1), at(i1, j0, k1), fx);
        float c11 = lerp(at(i0, j1, k1), at(i1, j1, k1), fx);
        float c0 = lerp(c00, c10, fy);
        float c1 = lerp(c01, c11, fy);
        return lerp(c0, c1, fz);
    }

    // a + f*(b-a); equal inputs give the input exactly.
    static BVH_HDI float lerp(float a, float b, float f) { return a + f * (b - a); }
};

}  // namespace bvh
