// common.h — helpers shared by the nanobind binding files: numpy arrays from vectors,
// transfer functions and cameras from Python values.
#pragma once

#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/pair.h>
#include <nanobind/stl/shared_ptr.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include <cmath>
#include <cstdint>
#include <initializer_list>
#include <optional>
#include <stdexcept>
#include <vector>

#include "bvh/api.h"
#include "checks.h"

namespace bvh {
namespace BVH_NS {
namespace nb = nanobind;

// The engine's interrupt poll (interrupt.h) for calls from Python: runs the pending signal
// handlers with the GIL held; a handler that raised (Ctrl-C: KeyboardInterrupt) leaves its error
// set, and the call then raises it.
inline bool python_signal_pending() {
    nb::gil_scoped_acquire acquire;
    return PyErr_CheckSignals() != 0;
}

// Runs f() without the GIL, interruptible by Python signals between the engine's bounded steps.
template <class F>
auto interruptible(F&& f) -> decltype(f()) {
    InterruptScope scope(python_signal_pending);
    try {
        nb::gil_scoped_release release;
        return f();
    } catch (const Interrupted&) {
        throw nb::python_error();
    }
}

// Row-major float32 table of shape (N, 4).
using TableArray = nb::ndarray<const float, nb::ndim<2>, nb::c_contig, nb::device::cpu>;

// Moves a vector into a numpy array of the given shape (no copy).
template <class T>
nb::ndarray<nb::numpy, T> to_numpy(std::vector<T>&& v, std::initializer_list<size_t> shape) {
    auto* heap = new std::vector<T>(std::move(v));
    nb::capsule owner(heap, [](void* p) noexcept { delete static_cast<std::vector<T>*>(p); });
    return nb::ndarray<nb::numpy, T>(heap->data(), shape.size(), shape.begin(), owner);
}

// Transfer function from a (N, 4) float32 table and its value domain. Refuses what would make
// table positions NaN or indices out of range: fewer than 2 entries, non-finite or out-of-[0, 1]
// entries, a domain that is not finite with lo < hi, or a scale (N-1)/(hi-lo) beyond float32.
inline TransferFunctionData tf_from(const TableArray& table, float lo, float hi) {
    if (table.shape(1) != 4 || table.shape(0) < 2)
        throw std::invalid_argument("transfer-function table must have shape (N, 4) with N >= 2");
    if (!(std::isfinite(lo) && std::isfinite(hi) && lo < hi))
        throw std::invalid_argument("transfer-function domain must be finite in float32 with lo < hi");
    double scale = static_cast<double>(table.shape(0) - 1) / (static_cast<double>(hi) - lo);
    if (!(scale <= 3.0e38 && scale >= 1.2e-38))
        throw std::invalid_argument("transfer-function domain is too narrow or too wide for float32");
    TransferFunctionData tf;
    tf.table.resize(table.shape(0));
    const float* p = table.data();
    for (size_t i = 0; i < 4 * tf.table.size(); ++i)
        if (!(p[i] >= 0.0f && p[i] <= 1.0f))
            throw std::invalid_argument("transfer-function table entries must be finite and in [0, 1]");
    for (size_t i = 0; i < tf.table.size(); ++i) tf.table[i] = {p[4 * i], p[4 * i + 1], p[4 * i + 2], p[4 * i + 3]};
    tf.lo = lo;
    tf.hi = hi;
    return tf;
}

// The binding of a VolumeCore build that classifies under a table, then builds with one int
// parameter (build_ploc's radius, build_grid's max_radius): the table and mode are checked one
// way for every such build, and the build runs interruptible.
template <class Output>
auto classified_build(Output (VolumeCore::*build)(const TransferFunctionData&, ClassifyMode, int)) {
    return [build](VolumeCore& v, TableArray table, float lo, float hi, int mode, int parameter) {
        TransferFunctionData tf = tf_from(table, lo, hi);
        auto m = enum_code<ClassifyMode>(mode, kClassifyModeCount, "classification mode");
        return interruptible([&] { return (v.*build)(tf, m, parameter); });
    };
}

// Reads a 3-vector of finite doubles from a Python sequence (ValueError otherwise).
inline void read3(const nb::handle& seq, double out[3]) {
    if (nb::len(seq) != 3) throw std::invalid_argument("expected a vector of exactly 3 numbers");
    for (int a = 0; a < 3; ++a) {
        out[a] = nb::cast<double>(seq[a]);
        if (!std::isfinite(out[a])) throw std::invalid_argument("vector components must be finite");
    }
}

// A finite double from a Python number, ValueError naming `what` otherwise.
inline double finite_double(const nb::handle& value, const char* what) {
    double v = nb::cast<double>(value);
    if (!std::isfinite(v)) throw std::invalid_argument(std::string(what) + " must be finite");
    return v;
}

// An image side in [1, kMaxImageSide] from a Python integer (ValueError otherwise, never a bad_cast).
inline int image_side(const nb::handle& value, const char* what) {
    long long v = 0;
    if (!nb::try_cast<long long>(value, v) || v < 1 || v > kMaxImageSide)
        throw std::invalid_argument(std::string("camera ") + what + " must be an integer in [1, " +
                                    std::to_string(kMaxImageSide) + "]");
    return static_cast<int>(v);
}

// Camera from the dict produced by engine.camera (`Camera.params()`); every number is checked.
inline CameraParams camera_from(const nb::dict& d) {
    CameraParams c{};
    c.kind = nb::cast<int>(d["kind"]);
    if (c.kind != kOrthographic && c.kind != kPerspective) throw std::invalid_argument("unknown camera kind");
    c.width = image_side(d["width"], "width");
    c.height = image_side(d["height"], "height");
    read3(d["eye"], c.eye);
    read3(d["forward"], c.forward);
    read3(d["right"], c.right);
    read3(d["up"], c.up);
    c.pixel_size = finite_double(d["pixel_size"], "camera pixel_size");
    c.tan_half_fovy = finite_double(d["tan_half_fovy"], "camera tan_half_fovy");
    double scale = c.kind == kOrthographic ? c.pixel_size : c.tan_half_fovy;
    if (!(scale > 0.0)) throw std::invalid_argument("camera pixel_size / tan_half_fovy must be positive");
    return c;
}

// A numpy view of the vector `v` held by the Python result object `owner` (which the array keeps
// alive: no copy), or None when `v` is empty (a per-pixel output that was not asked for).
template <class T>
std::optional<nb::ndarray<nb::numpy, T>> result_array(nb::handle owner, std::vector<T>& v,
                                                      std::initializer_list<size_t> shape) {
    if (v.empty()) return std::nullopt;
    return nb::ndarray<nb::numpy, T>(v.data(), shape.size(), shape.begin(), owner);
}

void bind_volume(nb::module_& m);
void bind_tree(nb::module_& m);
void bind_build(nb::module_& m);
void bind_render(nb::module_& m);
void bind_grid(nb::module_& m);
void bind_constants(nb::module_& m);

}  // namespace BVH_NS
}  // namespace bvh
