// bind_build.cpp — build_lbvh: the timed LBVH pipeline with its rebuild cache.
#include "common.h"

namespace bvh {
namespace BVH_NS {

void bind_build(nb::module_& m) {
    nb::class_<BuildOutput>(m, "TreeBuildResult", "Tree, phase times and counts of one build_lbvh or build_ploc.")
        .def_ro("tree", &BuildOutput::tree, "The built (or, when cached, the kept) TreeCore.")
        .def_ro("times", &BuildOutput::times, "(phase, ms) pairs in pipeline order.")
        .def_ro("cached", &BuildOutput::cached, "True when the rebuild cache returned the previous tree.")
        .def_ro("bricks_total", &BuildOutput::bricks_total)
        .def_ro("bricks_nonempty", &BuildOutput::bricks_nonempty)
        .def_ro("key_bits", &BuildOutput::key_bits, "Morton code width used (30 or 63).");
    nb::class_<LeafCosts>(m, "LeafCosts", "Weights of cost leaves (shape.h): leaf entry, node fetch, empty-brick jump.")
        .def(
            "__init__",
            [](LeafCosts* self, double leaf, double node, double skip) {
                new (self) LeafCosts(checked_costs(leaf, node, skip));
            },
            nb::arg("leaf"), nb::arg("node"), nb::arg("skip"))
        .def_ro("leaf", &LeafCosts::leaf)
        .def_ro("node", &LeafCosts::node)
        .def_ro("skip", &LeafCosts::skip);
    nb::class_<ShapeOptions>(m, "ShapeOptions", "The tree shape build_lbvh builds (shape.h); default: the paper's.")
        .def(
            "__init__",
            [](ShapeOptions* self, LeafShape leaves, double min_fill, int width, std::optional<LeafCosts> costs) {
                new (self) ShapeOptions(checked_shape(leaves, min_fill, width, costs));
            },
            nb::kw_only(), nb::arg("leaves") = LeafShape::brick, nb::arg("min_fill") = 1.0, nb::arg("width") = 2,
            nb::arg("costs").none() = nb::none(),
            "costs: cost leaves only; None weighs them by this backend's default_leaf_costs().")
        .def_ro("leaves", &ShapeOptions::leaves)
        .def_ro("min_fill", &ShapeOptions::min_fill)
        .def_ro("width", &ShapeOptions::width)
        .def_prop_ro(
            "costs",
            [](const ShapeOptions& s) { return s.given_costs ? std::optional<LeafCosts>(s.costs) : std::nullopt; },
            "The given cost weights, None when the backend's are used.");
    m.def(
        "build_lbvh",
        [](VolumeCore& v, TableArray table, float lo, float hi, ClassifyMode mode, RefitMode refit, bool use_cache,
           const ShapeOptions& shape) {
            TransferFunctionData tf = tf_from(table, lo, hi);
            return interruptible([&] { return v.build_lbvh(tf, mode, refit, use_cache, shape); });
        },
        nb::arg("volume"), nb::arg("table"), nb::arg("lo"), nb::arg("hi"), nb::kw_only(), nb::arg("mode"),
        nb::arg("refit") = RefitMode::bottom_up, nb::arg("use_cache") = false, nb::arg("shape") = ShapeOptions{},
        "Classify and build an LBVH of the given shape (cost leaves weighed by the given costs, else by this "
        "backend's); returns tree, phase times and counts.");
    m.def("default_leaf_costs", &default_leaf_costs,
          "This backend's cost-leaf weights: what cost leaves are weighed by when given none.");
    m.def("build_ploc", classified_build(&VolumeCore::build_ploc), nb::arg("volume"), nb::arg("table"), nb::arg("lo"),
          nb::arg("hi"), nb::arg("mode"), nb::arg("radius"),
          "Classify and build a PLOC tree over the non-empty bricks; returns tree, phase times and counts.");
    using Coords = nb::ndarray<const int32_t, nb::ndim<2>, nb::c_contig, nb::device::cpu>;
    using Keys = nb::ndarray<const uint64_t, nb::ndim<1>, nb::c_contig, nb::device::cpu>;
    m.def(
        "morton_codes",
        [](Coords xyz, int bits) {
            if (xyz.shape(1) != 3) throw std::invalid_argument("coordinates must have shape (n, 3)");
            if (bits != 30 && bits != 63) throw std::invalid_argument("bits must be 30 or 63");
            size_t n = xyz.shape(0);
            return to_numpy(morton_codes(xyz.data(), n, bits), {n});
        },
        nb::arg("xyz"), nb::arg("bits"), "Morton codes computed by this backend (test hook).");
    m.def(
        "karras_links",
        [](Keys keys, int bits) {
            if (bits != 30 && bits != 63) throw std::invalid_argument("bits must be 30 or 63");
            const uint64_t* k = keys.data();
            for (size_t i = 0; i < keys.shape(0); ++i)
                if ((bits == 30 && k[i] >> 30) || (bits == 63 && k[i] >> 63) || (i > 0 && k[i] <= k[i - 1]))
                    throw std::invalid_argument("keys must be ascending, unique and below 2^bits");
            if (keys.shape(0) > static_cast<size_t>(INT32_MAX / 2))
                throw std::invalid_argument("too many keys for int32 node indices");
            std::vector<int32_t> left, right, parent;
            karras_links(keys.data(), keys.shape(0), bits, left, right, parent);
            size_t m = left.size();
            return nb::make_tuple(to_numpy(std::move(left), {m}), to_numpy(std::move(right), {m}),
                                  to_numpy(std::move(parent), {m}));
        },
        nb::arg("keys"), nb::arg("bits"), "Karras child links and parents over sorted keys (test hook).");
}

}  // namespace BVH_NS
}  // namespace bvh
