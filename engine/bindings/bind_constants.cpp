// bind_constants.cpp — the engine's vocabulary for Python: enums (voxel types, classification
// modes and paths, refit modes, render paths, leaf shapes, sample classifications), camera kinds, phase names and the
// limits Python checks before calling in. Python reads these (engine/vocabulary.py) and keeps
// no copy of its own.
#include <iterator>

#include "common.h"

#include "bvh/render/grid_dda.h"
#include "bvh/render/marcher.h"
#include "bvh/render/traversal.h"

namespace bvh {
namespace BVH_NS {

// A Python tuple of the entries of a C array.
template <class T, size_t N>
static nb::tuple as_tuple(const T (&items)[N]) {
    nb::list out;
    for (const T& item : items) out.append(item);
    return nb::tuple(out);
}

void bind_constants(nb::module_& m) {
    nb::enum_<VoxelType>(m, "VoxelType", nb::is_arithmetic(), "Voxel types a volume may hold.")
        .value("u8", VoxelType::u8)
        .value("u16", VoxelType::u16)
        .value("f32", VoxelType::f32);
    nb::enum_<ClassifyMode>(m, "ClassifyMode", nb::is_arithmetic(), "Brick classification modes.")
        .value("paper", ClassifyMode::paper, "the published per-voxel vote over the brick alone")
        .value("vote", ClassifyMode::vote, "every trilinear cell a sample in the brick can fall in")
        .value("range", ClassifyMode::range, "the brick's value range over brick + apron");
    nb::enum_<ClassifyPath>(m, "ClassifyPath", nb::is_arithmetic(), "Implementations of vote/paper classification.")
        .value("fastest", ClassifyPath::fastest)
        .value("per_brick", ClassifyPath::per_brick)
        .value("runs", ClassifyPath::runs)
        .value("slabs", ClassifyPath::slabs);
    nb::enum_<RefitMode>(m, "RefitMode", nb::is_arithmetic(), "LBVH refit variants.")
        .value("bottom_up", RefitMode::bottom_up)
        .value("walk_to_root", RefitMode::walk_to_root);
    nb::enum_<LeafShape>(m, "LeafShape", nb::is_arithmetic(), "Leaves of a built tree.")
        .value("brick", LeafShape::brick)
        .value("merged", LeafShape::merged)
        .value("cost", LeafShape::cost);
    nb::enum_<RenderPath>(m, "RenderPath", nb::is_arithmetic(), "Render paths.")
        .value("naive", RenderPath::naive)
        .value("bvh", RenderPath::bvh)
        .value("sequence", RenderPath::sequence)
        .value("bvh_ordered", RenderPath::bvh_ordered)
        .value("automatic", RenderPath::automatic)
        .value("grid", RenderPath::grid);
    nb::enum_<SampleClassification>(m, "SampleClassification", nb::is_arithmetic(), "How a render classifies.")
        .value("point", SampleClassification::point, "each sample through the opacity-corrected table")
        .value("preintegrated", SampleClassification::preintegrated,
               "each segment between samples through the pre-integrated table");
    // CameraKind lives outside the backend namespace (camera.h), so it is exported as numbers: a
    // second registration of one C++ type by the other backend's module would fail.
    m.attr("CAMERA_ORTHOGRAPHIC") = static_cast<int>(kOrthographic);
    m.attr("CAMERA_PERSPECTIVE") = static_cast<int>(kPerspective);
    m.attr("MAX_IMAGE_SIDE") = kMaxImageSide;
    m.attr("LBVH_PHASES") = as_tuple(kLbvhPhases);
    m.attr("PLOC_PHASES") = as_tuple(kPlocPhases);
    m.attr("GRID_PHASES") = as_tuple(kGridPhases);
    m.attr("BRICK_SIZES") = as_tuple(kBrickSizes);
    m.attr("TREE_WIDTHS") = as_tuple(kTreeWidths);
    m.attr("TRAVERSAL_STACK_SIZE") = kTraversalStackSize;
    m.attr("ANCHOR_SAMPLES") = kAnchorSamples;
    m.attr("MAX_GRID_RADIUS") = kMaxGridRadius;
    m.attr("MAX_IMAGE_PIXELS") = kMaxImagePixels;
    m.attr("MAX_VOLUME_SIDE") = kMaxVolumeSide;
    m.attr("SPACING_RANGE") = nb::make_tuple(kMinSpacing, kMaxSpacing);
    m.attr("MAX_ABS_ORIGIN") = kMaxAbsOrigin;
    m.attr("MIN_SPACING_PER_ORIGIN") = kMinSpacingPerOrigin;
    m.attr("MAX_SAMPLES_PER_RAY") = kMaxSamplesPerRay;
    m.attr("MAX_IMAGE_SAMPLES") = kMaxImageSamples;
    m.attr("MAX_CAMERA_DIAGONALS") = kMaxCameraDiagonals;
    m.attr("MAX_PLOC_RADIUS") = kMaxPlocRadius;
    m.attr("MAX_WIDE_BRICKS_PER_AXIS") = kMaxWideBricksPerAxis;
    m.attr("MAX_SEGMENT_TABLE_ENTRIES") = kMaxSegmentTableEntries;
}

}  // namespace BVH_NS
}  // namespace bvh
