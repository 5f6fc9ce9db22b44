// bind_build.cpp — build_lbvh: the timed LBVH pipeline with its rebuild cache.
#include <algorithm>
#include <cmath>
#include <iterator>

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
    m.def(
        "build_lbvh",
        [](VolumeCore& v, TableArray table, float lo, float hi, int mode, int refit, bool use_cache, int leaves,
           double min_fill, int width, bool given_costs, double cost_leaf, double cost_node, double cost_skip) {
            TransferFunctionData tf = tf_from(table, lo, hi);
            if (leaves < 0 || leaves > 2)
                throw std::invalid_argument("leaves must be 0 (brick), 1 (merged) or 2 (cost)");
            if (!(min_fill > 0.0 && min_fill <= 1.0)) throw std::invalid_argument("min_fill must be in (0, 1]");
            if (std::find(std::begin(kTreeWidths), std::end(kTreeWidths), width) == std::end(kTreeWidths))
                throw std::invalid_argument("width must be 2, 4 or 8");
            LeafCosts costs{cost_leaf, cost_node, cost_skip};
            if (given_costs && leaves != static_cast<int>(LeafShape::cost))
                throw std::invalid_argument("cost weights apply to cost leaves only (leaves 2)");
            // float weights in shape.h: at most FLT_MAX, so that no weight turns into infinity there
            for (double w : {cost_leaf, cost_node, cost_skip})
                if (given_costs && !(std::isfinite(w) && w >= 0.0 && w <= 3.0e38))
                    throw std::invalid_argument("cost weights must be finite, non-negative and at most 3e38");
            ShapeOptions shape{static_cast<LeafShape>(leaves), min_fill, width, given_costs,
                               given_costs ? costs : LeafCosts{}};
            auto m = enum_code<ClassifyMode>(mode, kClassifyModeCount, "classification mode");
            auto r = enum_code<RefitMode>(refit, kRefitModeCount, "refit mode");
            return interruptible([&] { return v.build_lbvh(tf, m, r, use_cache, shape); });
        },
        nb::arg("volume"), nb::arg("table"), nb::arg("lo"), nb::arg("hi"), nb::arg("mode"), nb::arg("refit"),
        nb::arg("use_cache"), nb::arg("leaves") = 0, nb::arg("min_fill") = 1.0, nb::arg("width") = 2,
        nb::arg("given_costs") = false, nb::arg("cost_leaf") = 0.0, nb::arg("cost_node") = 0.0,
        nb::arg("cost_skip") = 0.0,
        "Classify and build an LBVH of the given shape (cost leaves weighed by the given costs, else by this "
        "backend's); returns tree, phase times and counts.");
    m.def(
        "default_leaf_costs",
        [] {
            LeafCosts c = default_leaf_costs();
            return nb::make_tuple(c.leaf, c.node, c.skip);
        },
        "This backend's cost-leaf weights (leaf, node, skip): what cost leaves are weighed by when given none.");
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
