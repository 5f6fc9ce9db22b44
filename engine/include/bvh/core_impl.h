// core_impl.h — backend state behind VolumeCore, TreeCore and GridCore, split by stage
// (docs/ARCHITECTURE.md, "Engine state by stage"): the device volume, the classifier, the LBVH
// builder, the grid builder, the pre-integrated table; the renderer keeps no state between calls. Included only from
// .cu files.
#pragma once

#include "bvh/api.h"
#include "bvh/backend/device_support.h"
#include "bvh/backend/scratch_allocator.h"
#include "bvh/state/classifier.h"
#include "bvh/state/device_tf.h"
#include "bvh/state/device_volume.h"
#include "bvh/state/grid_builder.h"
#include "bvh/state/lbvh_builder.h"
#include "bvh/state/render_maps.h"
#include "bvh/state/segment_table.h"
#include "bvh/state/tree_storage.h"

namespace bvh {
namespace BVH_NS {

// One volume's state, one owner per stage; every stage draws Thrust temporaries from
// `scratch` (declared first: destroyed last). render.cu reads `volume` only.
struct VolumeCore::Impl : ScratchPolicies {
    ScratchAllocator allocator;
    DeviceVolume volume;
    Classifier classifier;
    LbvhBuilder lbvh;
    GridBuilder grids;
    SegmentTableCache segment_table;  // pre-integrated renders' table (kept across renders)
    RenderMapsCache render_maps;      // the naive brick occupancy and the cell map (kept across renders)

    // Uploads the volume (DeviceVolume) and sizes the classification flags to its bricks.
    Impl(const void* data, VoxelType type, int nx, int ny, int nz, int brick_size, const double origin[3],
         const double spacing[3])
        : ScratchPolicies{allocator},
          volume(data, type, nx, ny, nz, brick_size, origin, spacing),
          classifier(allocator, volume.grid.count()),
          lbvh(allocator) {}
};

}  // namespace BVH_NS
}  // namespace bvh
