// common.h — helpers shared by the nanobind binding files: numpy arrays from vectors,
// transfer functions and cameras from Python values.
#pragma once

#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/array.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/pair.h>
#include <nanobind/stl/shared_ptr.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include <array>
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
// parameter (build_ploc's radius, build_grid's max_radius): the table is checked one way for
// every such build, and the build runs interruptible.
template <class Output>
auto classified_build(Output (VolumeCore::*build)(const TransferFunctionData&, ClassifyMode, int)) {
    return [build](VolumeCore& v, TableArray table, float lo, float hi, ClassifyMode mode, int parameter) {
        TransferFunctionData tf = tf_from(table, lo, hi);
        return interruptible([&] { return (v.*build)(tf, mode, parameter); });
    };
}

// The (x, y, z) extents of a (z, y, x) array, each in [1, kMaxVolumeSide]: ValueError naming the
// array (`what`) and its entries (`unit`) otherwise.
template <class Array>
std::array<int, 3> checked_extents(const Array& a, const char* what, const char* unit) {
    for (int k = 0; k < 3; ++k)
        if (a.shape(k) < 1 || a.shape(k) > static_cast<size_t>(kMaxVolumeSide))
            throw std::invalid_argument(std::string(what) + " must have 1 to " + std::to_string(kMaxVolumeSide) + " " +
                                        unit + " per axis");
    return {static_cast<int>(a.shape(2)), static_cast<int>(a.shape(1)), static_cast<int>(a.shape(0))};
}

// Three doubles from Python (any sequence of 3 numbers; TypeError otherwise).
using Vec3 = std::array<double, 3>;

// The components of a 3-vector, each finite (ValueError naming `what` otherwise).
inline void finite3(const Vec3& v, double out[3], const char* what) {
    for (int a = 0; a < 3; ++a) {
        if (!std::isfinite(v[a])) throw std::invalid_argument(std::string(what) + " components must be finite");
        out[a] = v[a];
    }
}

// A finite double, ValueError naming `what` otherwise.
inline double finite_double(double v, const char* what) {
    if (!std::isfinite(v)) throw std::invalid_argument(std::string(what) + " must be finite");
    return v;
}

// An image side in [1, kMaxImageSide] (ValueError otherwise).
inline int image_side(long long v, const char* what) {
    if (v < 1 || v > kMaxImageSide)
        throw std::invalid_argument(std::string("camera ") + what + " must be an integer in [1, " +
                                    std::to_string(kMaxImageSide) + "]");
    return static_cast<int>(v);
}

// The camera that render and ray_setup take (Python: the module's `Camera`, made with the
// keywords of engine.camera's `Camera.params()`): camera.h's record, every number checked when
// it is made. CameraParams lives outside the backend namespace, so each backend's module binds
// this wrapper of its own (one C++ type may be registered by one module only).
struct CameraArg {
    CameraParams params;
};

inline CameraParams camera_params(int kind, long long width, long long height, const Vec3& eye, const Vec3& forward,
                                  const Vec3& right, const Vec3& up, double pixel_size, double tan_half_fovy) {
    CameraParams c{};
    if (kind != kOrthographic && kind != kPerspective) throw std::invalid_argument("unknown camera kind");
    c.kind = kind;
    c.width = image_side(width, "width");
    c.height = image_side(height, "height");
    finite3(eye, c.eye, "camera eye");
    finite3(forward, c.forward, "camera forward");
    finite3(right, c.right, "camera right");
    finite3(up, c.up, "camera up");
    c.pixel_size = finite_double(pixel_size, "camera pixel_size");
    c.tan_half_fovy = finite_double(tan_half_fovy, "camera tan_half_fovy");
    double scale = c.kind == kOrthographic ? c.pixel_size : c.tan_half_fovy;
    if (!(scale > 0.0)) throw std::invalid_argument("camera pixel_size / tan_half_fovy must be positive");
    return c;
}

// A numpy view of the vector `v` held by the Python result object `owner` (which the array keeps
// alive: no copy).
template <class T>
nb::ndarray<nb::numpy, T> result_view(nb::handle owner, std::vector<T>& v, std::initializer_list<size_t> shape) {
    return nb::ndarray<nb::numpy, T>(v.data(), shape.size(), shape.begin(), owner);
}

// The same view, or None when `v` is empty (a per-pixel output that was not asked for).
template <class T>
std::optional<nb::ndarray<nb::numpy, T>> result_array(nb::handle owner, std::vector<T>& v,
                                                      std::initializer_list<size_t> shape) {
    if (v.empty()) return std::nullopt;
    return result_view(owner, v, shape);
}

void bind_volume(nb::module_& m);
void bind_tree(nb::module_& m);
void bind_build(nb::module_& m);
void bind_render(nb::module_& m);
void bind_grid(nb::module_& m);
void bind_constants(nb::module_& m);

}  // namespace BVH_NS
}  // namespace bvh
