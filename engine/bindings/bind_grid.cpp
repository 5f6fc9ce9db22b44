// bind_grid.cpp — build_grid (macrocell grid / distance field) and the GridCore handle.
#include "common.h"

namespace bvh {
namespace BVH_NS {

void bind_grid(nb::module_& m) {
    nb::class_<GridCore>(m, "GridCore")
        .def_prop_ro("cell_count", &GridCore::cell_count)
        .def_prop_ro("max_radius", &GridCore::max_radius)
        .def(
            "cells",
            [](const GridCore& g) {
                std::vector<uint8_t> out(static_cast<size_t>(g.cell_count()));
                g.copy_cells(out.data());
                size_t n = out.size();
                return to_numpy(std::move(out), {n});
            },
            "Host copy of the cell bytes (0: non-empty brick, else the empty radius), linear brick order.");
    nb::class_<GridBuildOutput>(m, "GridBuildResult", "Cell grid, phase times and counts of one build_grid.")
        .def_ro("grid", &GridBuildOutput::grid)
        .def_ro("times", &GridBuildOutput::times, "(phase, ms) pairs in pipeline order.")
        .def_ro("bricks_total", &GridBuildOutput::bricks_total)
        .def_ro("bricks_nonempty", &GridBuildOutput::bricks_nonempty);
    m.def("build_grid", classified_build(&VolumeCore::build_grid), nb::arg("volume"), nb::arg("table"), nb::arg("lo"),
          nb::arg("hi"), nb::arg("mode"), nb::arg("max_radius"),
          "Classify and build a cell grid (max_radius 1: macrocells; more: capped distance field).");
    using Flags = nb::ndarray<const uint8_t, nb::ndim<3>, nb::c_contig, nb::device::cpu>;
    m.def(
        "grid_cells",
        [](Flags flags, int max_radius, bool per_brick) {
            std::array<int, 3> n = checked_extents(flags, "flags", "bricks");  // bnx, bny, bnz
            std::vector<uint8_t> out =
                interruptible([&] { return grid_cells(flags.data(), n[0], n[1], n[2], max_radius, per_brick); });
            return to_numpy(std::move(out), {flags.shape(0), flags.shape(1), flags.shape(2)});
        },
        nb::arg("flags"), nb::arg("max_radius"), nb::arg("per_brick"),
        "Cell bytes of build_grid from (bnz, bny, bnx) flags; per_brick: the CUDA schedule (test hook).");
}

}  // namespace BVH_NS
}  // namespace bvh
