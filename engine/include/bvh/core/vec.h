// vec.h — minimal 3-vectors in float (per-sample work) and double (camera and ray setup).
#pragma once

#include "bvh/core/platform.h"

namespace bvh {

// Three floats; used for voxel-space positions and directions during marching.
struct V3f {
    float x, y, z;
    BVH_HDI float operator[](int a) const { return a == 0 ? x : (a == 1 ? y : z); }
};

// Three doubles; used for camera rays and the world-to-voxel mapping.
struct V3d {
    double x, y, z;
    BVH_HDI double operator[](int a) const { return a == 0 ? x : (a == 1 ? y : z); }
};

BVH_HDI V3d operator+(V3d a, V3d b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
BVH_HDI V3d operator-(V3d a, V3d b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
BVH_HDI V3d operator*(V3d a, double s) { return {a.x * s, a.y * s, a.z * s}; }
BVH_HDI double dot(V3d a, V3d b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
BVH_HDI V3d normalize(V3d a) {
    double n = sqrt(dot(a, a));
    return {a.x / n, a.y / n, a.z / n};
}

}  // namespace bvh
