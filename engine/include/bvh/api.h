// api.h — the engine's C++ interface between the nanobind bindings (host compiler) and the
// pipeline (.cu sources compiled by nvcc for CUDA or by the host compiler for Thrust/OpenMP).
// No Thrust type appears here, so the bindings never see device code.
#pragma once

#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "bvh/core/camera.h"
#include "bvh/core/ray.h"
#include "bvh/core/records.h"
#include "bvh/interrupt.h"

namespace bvh {
namespace BVH_NS {

enum class VoxelType : int { u8 = 0, u16 = 1, f32 = 2 };
constexpr int kVoxelTypeCount = 3;
enum class ClassifyMode : int { paper = 0, vote = 1, range = 2 };
constexpr int kClassifyModeCount = 3;
enum class RefitMode : int { bottom_up = 0, walk_to_root = 1 };
constexpr int kRefitModeCount = 2;
// Which implementation classifies (vote/paper): the fastest that applies, the per-brick
// reference functors (on both backends), the uint8 run functions (byte_runs.h) or the CPU
// slab streams (cpu_classify.h; cpu backend). A path that does not apply falls back to
// per_brick; `fastest` without runs or slabs takes, on CUDA, one thread per trilinear cell
// (vote) or voxel (paper), on the CPU the per-brick functors.
enum class ClassifyPath : int { fastest = 0, per_brick = 1, runs = 2, slabs = 3 };
constexpr int kClassifyPathCount = 4;
// Render paths. `bvh` takes the tree's own traversal (binary or wide); `automatic` renders a
// probe of the image with the tree first and then takes naive or bvh, whichever the cost
// model (path_cost.h) predicts faster. `grid` marches the non-empty bricks of a cell grid
// (grid_dda.h) by a 3-D DDA, with distance-field jumps where the grid has them.
enum class RenderPath : int { naive = 0, bvh = 1, sequence = 2, bvh_ordered = 3, automatic = 4, grid = 5 };
constexpr int kRenderPathCount = 6;
// How a render classifies: each sample through the opacity-corrected table (`point`), or each
// segment between consecutive samples through the pre-integrated 2-D table (preintegration.h).
enum class SampleClassification : int { point = 0, preintegrated = 1 };
constexpr int kSampleClassificationCount = 2;

// Leaves of a built tree: one per brick; merged over subtrees that fill their box (or
// min_fill of it); or merged where the cost model predicts marching the subtree's box cheaper
// than traversing it (a SAH-style bottom-up decision, shape.h).
enum class LeafShape : int { brick = 0, merged = 1, cost = 2 };

// Weights of cost leaves (shape.h), in units of one interpolated naive sample: entering a leaf,
// fetching and testing one child box, one jump over an empty brick inside a leaf. A build given
// none takes this backend's render cost model (default_leaf_costs(), path_cost.h), which differs
// between backends by design; given weights build the same tree on both backends.
struct LeafCosts {
    double leaf = 0.0;
    double node = 0.0;
    double skip = 0.0;

    bool operator==(const LeafCosts& o) const { return leaf == o.leaf && node == o.node && skip == o.skip; }
};

// Tree shape options of build_lbvh (shape.h). The default is the paper's tree: binary, one
// brick per leaf, Karras node layout (no shaping pass).
struct ShapeOptions {
    LeafShape leaves = LeafShape::brick;
    double min_fill = 1.0;     // merged leaves: least share of the box the subtree's bricks fill
    int width = 2;             // 2 (binary), 4 or 8 children per node
    bool given_costs = false;  // cost leaves: weigh by `costs` instead of this backend's default
    LeafCosts costs;

    bool operator==(const ShapeOptions& o) const {
        return leaves == o.leaves && min_fill == o.min_fill && width == o.width && given_costs == o.given_costs &&
               (!given_costs || costs == o.costs);
    }
    // True when the build runs the shaping pass (anything but the default).
    bool shaped() const { return leaves != LeafShape::brick || width != 2; }
    // True when leaves may hold empty bricks (the tree then keeps a brick occupancy bitmap).
    bool sparse_leaves() const { return leaves == LeafShape::cost || (leaves == LeafShape::merged && min_fill < 1.0); }
};

// Phase name -> milliseconds, in pipeline order.
using PhaseTimes = std::vector<std::pair<std::string, double>>;

// The phases each builder reports, in pipeline order (bindings export them; Python reads them
// from there). A build_lbvh that checks the rebuild cache appends "cache_check".
inline constexpr const char* kLbvhPhases[] = {"classify", "compact", "morton", "sort",
                                              "split",    "refit",   "shape",  "world"};
inline constexpr const char* kPlocPhases[] = {"classify", "compact", "morton", "sort", "cluster"};
inline constexpr const char* kGridPhases[] = {"classify", "cells", "distance"};

// Brick edge lengths a volume may use, and children per node a built tree may have.
inline constexpr int kBrickSizes[] = {4, 8, 16, 32};
inline constexpr int kTreeWidths[] = {2, 4, 8};

// Limits of the engine's arguments, checked at the bindings (bindings/checks.h) and, naming the
// field, in Python (which reads them from here). Volume: voxels per axis (brick ids stay int32
// at brick size 4 ... 32 and voxel offsets int64), spacing and origin ranges, and the least
// spacing relative to |origin| (2^-32: world positions keep 20 bits below a voxel in double).
constexpr int kMaxVolumeSide = (1 << 30) / 32;
constexpr double kMinSpacing = 1e-30, kMaxSpacing = 1e30, kMaxAbsOrigin = 1e30;
constexpr double kMinSpacingPerOrigin = 1.0 / 4294967296.0;
// Render: samples on one ray through the volume box (int32 counters) and in one image (about
// 3 hours of a two-core CPU: larger requests are refused, not run); camera eye and image extent
// within kMaxCameraDiagonals volume diagonals of the volume centre.
constexpr double kMaxSamplesPerRay = 2147483647.0;
constexpr double kMaxImageSamples = 1099511627776.0;  // 2^40
constexpr double kMaxCameraDiagonals = 1e6;
// PLOC: the largest search radius (a round costs up to 2 x radius distance tests per cluster).
constexpr int kMaxPlocRadius = 1024;

// Host copy of a transfer function: raw table (alpha per voxel of distance) and domain.
struct TransferFunctionData {
    std::vector<Rgba> table;
    float lo = 0.0f, hi = 1.0f;
};

// True if raw tables a and b hold equal entries (what the per-TF caches of a volume compare).
inline bool same_entries(const std::vector<Rgba>& a, const std::vector<Rgba>& b) {
    if (a.size() != b.size()) return false;
    for (size_t q = 0; q < a.size(); ++q) {
        if (a[q].r != b[q].r || a[q].g != b[q].g || a[q].b != b[q].b || a[q].a != b[q].a) return false;
    }
    return true;
}

// A BVH held by one backend: nodes, prims, world-space boxes and the brick ids it indexes.
class TreeCore {
public:
    TreeCore();
    ~TreeCore();
    // Uploads a tree given on the host (used for imported trees and for backend transfers).
    static std::shared_ptr<TreeCore> from_host(const Node* nodes, int64_t n_nodes, const int32_t* prims,
                                               int64_t n_prims, const int32_t* brick_ids, int64_t n_bricks);
    int64_t node_count() const;
    int64_t prim_count() const;
    int64_t brick_count() const;
    void copy_nodes(Node* out) const;
    void copy_prims(int32_t* out) const;
    void copy_brick_ids(int32_t* out) const;
    // World boxes (6 floats per node) exist for trees built by build_lbvh.
    bool has_world_boxes() const;
    void copy_world_boxes(float* out) const;
    // Children per node of the traversed tree: 2 (the binary nodes), 4 or 8 (wide nodes,
    // alongside the binary tree they were collapsed from).
    int width() const;
    int64_t wide_count() const;
    // Raw wide records: WideNode<width> bytes (wide_count() records) and W WideLeaf per node.
    void copy_wide(void* out) const;
    void copy_wide_leaves(WideLeaf* out) const;
    // Uploads wide nodes for an existing binary tree (width 4 or 8; for backend transfers).
    void set_wide(int width, const void* records, const WideLeaf* leaves, int64_t count);
    // Brick occupancy bitmap (brick_occupancy.h) of trees whose leaves hold empty bricks: words
    // (0: none), their host copy, and an upload (for backend transfers and imported trees).
    int64_t occupancy_words() const;
    void copy_occupancy(uint32_t* out) const;
    void set_occupancy(const uint32_t* words, int64_t count);

    struct Impl;
    std::unique_ptr<Impl> impl;
};

// Result of build_lbvh.
struct BuildOutput {
    std::shared_ptr<TreeCore> tree;
    PhaseTimes times;
    bool cached = false;  // the classification equalled the previous one (same shape): tree reused
    int64_t bricks_total = 0;
    int64_t bricks_nonempty = 0;
    int key_bits = 30;  // Morton code width used
};

// A cell grid held by one backend (grid_dda.h): one byte per brick, 0 for a non-empty brick,
// else the radius of the empty cube around it (1 everywhere for the plain macrocell grid).
class GridCore {
public:
    GridCore();
    ~GridCore();
    int64_t cell_count() const;
    int max_radius() const;
    void copy_cells(uint8_t* out) const;

    struct Impl;
    std::unique_ptr<Impl> impl;
};

// Result of build_grid: the grid, phase times (classify, cells, distance) and counts.
struct GridBuildOutput {
    std::shared_ptr<GridCore> grid;
    PhaseTimes times;
    int64_t bricks_total = 0;
    int64_t bricks_nonempty = 0;
};

// Per-ray ordered brick lists (CSR), brick ids are linear brick indices.
struct BrickSequenceData {
    const int64_t* offsets = nullptr;  // rays + 1 entries
    const int32_t* bricks = nullptr;   // offsets[rays] entries
    int64_t n_rays = 0;
};

// Render options.
struct RenderParams {
    RenderPath path = RenderPath::naive;
    float step = 0.5f;  // sample spacing in voxels
    float ert = 2.0f;   // early termination threshold (> 1: off)
    bool pixel_stats = false;
    bool cell_map = true;            // cpu: skip clear cells' samples uninterpolated (cell_occupancy.h); same image
    const GridCore* grid = nullptr;  // RenderPath::grid
    SampleClassification classification = SampleClassification::point;
};

// A cpu render runs in bands of pixels (one OpenMP region each) and polls for interruption
// between them (interrupt.h): a band holds about kRenderBandSamples samples at the full ray
// length through the volume, clamped to [kRenderBandMinPixels, kRenderBandMaxPixels].
constexpr double kRenderBandSamples = kInterruptBandWork;
constexpr int64_t kRenderBandMinPixels = int64_t(1) << 10;
constexpr int64_t kRenderBandMaxPixels = int64_t(1) << 20;
// Within a band the threads take chunks of this many consecutive pixels as they finish the last
// (a dynamic schedule): the work per pixel is uneven, and a static split of a 256^2 n-body 256^3
// image gave one of two threads 63 % of the BVH path's samples.
constexpr int64_t kRenderChunkPixels = 64;

// Rendered image, its time and traversal statistics.
struct RenderOutput {
    int width = 0, height = 0;                                 // image size W, H (the camera's)
    std::vector<float> image;                                  // H*W*4 RGBA
    std::vector<int32_t> samples, fetches, box_tests, leaves;  // per pixel, when asked for
    int64_t total_samples = 0, total_fetches = 0, total_box_tests = 0, total_leaves = 0;
    int64_t total_skips = 0;              // jumps over empty bricks inside leaves (brick_occupancy.h)
    int64_t rays_hit = 0;                 // rays that took at least one sample
    int64_t rays_in_volume = 0;           // rays whose segment enters the volume box
    int64_t queue_overflows = 0;          // rays whose ordered traversal ran out of queue
    RenderPath path = RenderPath::naive;  // the path that rendered the image
    // `automatic` only: probe rays, the predicted cost of each path (cost units per probe
    // ray, path_cost.h) and the probe's share of the render time.
    int64_t probe_rays = 0;
    double cost_naive = 0.0, cost_bvh = 0.0, probe_ms = 0.0;
    // `automatic` only: the probe's summed counts (naive samples, tree samples, jumps over empty
    // bricks inside leaves, fetches, box tests, leaves, rays entering the volume), from which any
    // cost weights can be judged.
    int64_t probe_counts[7] = {0, 0, 0, 0, 0, 0, 0};
    double ms = 0.0;
    bool cell_map = false;     // cpu: the samples went through a cell map (cell_occupancy.h)
    double cell_map_ms = 0.0;  // its fill time (part of ms, not of probe_ms; 0 when the kept map was used)
    // Pre-integrated renders: time to build and upload the segment table (0 when reused), not in ms.
    double preintegration_ms = 0.0;
};

// Voxel-space ray segments of every pixel.
struct RaySetupOutput {
    int width = 0, height = 0;      // image size W, H (the camera's)
    std::vector<float> entry, dir;  // H*W*3
    std::vector<float> length;      // H*W
    std::vector<int64_t> samples;   // H*W
};

// A volume resident on one backend: voxels, brick grid, per-brick value ranges, the
// rebuild cache.
class VolumeCore {
public:
    VolumeCore(const void* data, VoxelType type, int nx, int ny, int nz, int brick_size, const double origin[3],
               const double spacing[3]);
    ~VolumeCore();

    int brick_dims(int axis) const;
    int64_t brick_count() const;
    double upload_ms() const;
    double ranges_ms() const;
    void copy_brick_ranges(BrickRange* out) const;
    // Placement and size of the volume (what camera and step checks measure against).
    const VolumeFrame& frame() const;

    // Non-empty brick linear ids (ascending) and the classification time, by the given path.
    std::vector<int32_t> classify(const TransferFunctionData& tf, ClassifyMode mode, double* ms,
                                  ClassifyPath path = ClassifyPath::fastest);
    BuildOutput build_lbvh(const TransferFunctionData& tf, ClassifyMode mode, RefitMode refit, bool use_cache,
                           const ShapeOptions& shape = {});
    // Forgets the trees kept for rebuilds and the render maps kept for the last TF and step.
    void clear_cache();
    // Classifies and builds a PLOC tree (ploc.h) with the given search radius; no cache, no
    // world boxes; phases classify, compact, morton, sort, cluster.
    BuildOutput build_ploc(const TransferFunctionData& tf, ClassifyMode mode, int radius);
    // Classifies and builds a cell grid: max_radius 1 is the plain macrocell grid, larger
    // values the Chebyshev distance field capped there (at most kMaxGridRadius).
    GridBuildOutput build_grid(const TransferFunctionData& tf, ClassifyMode mode, int max_radius);
    RenderOutput render(const TransferFunctionData& tf, const CameraParams& cam, const TreeCore* tree,
                        const BrickSequenceData* seq, const RenderParams& params);
    RaySetupOutput ray_setup(const CameraParams& cam, float step);

    struct Impl;
    std::unique_ptr<Impl> impl;
};

// This backend's cost-leaf weights (its binary weights of path_cost.h): what a cost-leaf build
// that is given none weighs by.
LeafCosts default_leaf_costs();

// Single pipeline stages on this backend, for tests against Python references:
// Morton codes of brick coordinates (x,y,z triples) with 30 or 63 bits.
std::vector<uint64_t> morton_codes(const int32_t* xyz, int64_t n, int bits);
// Karras hierarchy over n sorted unique keys: child links and parents of all 2n-1 nodes.
void karras_links(const uint64_t* keys, int64_t n, int bits, std::vector<int32_t>& left, std::vector<int32_t>& right,
                  std::vector<int32_t>& parent);
// Cell bytes of build_grid from classification flags (bnx*bny*bnz bytes, x fastest, non-zero
// = non-empty) and max_radius; per_brick runs ChebyshevPass brick by brick (the CUDA schedule)
// instead of this backend's own, so that tests can hold either schedule to the other.
std::vector<uint8_t> grid_cells(const uint8_t* flags, int bnx, int bny, int bnz, int max_radius, bool per_brick);

// Reference speeds measured in the same run as the targets (median of `repeats`, after a
// warm-up): device-to-device copy bandwidth in GB/s (bytes read + written), and the time of
// a bare radix sort of n 32-bit key/value pairs in ms.
double copy_bandwidth_gbs(int64_t bytes, int repeats);
double sort_pairs_ms(int64_t n, int repeats);

// Devices this backend can run on (cpu: 1; cuda: CUDA device count, 0 without a GPU).
int device_count();
// Human-readable name of the device in use.
std::string device_name();
// Worker threads (cpu: OpenMP threads; cuda: 0).
int thread_count();
// Sets the OpenMP threads of later cpu-backend calls from this thread (no-op on cuda).
void set_thread_count(int n);
// Test hook: sets the item count from which the cpu backend's build primitives (compaction,
// radix sort, split, refit) run in parallel, and returns the previous one (cuda: no-op, 0).
int64_t set_parallel_min_items(int64_t n);

}  // namespace BVH_NS
}  // namespace bvh
