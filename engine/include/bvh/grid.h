// grid.h — voxel access and trilinear interpolation on the uniform grid, in voxel space:
// voxel (i,j,k) has its centre at (i+0.5, j+0.5, k+0.5); lookups clamp to the edge.
// Every marcher (naive, BVH, brick sequence) samples through `VoxelGrid::sample`, so the
// value at a position is the same bit pattern on every path of one backend.
#pragma once

#include "vec.h"

namespace bvh {

// The cell a trilinear sample interpolates in: lower corner (i, j, k), unclamped, and weights.
struct TrilinearCell {
    int i, j, k;
    float fx, fy, fz;
};

// Read-only view of a (nz, ny, nx) voxel array, x fastest.
template <class T>
struct VoxelGrid {
    const T* data;
    int nx, ny, nz;

    BVH_HDI_SAMPLE float at(int i, int j, int k) const {
        return static_cast<float>(data[(static_cast<size_t>(k) * ny + j) * nx + i]);
    }

    // The trilinear cell of the voxel-space position base + rel (base an integer cell, rel a
    // small float offset, so the position keeps its precision far from the origin): its lower
    // corner before clamping (-1 .. n-1 inside the volume box) and the weights along each axis.
    BVH_HDI_SAMPLE TrilinearCell cell(const int base[3], V3f rel) const {
        float ux = rel.x - 0.5f, uy = rel.y - 0.5f, uz = rel.z - 0.5f;
        float fx0 = floorf(ux), fy0 = floorf(uy), fz0 = floorf(uz);
        return {base[0] + static_cast<int>(fx0),
                base[1] + static_cast<int>(fy0),
                base[2] + static_cast<int>(fz0),
                ux - fx0,
                uy - fy0,
                uz - fz0};
    }

    // Trilinear interpolation (clamp to edge) in cell c.
    BVH_HDI_SAMPLE float interpolate(const TrilinearCell& c) const {
        int i1 = clamp_to(c.i + 1, 0, nx - 1), j1 = clamp_to(c.j + 1, 0, ny - 1), k1 = clamp_to(c.k + 1, 0, nz - 1);
        int i0 = clamp_to(c.i, 0, nx - 1), j0 = clamp_to(c.j, 0, ny - 1), k0 = clamp_to(c.k, 0, nz - 1);
        float c00 = lerp(at(i0, j0, k0), at(i1, j0, k0), c.fx);
        float c10 = lerp(at(i0, j1, k0), at(i1, j1, k0), c.fx);
        float c01 = lerp(at(i0, j0, k1), at(i1, j0, k1), c.fx);
        float c11 = lerp(at(i0, j1, k1), at(i1, j1, k1), c.fx);
        float c0 = lerp(c00, c10, c.fy);
        float c1 = lerp(c01, c11, c.fy);
        return lerp(c0, c1, c.fz);
    }

    // Trilinear interpolation (clamp to edge) at voxel-space position base + rel.
    BVH_HDI_SAMPLE float sample(const int base[3], V3f rel) const { return interpolate(cell(base, rel)); }

    // a + f*(b-a); equal inputs give the input exactly.
    static BVH_HDI_SAMPLE float lerp(float a, float b, float f) { return a + f * (b - a); }
};

}  // namespace bvh
