// bind_volume.cpp — VolumeCore: upload, brick grid, brick value ranges, classification.
#include <algorithm>
#include <iterator>

#include "common.h"

namespace bvh {
namespace BVH_NS {

// numpy's dtype of each voxel type.
static nb::dlpack::dtype voxel_dtype(VoxelType t) {
    return t == VoxelType::u8 ? nb::dtype<uint8_t>() : t == VoxelType::u16 ? nb::dtype<uint16_t>() : nb::dtype<float>();
}

// Spacing in [kMinSpacing, kMaxSpacing] and at least |origin| x kMinSpacingPerOrigin per axis,
// |origin| at most kMaxAbsOrigin (world positions stay precise below a voxel in double).
static void check_geometry(const double origin[3], const double spacing[3]) {
    for (int a = 0; a < 3; ++a) {
        if (!(spacing[a] >= kMinSpacing && spacing[a] <= kMaxSpacing))
            throw std::invalid_argument("spacing must lie in [1e-30, 1e30]");
        if (!(std::fabs(origin[a]) <= kMaxAbsOrigin)) throw std::invalid_argument("|origin| must be at most 1e30");
        if (spacing[a] < std::fabs(origin[a]) * kMinSpacingPerOrigin)
            throw std::invalid_argument("spacing must be at least |origin| / 2^32 on every axis");
    }
}

void bind_volume(nb::module_& m) {
    using Voxels = nb::ndarray<nb::ro, nb::ndim<3>, nb::c_contig, nb::device::cpu>;
    nb::class_<VolumeCore>(m, "VolumeCore", "A volume resident on this backend.")
        .def(
            "__init__",
            [](VolumeCore* self, Voxels data, VoxelType type, int brick_size, Vec3 origin, Vec3 spacing) {
                double o[3], s[3];
                finite3(origin, o, "origin");
                finite3(spacing, s, "spacing");
                check_geometry(o, s);
                if (data.dtype() != voxel_dtype(type))
                    throw std::invalid_argument("voxel array's dtype does not match the voxel type code");
                if (std::find(std::begin(kBrickSizes), std::end(kBrickSizes), brick_size) == std::end(kBrickSizes))
                    throw std::invalid_argument("brick_size must be 4, 8, 16 or 32");
                std::array<int, 3> n = checked_extents(data, "volume", "voxels");  // nx, ny, nz
                interruptible([&] { new (self) VolumeCore(data.data(), type, n[0], n[1], n[2], brick_size, o, s); });
            },
            nb::arg("data"), nb::arg("dtype"), nb::arg("brick_size"), nb::arg("origin"), nb::arg("spacing"))
        .def_prop_ro(
            "brick_dims",
            [](const VolumeCore& v) { return nb::make_tuple(v.brick_dims(0), v.brick_dims(1), v.brick_dims(2)); })
        .def_prop_ro("brick_count", &VolumeCore::brick_count)
        .def_prop_ro("upload_ms", &VolumeCore::upload_ms)
        .def_prop_ro("ranges_ms", &VolumeCore::ranges_ms)
        .def(
            "brick_ranges",
            [](const VolumeCore& v) {
                std::vector<float> out(2 * v.brick_count());
                v.copy_brick_ranges(reinterpret_cast<BrickRange*>(out.data()));
                return to_numpy(std::move(out),
                                {static_cast<size_t>(v.brick_dims(2)), static_cast<size_t>(v.brick_dims(1)),
                                 static_cast<size_t>(v.brick_dims(0)), 2});
            },
            "Per-brick (min, max) over brick + apron, shape (bnz, bny, bnx, 2).")
        .def(
            "classify",
            [](VolumeCore& v, TableArray table, float lo, float hi, ClassifyMode mode, ClassifyPath path) {
                TransferFunctionData tf = tf_from(table, lo, hi);
                double ms = 0.0;
                std::vector<int32_t> ids = interruptible([&] { return v.classify(tf, mode, &ms, path); });
                size_t n = ids.size();
                return nb::make_tuple(to_numpy(std::move(ids), {n}), ms);
            },
            nb::arg("table"), nb::arg("lo"), nb::arg("hi"), nb::arg("mode"), nb::arg("path") = ClassifyPath::fastest,
            "Non-empty brick linear ids (ascending) and the classification time in ms; path: fastest, "
            "per_brick reference functors, uint8 runs, cpu slabs (a path that does not apply falls back "
            "to per_brick).")
        .def("clear_cache", &VolumeCore::clear_cache,
             "Forget the trees kept for rebuilds and the render maps kept for the last TF and step.");
}

}  // namespace BVH_NS
}  // namespace bvh
