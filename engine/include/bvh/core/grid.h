// grid.h — voxel access and trilinear interpolation on the uniform grid, in voxel space:
// voxel (i,j,k) has its centre at (i+0.5, j+0.5, k+0.5); lookups clamp to the edge.
// Every marcher (naive, BVH, brick sequence) samples through `VoxelGrid::sample`, so the
// value at a position is the same bit pattern on every path of one backend.
#pragma once

#include <type_traits>

#include "bvh/core/host_simd.h"
#include "bvh/core/vec.h"

namespace bvh {

// The cell a trilinear sample interpolates in: lower corner (i, j, k), unclamped, and weights.
// Made by VoxelGrid::cell or cell_at, which fill the host's lanes as well.
struct TrilinearCell {
    int i, j, k;
    float fx, fy, fz;
#if BVH_HOST_SIMD
    __m128 w;     // on the host also the weights as lanes x, y, z (the SSE2 interpolation reads them)
    __m128i ijk;  // and the corner as lanes i, j, k (lane 3 unused; the brick tests read them)
#endif
};

// The cell with corner (i, j, k) and weights (fx, fy, fz), its host lanes filled.
BVH_HDI_SAMPLE TrilinearCell cell_at(int i, int j, int k, float fx, float fy, float fz) {
    TrilinearCell c;
    c.i = i, c.j = j, c.k = k;
    c.fx = fx, c.fy = fy, c.fz = fz;
#if BVH_HOST_SIMD
    c.w = _mm_setr_ps(fx, fy, fz, 0.0f);
    c.ijk = _mm_setr_epi32(i, j, k, 0);
#endif
    return c;
}

// The eight voxel values a trilinear cell blends (clamped to the volume), x fastest:
// v[dx + 2*dy + 4*dz] is voxel (i + dx, j + dy, k + dz).
struct CellCorners {
    float v[8];

    // Smallest and largest of the eight values.
    BVH_HDI_SAMPLE void range(float& vmin, float& vmax) const {
        vmin = v[0];
        vmax = v[0];
        BVH_UNROLL
        for (int q = 1; q < 8; ++q) {
            vmin = min_of(vmin, v[q]);
            vmax = max_of(vmax, v[q]);
        }
    }
};

// Read-only view of a cell map (cell_occupancy.h fills it) over the cells a sample inside the
// volume box can interpolate in, -1 .. n - 1 on each axis: bit (i + 1) % 32 of word
// ((k + 1) * (ny + 1) + j + 1) * row_words + (i + 1) / 32 is clear where every sample of cell
// (i, j, k) is certainly cleared by the render's table. Rows are padded to whole words, so one
// row's bits never share a word with another's; cells on the volume's faces (-1 or n - 1 on
// some axis) are never marked clear.
struct CellMap {
    const uint32_t* words = nullptr;  // null: no map, every cell is interpolated
    int nx = 0, ny = 0, nz = 0;
    int row_words = 0;

    // True if every sample interpolated in cell c is clear; c must be a cell of a position in the
    // volume box (-1 <= c.i <= nx - 1, likewise j and k), as every marched sample's cell is.
    BVH_HDI_SAMPLE bool clear(const TrilinearCell& c) const {
        if (!words) return false;
        const uint32_t* row = words + (static_cast<int64_t>(c.k + 1) * (ny + 1) + (c.j + 1)) * row_words;
        int i = c.i + 1;
        return !((row[i >> 5] >> (i & 31)) & 1u);
    }
};

// Read-only view of a (nz, ny, nx) voxel array, x fastest, and on the CPU the cell map of the
// render's table (cell_occupancy.h; empty elsewhere).
template <class T>
struct VoxelGrid {
    const T* data;
    int nx, ny, nz;
    CellMap cell_map = {};

    BVH_HDI_SAMPLE float at(int i, int j, int k) const {
        return static_cast<float>(data[(static_cast<size_t>(k) * ny + j) * nx + i]);
    }

    // The trilinear cell of the voxel-space position base + rel (base an integer cell, rel a
    // small float offset, so the position keeps its precision far from the origin): its lower
    // corner before clamping (-1 .. n-1 inside the volume box) and the weights along each axis.
    BVH_HDI_SAMPLE TrilinearCell cell(const int base[3], V3f rel) const {
        float ux = rel.x - 0.5f, uy = rel.y - 0.5f, uz = rel.z - 0.5f;
        int ix = floor_to_int(ux), iy = floor_to_int(uy), iz = floor_to_int(uz);
        return cell_at(base[0] + ix, base[1] + iy, base[2] + iz, ux - static_cast<float>(ix),
                       uy - static_cast<float>(iy), uz - static_cast<float>(iz));
    }

#if BVH_HOST_SIMD
    // VoxelGrid::cell with the position's fraction (lanes x, y, z) in an SSE register: the same cell
    // and weights, lane by lane.
    static BVH_HDI_SAMPLE TrilinearCell cell(__m128i base, __m128 rel) {
        __m128i fl;
        __m128 w;
        simd::floor_parts(_mm_sub_ps(rel, _mm_set1_ps(0.5f)), fl, w);
        __m128i ijk = _mm_add_epi32(base, fl);
        float f[4];
        int32_t q[4];
        _mm_storeu_ps(f, w);
        _mm_storeu_si128(reinterpret_cast<__m128i*>(q), ijk);
        return {q[0], q[1], q[2], f[0], f[1], f[2], w, ijk};
    }
#endif

    // The eight voxel values cell (i, j, k) blends, clamped to the volume: one address and the
    // strides to the +1 neighbours on each axis (0 where the cell overhangs a face).
    BVH_HDI_SAMPLE CellCorners corners(int i, int j, int k) const {
        int i0 = clamp_to(i, 0, nx - 1), j0 = clamp_to(j, 0, ny - 1), k0 = clamp_to(k, 0, nz - 1);
        size_t plane = static_cast<size_t>(nx) * ny;
        size_t sx = i >= 0 && i + 1 < nx ? 1 : 0;
        size_t sy = j >= 0 && j + 1 < ny ? static_cast<size_t>(nx) : 0;
        size_t sz = k >= 0 && k + 1 < nz ? plane : 0;
        const T* p = data + (static_cast<size_t>(k0) * ny + j0) * nx + i0;
        return {{static_cast<float>(p[0]), static_cast<float>(p[sx]), static_cast<float>(p[sy]),
                 static_cast<float>(p[sy + sx]), static_cast<float>(p[sz]), static_cast<float>(p[sz + sx]),
                 static_cast<float>(p[sz + sy]), static_cast<float>(p[sz + sy + sx])}};
    }

    // Trilinear interpolation of corner values q with weights (fx, fy, fz): x, then y, then z.
    static BVH_HDI_SAMPLE float interpolate(const CellCorners& q, float fx, float fy, float fz) {
        float c00 = lerp(q.v[0], q.v[1], fx);
        float c10 = lerp(q.v[2], q.v[3], fx);
        float c01 = lerp(q.v[4], q.v[5], fx);
        float c11 = lerp(q.v[6], q.v[7], fx);
        float c0 = lerp(c00, c10, fy);
        float c1 = lerp(c01, c11, fy);
        return lerp(c0, c1, fz);
    }

    // Trilinear interpolation (clamp to edge) in cell c: on the host the SSE2 form, elsewhere the
    // shared one; both give the same bits.
    BVH_HDI_SAMPLE float interpolate(const TrilinearCell& c) const {
#if BVH_HOST_SIMD
        return interpolate_host_simd(c);
#else
        return interpolate_shared(c);
#endif
    }

    // The shared form of `interpolate`: the eight corners, then seven scalar lerps.
    BVH_HDI_SAMPLE float interpolate_shared(const TrilinearCell& c) const {
        return interpolate(corners(c.i, c.j, c.k), c.fx, c.fy, c.fz);
    }

#if BVH_HOST_SIMD
    // The host's form of `interpolate` (host_simd.h): an interior cell of a uint8 volume loads its
    // four x-adjacent byte pairs directly; other cells gather the eight clamped corners.
    BVH_HDI_SAMPLE float interpolate_host_simd(const TrilinearCell& c) const {
        if constexpr (std::is_same<T, uint8_t>::value) {
            bool interior = static_cast<unsigned>(c.i) < static_cast<unsigned>(nx - 1) &&
                            static_cast<unsigned>(c.j) < static_cast<unsigned>(ny - 1) &&
                            static_cast<unsigned>(c.k) < static_cast<unsigned>(nz - 1);
            if (interior) {
                size_t plane = static_cast<size_t>(nx) * ny;
                const uint8_t* p = data + (static_cast<size_t>(c.k) * ny + c.j) * nx + c.i;
                return simd::trilinear(simd::load_pairs(p, static_cast<size_t>(nx), plane), c.w);
            }
        }
        CellCorners q = corners(c.i, c.j, c.k);
        return simd::trilinear(simd::load_pairs(q.v), c.w);
    }
#endif

    // Trilinear interpolation (clamp to edge) at voxel-space position base + rel.
    BVH_HDI_SAMPLE float sample(const int base[3], V3f rel) const { return interpolate(cell(base, rel)); }

    // a + f*(b-a); equal inputs give the input exactly.
    static BVH_HDI_SAMPLE float lerp(float a, float b, float f) { return a + f * (b - a); }
};

}  // namespace bvh
