// volume.cu — the device volume (upload, the once-per-volume brick value ranges over brick +
// one-voxel apron), device transfer-function tables, and backend/device queries.
#include <thrust/copy.h>
#include <thrust/for_each.h>
#include <thrust/iterator/counting_iterator.h>

#include <algorithm>
#include <cmath>

#include "bvh/core_impl.h"

#if !defined(__CUDACC__)
#include <omp.h>
#endif

namespace bvh {
namespace BVH_NS {

// Min/max over the voxels of one brick and its apron (one thread per brick).
template <class T>
struct BrickValueRanges {
    VoxelGrid<T> g;
    BrickGrid bg;
    BrickRange* out;

    BVH_HD void operator()(int64_t b) const {
        int lo[3], hi[3];
        bg.apron(bg.coord(b), lo, hi);
        float vmin = INFINITY, vmax = -INFINITY;
        for (int k = lo[2]; k <= hi[2]; ++k)
            for (int j = lo[1]; j <= hi[1]; ++j)
                for (int i = lo[0]; i <= hi[0]; ++i) {
                    float v = g.at(i, j, k);
                    vmin = min_of(vmin, v);
                    vmax = max_of(vmax, v);
                }
        out[b] = {vmin, vmax};
    }
};

static size_t voxel_bytes(VoxelType t) { return t == VoxelType::u8 ? 1 : (t == VoxelType::u16 ? 2 : 4); }

DeviceVolume::DeviceVolume(const void* data, VoxelType type, int nx, int ny, int nz, int brick_size,
                           const double origin[3], const double spacing[3])
    : type(type), nx(nx), ny(ny), nz(nz), grid(BrickGrid::make(nx, ny, nz, brick_size)) {
    for (int a = 0; a < 3; ++a) {
        frame.origin[a] = origin[a];
        frame.spacing[a] = spacing[a];
    }
    frame.dims[0] = nx;
    frame.dims[1] = ny;
    frame.dims[2] = nz;
    size_t bytes = static_cast<size_t>(nx) * ny * nz * voxel_bytes(type);
    PhaseTimer timer;
    timer.start();
    voxels.resize(bytes);
    const uint8_t* src = static_cast<const uint8_t*>(data);
#if defined(__CUDACC__)
    cuda_check(cudaMemcpy(raw(voxels), src, bytes, cudaMemcpyHostToDevice), "upload voxels");
#else
    uint8_t* dst = raw(voxels);
    constexpr double kCopyWorkPerByte = 0.25;  // work units (interrupt.h) of copying one byte
    int64_t chunk = 1 << 22;
    int64_t chunks = (static_cast<int64_t>(bytes) + chunk - 1) / chunk;
    run_banded(chunks, interrupt_band(chunk * kCopyWorkPerByte), [&](int64_t first, int64_t last) {
#pragma omp parallel for schedule(static)
        for (int64_t c = first; c < last; ++c) {
            int64_t a = c * chunk, e = std::min<int64_t>(a + chunk, bytes);
            std::copy(src + a, src + e, dst + a);
        }
    });
#endif
    upload_ms = timer.stop();
    ranges.resize(grid.count());
    timer.start();
    BrickRange* out = raw(ranges);
    BrickGrid bg = grid;
    double apron_voxels = static_cast<double>(bg.B + 2) * (bg.B + 2) * (bg.B + 2);
    with_voxel_type([&](auto tag) {
        using T = decltype(tag);
        BrickValueRanges<T> f{voxel_grid<T>(), bg, out};
        run_banded(bg.count(), interrupt_band(apron_voxels), [&](int64_t first, int64_t last) {
            thrust::for_each(thrust::device, thrust::counting_iterator<int64_t>(first),
                             thrust::counting_iterator<int64_t>(last), f);
        });
    });
    ranges_ms = timer.stop();
}

VolumeCore::VolumeCore(const void* data, VoxelType type, int nx, int ny, int nz, int brick_size, const double origin[3],
                       const double spacing[3])
    : impl(new Impl(data, type, nx, ny, nz, brick_size, origin, spacing)) {}

VolumeCore::~VolumeCore() = default;

int VolumeCore::brick_dims(int axis) const {
    const BrickGrid& g = impl->volume.grid;
    return axis == 0 ? g.bnx : (axis == 1 ? g.bny : g.bnz);
}
int64_t VolumeCore::brick_count() const { return impl->volume.grid.count(); }
double VolumeCore::upload_ms() const { return impl->volume.upload_ms; }
double VolumeCore::ranges_ms() const { return impl->volume.ranges_ms; }
const VolumeFrame& VolumeCore::frame() const { return impl->volume.frame; }

void VolumeCore::copy_brick_ranges(BrickRange* out) const {
    thrust::copy(impl->volume.ranges.begin(), impl->volume.ranges.end(), out);
}

void VolumeCore::clear_cache() {
    impl->lbvh.cache.clear();
    impl->render_maps.clear();
}

DeviceTF::DeviceTF(const TransferFunctionData& tf, float step) {
    int n = static_cast<int>(tf.table.size());
    thrust::host_vector<Rgba> table(tf.table.begin(), tf.table.end());
    thrust::host_vector<int32_t> prefix(n + 1);
    prefix[0] = 0;
    for (int i = 0; i < n; ++i) prefix[i + 1] = prefix[i] + (tf.table[i].a > 0.0f ? 1 : 0);
    if (step > 0.0f) {
        for (int i = 0; i < n; ++i) {
            double a = tf.table[i].a;
            table[i].a = a >= 1.0 ? 1.0f : static_cast<float>(1.0 - std::pow(1.0 - a, static_cast<double>(step)));
        }
    }
    rgba = table;
    nonzero = prefix;
    float scale = static_cast<float>((n - 1) / (static_cast<double>(tf.hi) - tf.lo));
    TFTable host_view{table.data(), prefix.data(), n, tf.lo, scale};
    host_view.set_clear_through();  // from the host copy of the (corrected) table
    view = {raw(rgba), raw(nonzero), n, tf.lo, scale, host_view.clear_through};
}

int device_count() {
#if defined(__CUDACC__)
    int n = 0;
    if (cudaGetDeviceCount(&n) != cudaSuccess) {
        cudaGetLastError();
        return 0;
    }
    return n;
#else
    return 1;
#endif
}

std::string device_name() {
#if defined(__CUDACC__)
    cudaDeviceProp p;
    int dev = 0;
    cuda_check(cudaGetDevice(&dev), "cudaGetDevice");
    cuda_check(cudaGetDeviceProperties(&p, dev), "cudaGetDeviceProperties");
    return p.name;
#else
    return "cpu (Thrust OpenMP, " + std::to_string(omp_get_max_threads()) + " threads)";
#endif
}

void set_thread_count(int n) {
#if defined(__CUDACC__)
    (void)n;
#else
    omp_set_num_threads(n < 1 ? 1 : n);
#endif
}

int thread_count() {
#if defined(__CUDACC__)
    return 0;
#else
    return omp_get_max_threads();
#endif
}

}  // namespace BVH_NS
}  // namespace bvh
