// bind_volume.cpp — VolumeCore: upload, brick grid, brick value ranges, classification.
#include "common.h"

namespace bvh {
namespace BVH_NS {

void bind_volume(nb::module_& m) {
    using Voxels = nb::ndarray<nb::ro, nb::ndim<3>, nb::c_contig, nb::device::cpu>;
    nb::class_<VolumeCore>(m, "VolumeCore", "A volume resident on this backend.")
        .def(
            "__init__",
            [](VolumeCore* self, Voxels data, int dtype, int brick_size, nb::handle origin, nb::handle spacing) {
                double o[3], s[3];
                read3(origin, o);
                read3(spacing, s);
                int nz = static_cast<int>(data.shape(0)), ny = static_cast<int>(data.shape(1)),
                    nx = static_cast<int>(data.shape(2));
                nb::gil_scoped_release release;
                new (self) VolumeCore(data.data(), static_cast<VoxelType>(dtype), nx, ny, nz, brick_size, o, s);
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
            [](VolumeCore& v, TableArray table, float lo, float hi, int mode, int path) {
                TransferFunctionData tf = tf_from(table, lo, hi);
                double ms = 0.0;
                std::vector<int32_t> ids;
                {
                    nb::gil_scoped_release release;
                    ids = v.classify(tf, static_cast<ClassifyMode>(mode), &ms, static_cast<ClassifyPath>(path));
                }
                size_t n = ids.size();
                return nb::make_tuple(to_numpy(std::move(ids), {n}), ms);
            },
            nb::arg("table"), nb::arg("lo"), nb::arg("hi"), nb::arg("mode"), nb::arg("path") = 0,
            "Non-empty brick linear ids (ascending) and the classification time in ms; path: 0 fastest, "
            "1 per-brick reference functors, 2 uint8 runs, 3 cpu slabs (a path that does not apply "
            "falls back to 1).")
        .def("clear_cache", &VolumeCore::clear_cache, "Forget the trees kept for rebuilds.");
}

}  // namespace BVH_NS
}  // namespace bvh
