// device_volume.h — the first stage's state: a volume's voxels on the backend, its brick grid,
// world frame and per-brick value ranges, uploaded and computed once (volume.cu).
#pragma once

#include <thrust/device_vector.h>

#include <cstdint>

#include "bvh/api.h"
#include "bvh/backend/device_support.h"
#include "bvh/core/bricks.h"
#include "bvh/core/grid.h"
#include "bvh/core/ray.h"

namespace bvh {
namespace BVH_NS {

// Voxels, brick grid, frame and brick value ranges (brick + apron) of one volume; read-only
// after construction, read by every later stage.
struct DeviceVolume {
    VoxelType type;
    int nx, ny, nz;
    BrickGrid grid;
    VolumeFrame frame;
    thrust::device_vector<uint8_t> voxels;
    thrust::device_vector<BrickRange> ranges;
    double upload_ms = 0.0, ranges_ms = 0.0;  // times of the upload and of the range pass

    // Uploads nx*ny*nz voxels of `type` (x fastest) and computes the brick value ranges.
    DeviceVolume(const void* data, VoxelType type, int nx, int ny, int nz, int brick_size, const double origin[3],
                 const double spacing[3]);

    // The voxels as a grid of T (the volume's voxel type).
    template <class T>
    VoxelGrid<T> voxel_grid() const {
        return {reinterpret_cast<const T*>(raw(voxels)), nx, ny, nz};
    }

    // Calls f(T{}) with the voxel type of this volume.
    template <class F>
    void with_voxel_type(F&& f) const {
        switch (type) {
            case VoxelType::u8:
                f(uint8_t{});
                break;
            case VoxelType::u16:
                f(uint16_t{});
                break;
            case VoxelType::f32:
                f(float{});
                break;
        }
    }
};

}  // namespace BVH_NS
}  // namespace bvh
