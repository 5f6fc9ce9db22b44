// common.h — helpers shared by the nanobind binding files: numpy arrays from vectors,
// transfer functions and cameras from Python values.
#pragma once

#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/pair.h>
#include <nanobind/stl/shared_ptr.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>
#include <nanobind/stl/optional.h>

#include <initializer_list>
#include <stdexcept>
#include <vector>

#include "bvh/api.h"

namespace bvh {
namespace BVH_NS {
namespace nb = nanobind;

// Row-major float32 table of shape (N, 4).
using TableArray = nb::ndarray<const float, nb::ndim<2>, nb::c_contig, nb::device::cpu>;

// Moves a vector into a numpy array of the given shape (no copy).
template <class T>
nb::ndarray<nb::numpy, T> to_numpy(std::vector<T>&& v, std::initializer_list<size_t> shape) {
    auto* heap = new std::vector<T>(std::move(v));
    nb::capsule owner(heap, [](void* p) noexcept { delete static_cast<std::vector<T>*>(p); });
    return nb::ndarray<nb::numpy, T>(heap->data(), shape.size(), shape.begin(), owner);
}

// Transfer function from a (N, 4) float32 table and its value domain.
inline TransferFunctionData tf_from(const TableArray& table, float lo, float hi) {
    if (table.shape(1) != 4) throw std::invalid_argument("transfer-function table must have shape (N, 4)");
    TransferFunctionData tf;
    tf.table.resize(table.shape(0));
    const float* p = table.data();
    for (size_t i = 0; i < tf.table.size(); ++i) tf.table[i] = {p[4 * i], p[4 * i + 1], p[4 * i + 2], p[4 * i + 3]};
    tf.lo = lo;
    tf.hi = hi;
    return tf;
}

// Reads a 3-vector of doubles from a Python sequence.
inline void read3(const nb::handle& seq, double out[3]) {
    for (int a = 0; a < 3; ++a) out[a] = nb::cast<double>(seq[a]);
}

// Camera from the dict produced by engine.camera (`Camera.params()`).
inline CameraParams camera_from(const nb::dict& d) {
    CameraParams c{};
    c.kind = nb::cast<int>(d["kind"]);
    c.width = nb::cast<int>(d["width"]);
    c.height = nb::cast<int>(d["height"]);
    read3(d["eye"], c.eye);
    read3(d["forward"], c.forward);
    read3(d["right"], c.right);
    read3(d["up"], c.up);
    c.pixel_size = nb::cast<double>(d["pixel_size"]);
    c.tan_half_fovy = nb::cast<double>(d["tan_half_fovy"]);
    return c;
}

// Phase timings as a list of (name, ms) pairs.
inline nb::list times_to_list(const PhaseTimes& t) {
    nb::list out;
    for (const auto& p : t) out.append(nb::make_tuple(p.first, p.second));
    return out;
}

void bind_volume(nb::module_& m);
void bind_tree(nb::module_& m);
void bind_build(nb::module_& m);
void bind_render(nb::module_& m);
void bind_grid(nb::module_& m);

}  // namespace BVH_NS
}  // namespace bvh
