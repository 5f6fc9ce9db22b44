// bind_render.cpp — render (naive, bvh, brick sequence) and per-pixel ray setup.
#include "common.h"

namespace bvh {
namespace BVH_NS {

void bind_render(nb::module_& m) {
    using I64 = nb::ndarray<const int64_t, nb::ndim<1>, nb::c_contig, nb::device::cpu>;
    using I32 = nb::ndarray<const int32_t, nb::ndim<1>, nb::c_contig, nb::device::cpu>;
    m.def(
        "render",
        [](VolumeCore& v, TableArray table, float lo, float hi, nb::dict cam_d, const TreeCore* tree,
           std::optional<I64> seq_offsets, std::optional<I32> seq_bricks, int path, float step, float ert,
           bool pixel_stats, const GridCore* grid) {
            TransferFunctionData tf = tf_from(table, lo, hi);
            CameraParams cam = camera_from(cam_d);
            RenderParams p;
            p.path = static_cast<RenderPath>(path);
            p.step = step;
            p.ert = ert;
            p.pixel_stats = pixel_stats;
            p.interrupted = [](void*) -> bool {
                nb::gil_scoped_acquire acquire;
                return PyErr_CheckSignals() != 0;  // sets the Python error (e.g. KeyboardInterrupt)
            };
            p.grid = grid;
            BrickSequenceData seq;
            if (seq_offsets && seq_bricks) {
                seq.offsets = seq_offsets->data();
                seq.bricks = seq_bricks->data();
                seq.n_rays = static_cast<int64_t>(seq_offsets->shape(0)) - 1;
            }
            RenderOutput out;
            {
                nb::gil_scoped_release release;
                out = v.render(tf, cam, tree, seq_offsets ? &seq : nullptr, p);
            }
            if (out.interrupted) throw nb::python_error();
            size_t h = cam.height, w = cam.width;
            nb::dict d;
            d["image"] = to_numpy(std::move(out.image), {h, w, 4});
            d["ms"] = out.ms;
            d["samples"] = out.total_samples;
            d["fetches"] = out.total_fetches;
            d["tests"] = out.total_tests;
            d["leaves"] = out.total_leaves;
            d["rays_hit"] = out.rays_hit;
            d["rays_in_volume"] = out.rays_in_volume;
            d["queue_overflows"] = out.queue_overflows;
            d["path"] = static_cast<int>(out.path);
            d["probe_rays"] = out.probe_rays;
            d["cost_naive"] = out.cost_naive;
            d["cost_bvh"] = out.cost_bvh;
            d["probe_ms"] = out.probe_ms;
            nb::dict probe;
            const char* names[] = {"naive_samples", "samples", "fetches", "tests", "leaves", "rays"};
            for (int k = 0; k < 6; ++k) probe[names[k]] = out.probe_counts[k];
            d["probe_counts"] = probe;
            if (pixel_stats) {
                d["pixel_samples"] = to_numpy(std::move(out.samples), {h, w});
                d["pixel_fetches"] = to_numpy(std::move(out.fetches), {h, w});
                d["pixel_tests"] = to_numpy(std::move(out.tests), {h, w});
                d["pixel_leaves"] = to_numpy(std::move(out.leaves), {h, w});
            }
            return d;
        },
        nb::arg("volume"), nb::arg("table"), nb::arg("lo"), nb::arg("hi"), nb::arg("camera"), nb::arg("tree").none(),
        nb::arg("seq_offsets").none(), nb::arg("seq_bricks").none(), nb::arg("path"), nb::arg("step"), nb::arg("ert"),
        nb::arg("pixel_stats"), nb::arg("grid").none() = nb::none(),
        "Render one image; returns image, time and traversal statistics.");
    m.def(
        "ray_setup",
        [](VolumeCore& v, nb::dict cam_d, float step) {
            CameraParams cam = camera_from(cam_d);
            RaySetupOutput out;
            {
                nb::gil_scoped_release release;
                out = v.ray_setup(cam, step);
            }
            size_t h = cam.height, w = cam.width;
            nb::dict d;
            d["entry"] = to_numpy(std::move(out.entry), {h, w, 3});
            d["dir"] = to_numpy(std::move(out.dir), {h, w, 3});
            d["length"] = to_numpy(std::move(out.length), {h, w});
            d["samples"] = to_numpy(std::move(out.samples), {h, w});
            return d;
        },
        nb::arg("volume"), nb::arg("camera"), nb::arg("step"), "Voxel-space ray segment of every pixel.");
}

}  // namespace BVH_NS
}  // namespace bvh
