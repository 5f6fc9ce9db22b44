// embree_sah.cpp — Embree's own SAH BVH over axis-aligned boxes, through its builder API
// (rtcNewBVH / rtcBuildBVH with node callbacks), flattened into the engine's common tree
// layout (baselines/tree_arrays.py). Built at first use by baselines/embree_sah.py against the
// libembree4 that the embreex wheel ships; the wheel has no headers, so the few declarations
// of Embree 4's rtcore_device.h / rtcore_builder.h used here are restated below (same layout).
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <new>
#include <vector>

extern "C" {
typedef struct RTCDeviceTy* RTCDevice;
typedef struct RTCBVHTy* RTCBVH;
typedef struct RTCThreadLocalAllocationTy* RTCThreadLocalAllocator;

struct alignas(32) RTCBuildPrimitive {
    float lower_x, lower_y, lower_z;
    unsigned int geomID;
    float upper_x, upper_y, upper_z;
    unsigned int primID;
};

struct alignas(16) RTCBounds {
    float lower_x, lower_y, lower_z, align0;
    float upper_x, upper_y, upper_z, align1;
};

typedef void* (*RTCCreateNodeFunction)(RTCThreadLocalAllocator, unsigned int, void*);
typedef void (*RTCSetNodeChildrenFunction)(void*, void**, unsigned int, void*);
typedef void (*RTCSetNodeBoundsFunction)(void*, const RTCBounds**, unsigned int, void*);
typedef void* (*RTCCreateLeafFunction)(RTCThreadLocalAllocator, const RTCBuildPrimitive*, size_t, void*);
typedef void (*RTCSplitPrimitiveFunction)(const RTCBuildPrimitive*, unsigned int, float, RTCBounds*, RTCBounds*, void*);
typedef bool (*RTCProgressMonitorFunction)(void*, double);

enum RTCBuildQuality { RTC_BUILD_QUALITY_LOW = 0, RTC_BUILD_QUALITY_MEDIUM = 1, RTC_BUILD_QUALITY_HIGH = 2 };
enum RTCBuildFlags { RTC_BUILD_FLAG_NONE = 0 };

struct RTCBuildArguments {
    size_t byteSize;
    RTCBuildQuality buildQuality;
    RTCBuildFlags buildFlags;
    unsigned int maxBranchingFactor;
    unsigned int maxDepth;
    unsigned int sahBlockSize;
    unsigned int minLeafSize;
    unsigned int maxLeafSize;
    float traversalCost;
    float intersectionCost;
    RTCBVH bvh;
    RTCBuildPrimitive* primitives;
    size_t primitiveCount;
    size_t primitiveArrayCapacity;
    RTCCreateNodeFunction createNode;
    RTCSetNodeChildrenFunction setNodeChildren;
    RTCSetNodeBoundsFunction setNodeBounds;
    RTCCreateLeafFunction createLeaf;
    RTCSplitPrimitiveFunction splitPrimitive;
    RTCProgressMonitorFunction buildProgress;
    void* userPtr;
};

RTCDevice rtcNewDevice(const char* config);
void rtcReleaseDevice(RTCDevice device);
int rtcGetDeviceError(RTCDevice device);
RTCBVH rtcNewBVH(RTCDevice device);
void* rtcBuildBVH(const RTCBuildArguments* arguments);
void* rtcThreadLocalAlloc(RTCThreadLocalAllocator allocator, size_t bytes, size_t align);
void rtcReleaseBVH(RTCBVH bvh);
}

namespace {

// A node of Embree's build: an inner node (two children and their boxes) or a leaf (its bricks).
struct Node {
    bool leaf;
    Node* child[2];
    float lo[2][3], hi[2][3];
    unsigned int first_prim;  // leaf: index of its first brick in prims
    unsigned int prim_count;
    unsigned int prim_ids[1];  // leaf: prim_count brick indices follow (allocated with the node)
};

void* create_node(RTCThreadLocalAllocator alloc, unsigned int child_count, void*) {
    void* p = rtcThreadLocalAlloc(alloc, sizeof(Node), 16);
    Node* n = new (p) Node();
    n->leaf = false;
    n->child[0] = n->child[1] = nullptr;
    (void)child_count;
    return n;
}

void set_children(void* node, void** children, unsigned int count, void*) {
    Node* n = static_cast<Node*>(node);
    for (unsigned int i = 0; i < count && i < 2; ++i) n->child[i] = static_cast<Node*>(children[i]);
}

void set_bounds(void* node, const RTCBounds** bounds, unsigned int count, void*) {
    Node* n = static_cast<Node*>(node);
    for (unsigned int i = 0; i < count && i < 2; ++i) {
        n->lo[i][0] = bounds[i]->lower_x;
        n->lo[i][1] = bounds[i]->lower_y;
        n->lo[i][2] = bounds[i]->lower_z;
        n->hi[i][0] = bounds[i]->upper_x;
        n->hi[i][1] = bounds[i]->upper_y;
        n->hi[i][2] = bounds[i]->upper_z;
    }
}

void* create_leaf(RTCThreadLocalAllocator alloc, const RTCBuildPrimitive* prims, size_t count, void*) {
    size_t bytes = sizeof(Node) + (count > 0 ? count - 1 : 0) * sizeof(unsigned int);
    void* p = rtcThreadLocalAlloc(alloc, bytes, 16);
    Node* n = new (p) Node();
    n->leaf = true;
    n->prim_count = static_cast<unsigned int>(count);
    for (size_t i = 0; i < count; ++i) n->prim_ids[i] = prims[i].primID;
    return n;
}

// Output arrays in the common layout, filled depth first (node 0 the root).
struct Flat {
    float* lo;
    float* hi;
    int32_t* left;
    int32_t* right;
    int32_t* prims;
    int64_t nodes = 0, prim_count = 0;
};

void put_box(Flat& f, int64_t i, const float* lo, const float* hi) {
    for (int a = 0; a < 3; ++a) {
        f.lo[3 * i + a] = lo[a];
        f.hi[3 * i + a] = hi[a];
    }
}

// Writes node n (whose box is lo/hi) at the next index and its subtree after it; returns its index.
int64_t flatten(Flat& f, const Node* n, const float* lo, const float* hi) {
    int64_t i = f.nodes++;
    put_box(f, i, lo, hi);
    if (n->leaf) {
        f.left[i] = static_cast<int32_t>(f.prim_count);
        f.right[i] = -static_cast<int32_t>(n->prim_count);
        for (unsigned int k = 0; k < n->prim_count; ++k) f.prims[f.prim_count++] = static_cast<int32_t>(n->prim_ids[k]);
        return i;
    }
    int64_t a = flatten(f, n->child[0], n->lo[0], n->hi[0]);
    int64_t b = flatten(f, n->child[1], n->lo[1], n->hi[1]);
    f.left[i] = static_cast<int32_t>(a);
    f.right[i] = static_cast<int32_t>(b);
    return i;
}

}  // namespace

// Builds Embree's SAH BVH (binary, binned SAH: build quality `quality` 0 low / 1 medium / 2 high without
// spatial splits) over n boxes lo/hi ((n, 3) float32) with at most max_leaf boxes per leaf; writes up to 2n - 1
// nodes into out_lo/out_hi ((2n - 1, 3)), out_left/out_right and n brick indices into out_prims, the node count
// into *out_nodes and the build time (rtcBuildBVH alone, ms) into *build_ms. Returns 0, or Embree's error code
// (or -1) on failure.
extern "C" int embree_sah_build(const float* lo, const float* hi, int64_t n, int max_leaf, int quality,
                                float traversal_cost, float intersection_cost, float* out_lo, float* out_hi,
                                int32_t* out_left, int32_t* out_right, int32_t* out_prims, int64_t* out_nodes,
                                double* build_ms) {
    *out_nodes = 0;
    *build_ms = 0.0;
    if (n <= 0) return 0;
    RTCDevice device = rtcNewDevice(nullptr);
    if (!device) return -1;
    std::vector<RTCBuildPrimitive> prims(static_cast<size_t>(n));
    float root_lo[3] = {lo[0], lo[1], lo[2]}, root_hi[3] = {hi[0], hi[1], hi[2]};
    for (int64_t i = 0; i < n; ++i) {
        RTCBuildPrimitive& p = prims[static_cast<size_t>(i)];
        p.lower_x = lo[3 * i];
        p.lower_y = lo[3 * i + 1];
        p.lower_z = lo[3 * i + 2];
        p.upper_x = hi[3 * i];
        p.upper_y = hi[3 * i + 1];
        p.upper_z = hi[3 * i + 2];
        p.geomID = 0;
        p.primID = static_cast<unsigned int>(i);
        for (int a = 0; a < 3; ++a) {
            root_lo[a] = lo[3 * i + a] < root_lo[a] ? lo[3 * i + a] : root_lo[a];
            root_hi[a] = hi[3 * i + a] > root_hi[a] ? hi[3 * i + a] : root_hi[a];
        }
    }
    RTCBVH bvh = rtcNewBVH(device);
    RTCBuildArguments args{};
    args.byteSize = sizeof(args);
    args.buildQuality = static_cast<RTCBuildQuality>(quality);
    args.buildFlags = RTC_BUILD_FLAG_NONE;
    args.maxBranchingFactor = 2;
    args.maxDepth = 1024;
    args.sahBlockSize = 1;
    args.minLeafSize = 1;
    args.maxLeafSize = static_cast<unsigned int>(max_leaf);
    args.traversalCost = traversal_cost;
    args.intersectionCost = intersection_cost;
    args.bvh = bvh;
    args.primitives = prims.data();
    args.primitiveCount = prims.size();
    args.primitiveArrayCapacity = prims.size();
    args.createNode = create_node;
    args.setNodeChildren = set_children;
    args.setNodeBounds = set_bounds;
    args.createLeaf = create_leaf;
    args.splitPrimitive = nullptr;
    args.buildProgress = nullptr;
    args.userPtr = nullptr;
    auto start = std::chrono::steady_clock::now();
    void* root = rtcBuildBVH(&args);
    auto stop = std::chrono::steady_clock::now();
    *build_ms = std::chrono::duration<double, std::milli>(stop - start).count();
    int error = rtcGetDeviceError(device);
    if (root && !error) {
        Flat f{out_lo, out_hi, out_left, out_right, out_prims};
        flatten(f, static_cast<const Node*>(root), root_lo, root_hi);
        *out_nodes = f.nodes;
    }
    rtcReleaseBVH(bvh);
    rtcReleaseDevice(device);
    return root && !error ? 0 : (error ? error : -1);
}
