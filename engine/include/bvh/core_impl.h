// core_impl.h — backend state behind VolumeCore/TreeCore (Thrust containers), shared by
// the .cu translation units of one backend. Included only from .cu files.
#pragma once

#include <thrust/copy.h>
#include <thrust/device_vector.h>
#include <thrust/execution_policy.h>
#include <thrust/host_vector.h>
#include <thrust/iterator/counting_iterator.h>

#include <chrono>
#include <memory>
#include <mutex>
#include <stdexcept>

#include "api.h"
#include "bricks.h"
#include "grid.h"
#include "karras.h"
#include "ray.h"
#include "scratch_allocator.h"
#include "transfer_function.h"

#if defined(__CUDACC__)
#include <cuda_runtime.h>
#else
#include "cpu_classify.h"
#endif

namespace bvh {
namespace BVH_NS {

template <class T>
T* raw(thrust::device_vector<T>& v) {
    return thrust::raw_pointer_cast(v.data());
}
template <class T>
const T* raw(const thrust::device_vector<T>& v) {
    return thrust::raw_pointer_cast(v.data());
}

// Predicate of a classification flag (one byte per brick): the brick is non-empty.
struct FlagIsSet {
    BVH_HD bool operator()(uint8_t f) const { return f != 0; }
};

// Writes the linear ids of the bricks whose flag is set, ascending, to the front of `out`
// (at least flags.size() long); returns how many.
template <class Policy>
int64_t compact_flagged(Policy&& policy, const thrust::device_vector<uint8_t>& flags,
                        thrust::device_vector<int32_t>& out) {
    auto first = thrust::counting_iterator<int32_t>(0);
    auto end = thrust::copy_if(policy, first, first + static_cast<int32_t>(flags.size()), flags.begin(), out.begin(),
                               FlagIsSet{});
    return static_cast<int64_t>(end - out.begin());
}

#if defined(__CUDACC__)
inline void cuda_check(cudaError_t e, const char* what) {
    if (e != cudaSuccess) throw std::runtime_error(std::string(what) + ": " + cudaGetErrorString(e));
}
#endif

// Wall time of one pipeline phase: device events on CUDA, steady clock on the CPU.
class PhaseTimer {
public:
    PhaseTimer() {
#if defined(__CUDACC__)
        cuda_check(cudaEventCreate(&a_), "cudaEventCreate");
        cuda_check(cudaEventCreate(&b_), "cudaEventCreate");
#endif
    }
    ~PhaseTimer() {
#if defined(__CUDACC__)
        cudaEventDestroy(a_);
        cudaEventDestroy(b_);
#endif
    }
    PhaseTimer(const PhaseTimer&) = delete;
    PhaseTimer& operator=(const PhaseTimer&) = delete;

    void start() {
#if defined(__CUDACC__)
        cuda_check(cudaEventRecord(a_), "cudaEventRecord");
#else
        t0_ = std::chrono::steady_clock::now();
#endif
    }
    // Milliseconds since start(); waits for the device.
    double stop() {
#if defined(__CUDACC__)
        cuda_check(cudaEventRecord(b_), "cudaEventRecord");
        cuda_check(cudaEventSynchronize(b_), "cudaEventSynchronize");
        cuda_check(cudaGetLastError(), "kernel");
        float ms = 0.0f;
        cuda_check(cudaEventElapsedTime(&ms, a_, b_), "cudaEventElapsedTime");
        return ms;
#else
        return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0_).count();
#endif
    }

private:
#if defined(__CUDACC__)
    cudaEvent_t a_, b_;
#else
    std::chrono::steady_clock::time_point t0_;
#endif
};

// Device copy of a transfer function: table (raw or opacity-corrected) and alpha prefix.
struct DeviceTF {
    thrust::device_vector<Rgba> rgba;
    thrust::device_vector<int32_t> nonzero;
    TFTable view;

    // step <= 0: raw table (classification); step > 0: opacity-corrected for that step.
    DeviceTF(const TransferFunctionData& tf, float step);
};

struct TreeCore::Impl {
    thrust::device_vector<Node> nodes;
    thrust::device_vector<int32_t> prims;
    thrust::device_vector<int32_t> brick_ids;
    thrust::device_vector<float> world;
    // Wide trees (width 4 or 8): the traversed nodes, collapsed from `nodes`.
    int width = 2;
    thrust::device_vector<WideNode<4>> wide4;
    thrust::device_vector<WideNode<8>> wide8;
    thrust::device_vector<WideLeaf> wide_leaves;  // width per wide node
};

#if !defined(__CUDACC__)
// CPU classification thresholds (cpu_classify.h) of one mode, for transfer function version tf_version.
struct CpuThresholdCache {
    uint64_t tf_version = 0;
    ValueThresholds t;
};
#endif

// Storage of a released built tree, handed to the next build of its volume, so that a rebuild
// neither allocates nor first-touches new tree memory (page faults cost more than the build
// on the CPU); at most one spare is kept.
struct TreeStoragePool {
    std::mutex mutex;
    std::unique_ptr<TreeCore::Impl> spare;
};

struct GridCore::Impl {
    thrust::device_vector<uint8_t> cells;
    int max_radius = 1;
};

// One rebuild-cache slot: the classification and shape a tree was built from.
struct BuildCacheEntry {
    thrust::device_vector<uint8_t> flags;
    std::shared_ptr<TreeCore> tree;
    ShapeOptions shape;
};

struct VolumeCore::Impl {
    ScratchAllocator scratch;  // Thrust temporaries (declared first: destroyed last)
    VoxelType type;
    int nx, ny, nz;
    BrickGrid grid;
    VolumeFrame frame;
    thrust::device_vector<uint8_t> voxels;
    thrust::device_vector<BrickRange> ranges;
    thrust::device_vector<uint8_t> flags;
    BuildCacheEntry cache[3][2];  // [ClassifyMode][RefitMode]
    // Reused build buffers (grown, never shrunk).
    thrust::device_vector<uint32_t> keys32;
    thrust::device_vector<uint64_t> keys64;
    thrust::device_vector<int32_t> order, parent, arrivals;
    thrust::device_vector<int32_t> split_work;  // CPU: karras_split_cpu's stack and tables (build_cpu.h)
    thrust::device_vector<int32_t> compacted;   // CUDA compaction output, one slot per brick
    // Tree shaping scratch (shape.cu).
    thrust::device_vector<LeafRange> leaf_ranges;
    thrust::device_vector<uint8_t> shape_leafy;
    thrust::device_vector<float> shape_cost;
    thrust::device_vector<int32_t> shape_arrivals;
    thrust::device_vector<int32_t> shape_src, shape_counts, shape_scan, shape_members;
    thrust::device_vector<Node> shape_nodes;  // outputs, copied to the tree at their final size
    thrust::device_vector<WideNode<4>> shape_wide4;
    thrust::device_vector<WideNode<8>> shape_wide8;
    thrust::device_vector<WideLeaf> shape_wide_leaves;
    std::shared_ptr<TreeStoragePool> tree_pool = std::make_shared<TreeStoragePool>();
    thrust::device_vector<uint8_t> grid_scratch;  // distance-field passes (grid.cu)
    // PLOC clustering buffers (build.cu, ploc.h): cluster lists, nearest neighbours, the two
    // survivor counts an iteration reads and writes, packed per-cluster and per-tile counts.
    thrust::device_vector<int32_t> ploc_clusters, ploc_next, ploc_nn, ploc_count;
    thrust::device_vector<uint64_t> ploc_flags, ploc_sums;  // PlocCount (ploc.h)
    // Device copy of the last classification transfer function, reused while it is unchanged.
    TransferFunctionData tf_host;
    std::unique_ptr<DeviceTF> tf_device;
    double upload_ms = 0.0, ranges_ms = 0.0;
    uint64_t tf_version = 0;  // bumped when tf_device is replaced (caches derived from it compare it)
#if !defined(__CUDACC__)
    CpuThresholdCache cpu_thresholds[2];  // [paper, vote]
    int nan_state = -1;                   // float volumes: -1 unknown, 0 no NaN, 1 some NaN
#endif

    template <class T>
    VoxelGrid<T> voxel_grid() const {
        return {reinterpret_cast<const T*>(raw(voxels)), nx, ny, nz};
    }

    // Calls f(T{}) with the voxel type of this volume.
    template <class F>
    void with_voxel_type(F&& f) const {
        switch (type) {
            case VoxelType::u8:
                f(uint8_t{});
                break;
            case VoxelType::u16:
                f(uint16_t{});
                break;
            case VoxelType::f32:
                f(float{});
                break;
        }
    }

    // Execution policy whose temporaries come from `scratch`.
    auto policy() { return thrust::device(scratch); }

    // Like policy(), but on CUDA an algorithm returns without waiting for its kernels (stream
    // order still holds; phase timers and copies to the host synchronise). Saves a device
    // round trip per launch in the build.
#if defined(__CUDACC__)
    auto async_policy() { return thrust::cuda::par_nosync(scratch); }
#else
    auto async_policy() { return thrust::device(scratch); }
#endif

    // Raw (classification) transfer function on the device, uploaded only when it changed.
    const TFTable& classification_tf(const TransferFunctionData& tf);

    // Fills `flags` (one byte per brick) by the given classification mode and path (the
    // per-brick functors are the reference the other paths are tested against).
    void classify_into_flags(const TFTable& tf, ClassifyMode mode, ClassifyPath path = ClassifyPath::fastest);

    // Derives the shaped tree (merged leaves, level order, wide nodes) from the binary LBVH in
    // `tree` (Karras layout, boxes refit, leaf ranges in `leaf_ranges`); shape.cu.
    void shape_tree(TreeCore::Impl& tree, int n, const ShapeOptions& shape);
};

}  // namespace BVH_NS
}  // namespace bvh
