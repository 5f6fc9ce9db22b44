// module.cpp — the extension module of one backend (_core_cpu or _core_cuda): the same
// binding sources are compiled once per backend.
#include "common.h"

#define BVH_NB_MODULE(name, m) NB_MODULE(name, m)

BVH_NB_MODULE(BVH_MODULE_NAME, m) {
    using namespace bvh::BVH_NS;
    m.attr("backend") = BVH_BACKEND_NAME;
    m.def("device_count", &device_count, "Devices this backend can run on (cpu: 1).");
    m.def("device_name", &device_name, "Name of the device in use.");
    m.def("thread_count", &thread_count, "OpenMP threads of the cpu backend (0 for cuda).");
    bind_volume(m);
    bind_tree(m);
    bind_build(m);
    bind_render(m);
}
