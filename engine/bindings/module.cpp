// module.cpp — the extension module of one backend (_core_cpu or _core_cuda): the same
// binding sources are compiled once per backend.
#include "common.h"

#define BVH_NB_MODULE(name, m) NB_MODULE(name, m)

BVH_NB_MODULE(BVH_MODULE_NAME, m) {
    using namespace bvh::BVH_NS;
    namespace nb = nanobind;
    m.attr("backend") = BVH_BACKEND_NAME;
    m.def("device_count", &device_count, "Devices this backend can run on (cpu: 1).");
    m.def("device_name", &device_name, "Name of the device in use.");
    m.def("thread_count", &thread_count, "OpenMP threads of the cpu backend (0 for cuda).");
    m.def("set_thread_count", &set_thread_count, nb::arg("n"),
          "Sets the OpenMP threads of later cpu-backend calls from the calling thread (no-op for cuda).");
    m.def("set_parallel_min_items", &set_parallel_min_items, nb::arg("n"),
          "Test hook: items from which the cpu build primitives run in parallel; returns the previous value.");
    m.def("copy_bandwidth_gbs", &copy_bandwidth_gbs, nb::arg("bytes"), nb::arg("repeats") = 5,
          nb::call_guard<nb::gil_scoped_release>(), "Device-to-device copy bandwidth, GB/s (read + write).");
    m.def("sort_pairs_ms", &sort_pairs_ms, nb::arg("n"), nb::arg("repeats") = 5,
          nb::call_guard<nb::gil_scoped_release>(), "Bare radix sort of n 32-bit key/value pairs, ms.");
    bind_constants(m);  // first: the enums are argument types (and defaults) of the calls bound after
    bind_volume(m);
    bind_tree(m);
    bind_build(m);
    bind_render(m);
    bind_grid(m);
}
