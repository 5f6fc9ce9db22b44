// tree.cu — TreeCore: a common Tree resident on one backend (upload and download).
#include <thrust/copy.h>

#include "bvh/core_impl.h"

namespace bvh {
namespace BVH_NS {

TreeCore::TreeCore() : impl(new Impl) {}
TreeCore::~TreeCore() = default;

std::shared_ptr<TreeCore> TreeCore::from_host(const Node* nodes, int64_t n_nodes, const int32_t* prims, int64_t n_prims,
                                              const int32_t* brick_ids, int64_t n_bricks) {
    auto t = std::make_shared<TreeCore>();
    t->impl->nodes.assign(nodes, nodes + n_nodes);
    t->impl->prims.assign(prims, prims + n_prims);
    t->impl->brick_ids.assign(brick_ids, brick_ids + n_bricks);
    return t;
}

int64_t TreeCore::node_count() const { return static_cast<int64_t>(impl->nodes.size()); }
int64_t TreeCore::prim_count() const { return static_cast<int64_t>(impl->prims.size()); }
int64_t TreeCore::brick_count() const { return static_cast<int64_t>(impl->brick_ids.size()); }
void TreeCore::copy_nodes(Node* out) const { thrust::copy(impl->nodes.begin(), impl->nodes.end(), out); }
void TreeCore::copy_prims(int32_t* out) const { thrust::copy(impl->prims.begin(), impl->prims.end(), out); }
void TreeCore::copy_brick_ids(int32_t* out) const { thrust::copy(impl->brick_ids.begin(), impl->brick_ids.end(), out); }
bool TreeCore::has_world_boxes() const { return !impl->world.empty(); }
void TreeCore::copy_world_boxes(float* out) const { thrust::copy(impl->world.begin(), impl->world.end(), out); }

int TreeCore::width() const { return impl->width; }
int64_t TreeCore::wide_count() const {
    if (impl->width == 4) return static_cast<int64_t>(impl->wide4.size());
    if (impl->width == 8) return static_cast<int64_t>(impl->wide8.size());
    return 0;
}
void TreeCore::copy_wide(void* out) const {
    if (impl->width == 4) thrust::copy(impl->wide4.begin(), impl->wide4.end(), static_cast<WideNode<4>*>(out));
    if (impl->width == 8) thrust::copy(impl->wide8.begin(), impl->wide8.end(), static_cast<WideNode<8>*>(out));
}
void TreeCore::copy_wide_leaves(WideLeaf* out) const {
    thrust::copy(impl->wide_leaves.begin(), impl->wide_leaves.end(), out);
}
void TreeCore::set_wide(int width, const void* records, const WideLeaf* leaves, int64_t count) {
    if (width != 4 && width != 8) throw std::invalid_argument("wide trees have width 4 or 8");
    if (width == 4) {
        auto* p = static_cast<const WideNode<4>*>(records);
        impl->wide4.assign(p, p + count);
    } else {
        auto* p = static_cast<const WideNode<8>*>(records);
        impl->wide8.assign(p, p + count);
    }
    impl->wide_leaves.assign(leaves, leaves + count * width);
    impl->width = width;
}
int64_t TreeCore::occupancy_words() const { return static_cast<int64_t>(impl->occupancy.size()); }
void TreeCore::copy_occupancy(uint32_t* out) const {
    thrust::copy(impl->occupancy.begin(), impl->occupancy.end(), out);
}
void TreeCore::set_occupancy(const uint32_t* words, int64_t count) { impl->occupancy.assign(words, words + count); }

}  // namespace BVH_NS
}  // namespace bvh
