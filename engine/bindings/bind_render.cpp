// bind_render.cpp — render (naive, bvh, brick sequence) and per-pixel ray setup.
#include "common.h"

#include "bvh/render/preintegration.h"

namespace bvh {
namespace BVH_NS {

// Names of RenderOutput::probe_counts, in order.
static const char* const kProbeCountNames[] = {"naive_samples", "samples", "skips", "fetches",
                                               "box_tests",     "leaves",  "rays"};

using Rays = nb::pointer_and_handle<RaySetupOutput>;
// Image rows (H) and columns (W) of a ray setup.
static size_t rows(const Rays& r) { return static_cast<size_t>(r.p->height); }
static size_t cols(const Rays& r) { return static_cast<size_t>(r.p->width); }

// The render's and the ray setup's result types.
static void bind_render_results(nb::module_& m) {
    using Self = nb::pointer_and_handle<RenderOutput>;
    nb::class_<RenderOutput>(m, "RenderResult", "Image, time and traversal statistics of one render.")
        .def_prop_ro(
            "image",
            [](Self r) {
                size_t h = r.p->height, w = r.p->width;
                return result_array(r.h, r.p->image, {h, w, 4});
            },
            "(H, W, 4) float32 RGBA, a view kept alive by this result.")
        .def_ro("ms", &RenderOutput::ms)
        .def_ro("samples", &RenderOutput::total_samples)
        .def_ro("skips", &RenderOutput::total_skips,
                "Jumps over empty bricks inside leaves that hold some (their samples not taken).")
        .def_ro("fetches", &RenderOutput::total_fetches)
        .def_ro("box_tests", &RenderOutput::total_box_tests)
        .def_ro("leaves", &RenderOutput::total_leaves)
        .def_ro("rays_hit", &RenderOutput::rays_hit)
        .def_ro("rays_in_volume", &RenderOutput::rays_in_volume)
        .def_ro("queue_overflows", &RenderOutput::queue_overflows)
        .def_ro("path", &RenderOutput::path, "The path that rendered the image.")
        .def_ro("probe_rays", &RenderOutput::probe_rays)
        .def_ro("cost_naive", &RenderOutput::cost_naive)
        .def_ro("cost_bvh", &RenderOutput::cost_bvh)
        .def_ro("probe_ms", &RenderOutput::probe_ms)
        .def_ro("cell_map", &RenderOutput::cell_map)
        .def_ro("cell_map_ms", &RenderOutput::cell_map_ms)
        .def_ro("preintegration_ms", &RenderOutput::preintegration_ms,
                "Pre-integrated renders: time to build and upload the segment table (0 when reused).")
        .def_prop_ro(
            "probe_counts",
            [](const RenderOutput& r) {
                nb::dict d;
                for (int k = 0; k < 7; ++k) d[kProbeCountNames[k]] = r.probe_counts[k];
                return d;
            },
            "The automatic path's summed probe counts by name.")
        .def_prop_ro(
            "pixel_stats",
            [](Self r) -> std::optional<nb::dict> {
                if (r.p->samples.empty()) return std::nullopt;
                size_t h = r.p->height, w = r.p->width;
                nb::dict d;
                d["samples"] = result_array(r.h, r.p->samples, {h, w});
                d["fetches"] = result_array(r.h, r.p->fetches, {h, w});
                d["box_tests"] = result_array(r.h, r.p->box_tests, {h, w});
                d["leaves"] = result_array(r.h, r.p->leaves, {h, w});
                return d;
            },
            "(H, W) int32 per-pixel samples, fetches, tests and leaves (views), None unless asked for.");
    nb::class_<RaySetupOutput>(m, "RaySetupResult", "Voxel-space ray segment of every pixel (views).")
        .def_prop_ro("entry", [](Rays r) { return result_array(r.h, r.p->entry, {rows(r), cols(r), 3}); })
        .def_prop_ro("dir", [](Rays r) { return result_array(r.h, r.p->dir, {rows(r), cols(r), 3}); })
        .def_prop_ro("length", [](Rays r) { return result_array(r.h, r.p->length, {rows(r), cols(r)}); })
        .def_prop_ro("samples", [](Rays r) { return result_array(r.h, r.p->samples, {rows(r), cols(r)}); });
}

// The typed camera record render and ray_setup take.
static void bind_camera(nb::module_& m) {
    nb::class_<CameraArg>(m, "Camera", "A camera record (camera.h), every number checked when it is made.")
        .def(
            "__init__",
            [](CameraArg* self, int kind, long long width, long long height, Vec3 eye, Vec3 forward, Vec3 right,
               Vec3 up, double pixel_size, double tan_half_fovy) {
                new (self)
                    CameraArg{camera_params(kind, width, height, eye, forward, right, up, pixel_size, tan_half_fovy)};
            },
            nb::kw_only(), nb::arg("kind"), nb::arg("width"), nb::arg("height"), nb::arg("eye"), nb::arg("forward"),
            nb::arg("right"), nb::arg("up"), nb::arg("pixel_size"), nb::arg("tan_half_fovy"),
            "Takes the keywords of engine.camera's Camera.params(); kind: CAMERA_ORTHOGRAPHIC or CAMERA_PERSPECTIVE.")
        .def_prop_ro("kind", [](const CameraArg& c) { return c.params.kind; })
        .def_prop_ro("width", [](const CameraArg& c) { return c.params.width; })
        .def_prop_ro("height", [](const CameraArg& c) { return c.params.height; });
}

void bind_render(nb::module_& m) {
    bind_render_results(m);
    bind_camera(m);
    using I64 = nb::ndarray<const int64_t, nb::ndim<1>, nb::c_contig, nb::device::cpu>;
    using I32 = nb::ndarray<const int32_t, nb::ndim<1>, nb::c_contig, nb::device::cpu>;
    m.def(
        "render",
        [](VolumeCore& v, TableArray table, float lo, float hi, const CameraArg& camera, RenderPath path, float step,
           float ert, const TreeCore* tree, std::optional<I64> seq_offsets, std::optional<I32> seq_bricks,
           const GridCore* grid, bool pixel_stats, SampleClassification classification, bool cell_map) {
            TransferFunctionData tf = tf_from(table, lo, hi);
            const CameraParams& cam = camera.params;
            const VolumeFrame& frame = v.frame();
            check_camera_for(cam, frame);
            RenderParams p;
            p.path = path;
            p.step = checked_step(step, frame);
            check_image_work(cam, p.step, frame);
            p.ert = checked_ert(ert);
            p.pixel_stats = pixel_stats;
            p.cell_map = cell_map;
            p.grid = grid;
            p.classification = classification;
            // Validated copies: the engine never reads arrays that Python could change meanwhile.
            std::vector<int64_t> offsets;
            std::vector<int32_t> bricks;
            bool has_seq = seq_offsets && seq_bricks;
            if (has_seq) {
                offsets.assign(seq_offsets->data(), seq_offsets->data() + seq_offsets->shape(0));
                bricks.assign(seq_bricks->data(), seq_bricks->data() + seq_bricks->shape(0));
                check_sequence(offsets.data(), static_cast<int64_t>(offsets.size()), bricks.data(),
                               static_cast<int64_t>(bricks.size()), v.brick_count());
            }
            BrickSequenceData seq{offsets.data(), bricks.data(), static_cast<int64_t>(offsets.size()) - 1};
            RenderOutput out = interruptible([&] { return v.render(tf, cam, tree, has_seq ? &seq : nullptr, p); });
            return out;
        },
        nb::arg("volume"), nb::arg("table"), nb::arg("lo"), nb::arg("hi"), nb::kw_only(), nb::arg("camera"),
        nb::arg("path"), nb::arg("step"), nb::arg("ert"), nb::arg("tree").none() = nb::none(),
        nb::arg("seq_offsets").none() = nb::none(), nb::arg("seq_bricks").none() = nb::none(),
        nb::arg("grid").none() = nb::none(), nb::arg("pixel_stats") = false,
        nb::arg("classification") = SampleClassification::point, nb::arg("cell_map") = true,
        "Render one image; returns image, time and traversal statistics.");
    m.def(
        "segment_table",
        [](TableArray table, float lo, float hi, float step) {
            TransferFunctionData tf = tf_from(table, lo, hi);
            auto* records = new std::vector<Rgba>();
            SegmentBounds clear = build_segment_table(tf.table, step, *records);
            nb::capsule owner(records, [](void* p) noexcept { delete static_cast<std::vector<Rgba>*>(p); });
            size_t n = tf.table.size();
            size_t shape[3] = {n, n, 4};
            nb::ndarray<nb::numpy, float> out(reinterpret_cast<float*>(records->data()), 3, shape, owner);
            return nb::make_tuple(out, clear.clear_through, clear.clear_from);
        },
        nb::arg("table"), nb::arg("lo"), nb::arg("hi"), nb::arg("step"),
        "The pre-integrated table of a raw TF for a step (preintegration.h): (n, n, 4) records, row = "
        "front entry, clear_through and clear_from.");
    m.def(
        "ray_setup",
        [](VolumeCore& v, const CameraArg& camera, float step) {
            check_camera_for(camera.params, v.frame());
            float checked = checked_step(step, v.frame());
            return interruptible([&] { return v.ray_setup(camera.params, checked); });
        },
        nb::arg("volume"), nb::arg("camera"), nb::arg("step"), "Voxel-space ray segment of every pixel.");
}

}  // namespace BVH_NS
}  // namespace bvh
