// bind_tree.cpp — TreeCore: upload of host arrays and download to numpy.
#include "common.h"

namespace bvh {
namespace BVH_NS {

using F3 = nb::ndarray<const float, nb::ndim<2>, nb::c_contig, nb::device::cpu>;    // (n, 3) boxes from numpy
using I1 = nb::ndarray<const int32_t, nb::ndim<1>, nb::c_contig, nb::device::cpu>;  // (n,) indices from numpy

// TreeCore.from_host: a tree from host node boxes, child links, prims and brick ids, checked
// (check_nodes, check_prims) before it is uploaded.
static auto tree_from_host(F3 lo, F3 hi, I1 left, I1 right, I1 prims, I1 brick_ids) {
    size_t n = lo.shape(0);
    if (lo.shape(1) != 3 || hi.shape(0) != n || hi.shape(1) != 3 || left.shape(0) != n || right.shape(0) != n)
        throw std::invalid_argument("lo, hi (n, 3) and left, right (n,) must describe the same nodes");
    if (n > static_cast<size_t>(INT32_MAX)) throw std::invalid_argument("too many nodes");
    std::vector<Node> nodes(n);
    for (size_t i = 0; i < n; ++i) {
        for (int a = 0; a < 3; ++a) {
            nodes[i].lo[a] = lo.data()[3 * i + a];
            nodes[i].hi[a] = hi.data()[3 * i + a];
        }
        nodes[i].left = left.data()[i];
        nodes[i].right = right.data()[i];
    }
    int64_t n_prims = static_cast<int64_t>(prims.shape(0)), n_bricks = static_cast<int64_t>(brick_ids.shape(0));
    check_nodes(nodes, n_prims);
    check_prims(prims.data(), n_prims, brick_ids.data(), n_bricks);
    return TreeCore::from_host(nodes.data(), n, prims.data(), n_prims, brick_ids.data(), n_bricks);
}

// TreeCore.to_host: a host copy of the tree, its arrays read as numpy views (TreeArrays).
struct HostTree {
    size_t nodes = 0;
    bool has_world = false;
    std::vector<float> lo, hi, world;  // (n, 3), (n, 3), (n, 6) world boxes when built
    std::vector<int32_t> left, right, prims, brick_ids;
};

static HostTree tree_to_host(const TreeCore& t) {
    HostTree h;
    size_t n = h.nodes = t.node_count();
    std::vector<Node> nodes(n);
    t.copy_nodes(nodes.data());
    h.lo.resize(3 * n);
    h.hi.resize(3 * n);
    h.left.resize(n);
    h.right.resize(n);
    h.prims.resize(t.prim_count());
    h.brick_ids.resize(t.brick_count());
    for (size_t i = 0; i < n; ++i) {
        for (int a = 0; a < 3; ++a) {
            h.lo[3 * i + a] = nodes[i].lo[a];
            h.hi[3 * i + a] = nodes[i].hi[a];
        }
        h.left[i] = nodes[i].left;
        h.right[i] = nodes[i].right;
    }
    t.copy_prims(h.prims.data());
    t.copy_brick_ids(h.brick_ids.data());
    h.has_world = t.has_world_boxes();
    if (h.has_world) {
        h.world.resize(6 * n);
        t.copy_world_boxes(h.world.data());
    }
    return h;
}

void bind_tree(nb::module_& m) {
    using Host = nb::pointer_and_handle<HostTree>;
    nb::class_<HostTree>(m, "TreeArrays", "Host copy of a tree (TreeCore.to_host): numpy views kept alive by it.")
        .def_prop_ro("lo", [](Host t) { return result_view(t.h, t.p->lo, {t.p->nodes, 3}); })
        .def_prop_ro("hi", [](Host t) { return result_view(t.h, t.p->hi, {t.p->nodes, 3}); })
        .def_prop_ro("left", [](Host t) { return result_view(t.h, t.p->left, {t.p->nodes}); })
        .def_prop_ro("right", [](Host t) { return result_view(t.h, t.p->right, {t.p->nodes}); })
        .def_prop_ro("prims", [](Host t) { return result_view(t.h, t.p->prims, {t.p->prims.size()}); })
        .def_prop_ro("brick_ids", [](Host t) { return result_view(t.h, t.p->brick_ids, {t.p->brick_ids.size()}); })
        .def_prop_ro(
            "world",
            [](Host t) {
                using World = nb::ndarray<nb::numpy, float>;
                return t.p->has_world ? std::optional<World>(result_view(t.h, t.p->world, {t.p->nodes, 6}))
                                      : std::nullopt;
            },
            "(n, 6) world boxes of a built tree, None when the tree has none.");
    // dynamic_attr: engine.build_lbvh keeps a weak reference to the Python Tree wrapping a built
    // core on it, so that a rebuild-cache hit (the same core again) returns that Tree.
    nb::class_<TreeCore>(m, "TreeCore", nb::dynamic_attr(), "A common Tree resident on this backend.")
        .def_static("from_host", tree_from_host, nb::arg("lo"), nb::arg("hi"), nb::arg("left"), nb::arg("right"),
                    nb::arg("prims"), nb::arg("brick_ids"))
        .def_prop_ro("node_count", &TreeCore::node_count)
        .def_prop_ro("prim_count", &TreeCore::prim_count)
        .def_prop_ro("brick_count", &TreeCore::brick_count)
        .def_prop_ro("width", &TreeCore::width, "Children per traversed node: 2, 4 or 8.")
        .def(
            "wide_to_host",
            [](const TreeCore& t) {
                int w = t.width();
                size_t n = t.wide_count();
                size_t bytes = w == 4 ? sizeof(WideNode<4>) : sizeof(WideNode<8>);
                std::vector<uint8_t> raw_nodes(n * bytes);
                std::vector<WideLeaf> leaves(n * w);
                if (n) {
                    t.copy_wide(raw_nodes.data());
                    t.copy_wide_leaves(leaves.data());
                }
                std::vector<int32_t> flat(2 * leaves.size());
                for (size_t i = 0; i < leaves.size(); ++i) {
                    flat[2 * i] = leaves[i].first;
                    flat[2 * i + 1] = leaves[i].count;
                }
                return nb::make_tuple(to_numpy(std::move(raw_nodes), {n, bytes}),
                                      to_numpy(std::move(flat), {n, static_cast<size_t>(w), 2}));
            },
            "(records, leaves): the wide records (raw bytes, one row per WideNode) and leaf slots (first, count).")
        .def(
            "set_wide",
            [](TreeCore& t, int width, nb::ndarray<const uint8_t, nb::ndim<2>, nb::c_contig, nb::device::cpu> records,
               nb::ndarray<const int32_t, nb::ndim<3>, nb::c_contig, nb::device::cpu> leaves) {
                size_t bytes = width == 4 ? sizeof(WideNode<4>) : sizeof(WideNode<8>);
                size_t n = records.shape(0);
                if ((width != 4 && width != 8) || records.shape(1) != bytes || leaves.shape(0) != n ||
                    leaves.shape(1) != static_cast<size_t>(width) || leaves.shape(2) != 2)
                    throw std::invalid_argument("wide records or leaves have the wrong shape for this width");
                if (t.node_count() == 0 && n > 0)
                    throw std::invalid_argument("wide records need the binary tree they were collapsed from");
                std::vector<WideLeaf> l(n * width);
                for (size_t i = 0; i < l.size(); ++i) l[i] = {leaves.data()[2 * i], leaves.data()[2 * i + 1]};
                // A validated copy of the records: the engine never reads memory Python could change.
                std::vector<uint8_t> copy(records.data(), records.data() + n * bytes);
                if (width == 4)
                    check_wide(reinterpret_cast<const WideNode<4>*>(copy.data()), l.data(), n, t.prim_count());
                else
                    check_wide(reinterpret_cast<const WideNode<8>*>(copy.data()), l.data(), n, t.prim_count());
                t.set_wide(width, copy.data(), l.data(), static_cast<int64_t>(n));
            },
            nb::arg("width"), nb::arg("records"), nb::arg("leaves"), "Uploads wide records (backend transfers).")
        .def(
            "occupancy_to_host",
            [](const TreeCore& t) {
                std::vector<uint32_t> words(t.occupancy_words());
                if (!words.empty()) t.copy_occupancy(words.data());
                size_t n = words.size();
                return to_numpy(std::move(words), {n});
            },
            "The brick occupancy bitmap (uint32 words; empty when the tree has none).")
        .def(
            "set_occupancy",
            [](TreeCore& t, nb::ndarray<const uint32_t, nb::ndim<1>, nb::c_contig, nb::device::cpu> words) {
                t.set_occupancy(words.data(), static_cast<int64_t>(words.shape(0)));
            },
            nb::arg("words"), "Uploads a brick occupancy bitmap (backend transfers, imported trees).")
        .def(
            "brick_ids",
            [](const TreeCore& t) {
                std::vector<int32_t> ids(t.brick_count());
                t.copy_brick_ids(ids.data());
                size_t n = ids.size();
                return to_numpy(std::move(ids), {n});
            },
            "Linear ids of the bricks the tree indexes (its BrickSet order).")
        .def("to_host", tree_to_host,
             "Host copy (TreeArrays): lo, hi, left, right, prims, brick_ids and, if built, world boxes.");
}

}  // namespace BVH_NS
}  // namespace bvh
