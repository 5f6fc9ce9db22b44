// bind_build.cpp — build_lbvh: the timed LBVH pipeline with its rebuild cache.
#include "common.h"

namespace bvh {
namespace BVH_NS {

void bind_build(nb::module_& m) {
    m.def(
        "build_lbvh",
        [](VolumeCore& v, TableArray table, float lo, float hi, int mode, int refit, bool use_cache) {
            TransferFunctionData tf = tf_from(table, lo, hi);
            BuildOutput out;
            {
                nb::gil_scoped_release release;
                out = v.build_lbvh(tf, static_cast<ClassifyMode>(mode), static_cast<RefitMode>(refit), use_cache);
            }
            nb::dict d;
            d["tree"] = out.tree;
            d["times"] = times_to_list(out.times);
            d["cached"] = out.cached;
            d["bricks_total"] = out.bricks_total;
            d["bricks_nonempty"] = out.bricks_nonempty;
            d["key_bits"] = out.key_bits;
            return d;
        },
        nb::arg("volume"), nb::arg("table"), nb::arg("lo"), nb::arg("hi"), nb::arg("mode"), nb::arg("refit"),
        nb::arg("use_cache"), "Classify and build an LBVH; returns tree, phase times and counts.");
}

}  // namespace BVH_NS
}  // namespace bvh
