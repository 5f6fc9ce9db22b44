// render.cu — one functor per pixel, run by thrust::for_each on either backend: the naive
// marcher, the BVH traversal (Algorithm 1 of Zellmann, Hellmann and Lang 2019), the
// brick-sequence marcher (per-ray ordered brick lists, e.g. from Embree) and the cell-grid
// DDA (grid_dda.h). All of them share
// ray setup, sampling, classification and compositing (marcher.h), so their images are
// equal bit for bit on one backend.
#include <thrust/copy.h>
#include <thrust/for_each.h>
#include <thrust/iterator/counting_iterator.h>
#include <thrust/reduce.h>
#include <thrust/transform_reduce.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <stdexcept>
#include <string>
#include <type_traits>

#include "bvh/core_impl.h"
#include "bvh/render/cell_occupancy.h"
#include "bvh/render/grid_dda.h"
#include "bvh/render/path_cost.h"
#include "bvh/render/traversal.h"

namespace bvh {
namespace BVH_NS {

// Everything a pixel functor reads; the path and tree width (template parameters, so that
// each path's kernel gets only its own registers and stack) decide how samples are visited, the
// table (TFTable or PreintegratedTF) how they are classified.
template <class T, RenderPath Path, int Width, class Table>
struct PixelTracer {
    static constexpr RenderPath kPath = Path;
    static constexpr int kWidth = Width;
    Sampler<T, Table> smp;  // voxels, table, step and early-termination transmittance
    CameraParams cam;
    PixelDirection dir;  // pixel_direction(cam, frame)
    VolumeFrame frame;
    const Node* nodes;
    const void* wide;  // WideNode<Width> records when Width > 2
    int64_t n_nodes;
    BrickGrid bricks;
    BrickOccupancy occ;        // the tree's brick occupancy (words null if it has none)
    BrickOccupancy naive_occ;  // the volume's range-mode occupancy for this TF (naive marching)
    const int64_t* seq_offsets;
    const int32_t* seq_bricks;
    const uint8_t* cells;  // RenderPath::grid (grid_dda.h)

    // Marches the ray of pixel `pix`; r, st and cnt receive its segment, state and counts.
    BVH_HD void trace(int64_t pix, RaySegment& r, MarchState& st, TraversalCounts& cnt) const {
        r = pixel_segment(cam, dir, frame, smp.dt, pix);
        st = march_start();
        cnt = {0, 0, 0};
        if (r.K == 0) return;
        if constexpr (Path == RenderPath::naive) {
            march_range(r, 0, r.K, smp, st, VisitEmpty{naive_occ});
        } else if constexpr (Path == RenderPath::bvh && Width == 2) {
            traverse_bvh(nodes, n_nodes, occ, r, smp, st, cnt);
        } else if constexpr (Path == RenderPath::bvh) {
            traverse_wide<T, Width, Table>(static_cast<const WideNode<Width>*>(wide), n_nodes, bricks.B, occ, r, smp,
                                           st, cnt);
        } else if constexpr (Path == RenderPath::bvh_ordered) {
            if (!traverse_bvh_ordered(nodes, n_nodes, r, smp, st, cnt)) cnt.leaves = -1;
        } else if constexpr (Path == RenderPath::grid) {
            traverse_grid(cells, bricks, r, smp, st, cnt);
        } else {
            for (int64_t q = seq_offsets[pix]; q < seq_offsets[pix + 1] && !st.done; ++q) {
                float lo[3], hi[3];
                bricks.box(bricks.coord(seq_bricks[q]), lo, hi);
                ++cnt.tests;
                ++cnt.leaves;
                march_box(r, lo, hi, smp, st);
            }
        }
    }
};

// Per-pixel outputs of a render.
struct PixelOutputs {
    Rgba* image;
    int32_t* samples;
    int32_t* skips;  // jumps over empty bricks inside leaves that hold some
    int32_t* fetches;
    int32_t* tests;
    int32_t* leaves;
    uint8_t* in_volume;  // 1 where the ray's segment enters the volume box
};

// One pixel: trace, then store colour, opacity and counts.
template <class Tracer>
struct PixelRenderer {
    Tracer tracer;
    PixelOutputs out;

    BVH_HD void operator()(int64_t pix) const {
        RaySegment r;
        MarchState st;
        TraversalCounts cnt;
        tracer.trace(pix, r, st, cnt);
        out.image[pix] = {st.r, st.g, st.b, opacity(st)};
        out.samples[pix] = static_cast<int32_t>(st.samples);
        out.skips[pix] = static_cast<int32_t>(st.skips);
        out.fetches[pix] = cnt.fetches;
        out.tests[pix] = cnt.tests;
        out.leaves[pix] = cnt.leaves;
        out.in_volume[pix] = r.K > 0 ? 1 : 0;
    }
};

// Counts of one probe ray (and, summed, of the whole probe): what the tree path did, and the
// samples naive marching takes on the same ray (up to the same early termination sample,
// since both paths composite the same non-zero samples in the same order).
struct ProbeCounts {
    int64_t naive_samples, samples, skips, fetches, tests, leaves, rays;
};

struct ProbeSum {
    BVH_HD ProbeCounts operator()(const ProbeCounts& a, const ProbeCounts& b) const {
        return {a.naive_samples + b.naive_samples,
                a.samples + b.samples,
                a.skips + b.skips,
                a.fetches + b.fetches,
                a.tests + b.tests,
                a.leaves + b.leaves,
                a.rays + b.rays};
    }
};

// The pixel tile one CUDA warp renders (TiledPixels) and the probe traces (ProbeLayout).
constexpr int kWarpTileW = 8, kWarpTileH = 4;

// Where the probe's rays are: tiles of kTileW x kTileH adjacent pixels (the tile a CUDA warp
// renders), one at the centre of each cell of a tiles_x x tiles_y grid over the image.
// Adjacent rays keep a warp's probe rays as coherent as the render's, so the probe takes about
// one warp's share of a render instead of the serialised paths of 32 scattered rays.
struct ProbeLayout {
    static constexpr int kTileW = kWarpTileW, kTileH = kWarpTileH, kTileRays = kTileW * kTileH;
    int cell_w, cell_h, tiles_x, tiles_y;

    // About min(4096, pixels / 64) probe rays (at least one tile), so that the probe costs a
    // few per cent of a render that takes the tree.
    static ProbeLayout of(int width, int height) {
        double pixels = static_cast<double>(width) * height;
        double rays = std::min(4096.0, std::max(16.0, pixels / 64.0));
        int tiles = std::max(1, static_cast<int>(std::round(rays / kTileRays)));
        int cell = static_cast<int>(std::ceil(std::sqrt(pixels / tiles)));
        ProbeLayout l;
        l.cell_w = std::min(std::max(cell, kTileW), std::max(width, kTileW));
        l.tiles_x = std::max(1, width / l.cell_w);
        int rows = std::max(1, tiles / l.tiles_x);
        l.cell_h = std::min(std::max(height / rows, kTileH), std::max(height, kTileH));
        l.tiles_y = std::max(1, height / l.cell_h);
        return l;
    }
    // First pixel column (row) of the tile in cell column tx (row ty).
    BVH_HD int tile_x(int tx) const { return tx * cell_w + (cell_w - kTileW) / 2; }
    BVH_HD int tile_y(int ty) const { return ty * cell_h + (cell_h - kTileH) / 2; }
    // Work items of the probe (kTileRays per tile).
    int64_t items() const { return static_cast<int64_t>(tiles_x) * tiles_y * kTileRays; }
    // Probe rays inside a width x height image (all items unless the image is smaller than a tile).
    int64_t rays(int width, int height) const {
        int64_t cols = 0, rows = 0;
        for (int tx = 0; tx < tiles_x; ++tx) cols += std::min(kTileW, std::max(0, width - tile_x(tx)));
        for (int ty = 0; ty < tiles_y; ++ty) rows += std::min(kTileH, std::max(0, height - tile_y(ty)));
        return cols * rows;
    }
};

// Traces probe ray q: lane q % 32 of tile q / 32 of the probe layout (pixels past the image's
// edge, in images smaller than a tile, count as no ray).
template <class Tracer>
struct ProbeRenderer {
    Tracer tracer;
    ProbeLayout layout;
    int width, height;
    ProbeCounts* out;

    BVH_HD void operator()(int64_t q) const {
        int64_t tile = q / ProbeLayout::kTileRays;
        int lane = static_cast<int>(q % ProbeLayout::kTileRays);
        int tx = static_cast<int>(tile % layout.tiles_x), ty = static_cast<int>(tile / layout.tiles_x);
        int x = layout.tile_x(tx) + lane % ProbeLayout::kTileW;
        int y = layout.tile_y(ty) + lane / ProbeLayout::kTileW;
        if (x >= width || y >= height) {
            out[q] = {0, 0, 0, 0, 0, 0, 0};
            return;
        }
        RaySegment r;
        MarchState st;
        TraversalCounts cnt;
        tracer.trace(static_cast<int64_t>(y) * width + x, r, st, cnt);
        int64_t naive = st.done ? st.k_next : r.K;
        out[q] = {naive, st.samples, st.skips, cnt.fetches, cnt.tests, cnt.leaves, r.K > 0 ? 1 : 0};
    }
};

#if defined(__CUDACC__)
// CUDA tuning of the pixel order: a warp renders an 8x4 tile instead of 32 pixels of one row,
// so its rays stay close together through the volume (coherent voxel fetches and node
// visits). Each pixel is still computed by the same functor, so images do not change.
template <class F>
struct TiledPixels {
    F f;
    int width, height, tiles_x;
    static constexpr int kTileW = kWarpTileW, kTileH = kWarpTileH;

    static int64_t work_items(int width, int height) {
        int64_t tx = (width + kTileW - 1) / kTileW, ty = (height + kTileH - 1) / kTileH;
        return tx * ty * kTileW * kTileH;
    }

    __device__ void operator()(int64_t work) const {
        int64_t tile = work / (kTileW * kTileH);
        int lane = static_cast<int>(work % (kTileW * kTileH));
        int x = static_cast<int>(tile % tiles_x) * kTileW + lane % kTileW;
        int y = static_cast<int>(tile / tiles_x) * kTileH + lane / kTileW;
        if (x < width && y < height) f(static_cast<int64_t>(y) * width + x);
    }
};
#endif

#if defined(__CUDACC__)
// CUDA tuning of occupancy: the render kernel in blocks of kRenderBlock threads, compiled so
// that at least MinBlocks blocks fit on an SM (the register cap that implies: 65536 /
// (MinBlocks * kRenderBlock)). Per pixel it calls the same functor as the CPU.
constexpr int kRenderBlock = 256;

template <int MinBlocks, class F>
__global__ void __launch_bounds__(kRenderBlock, MinBlocks) render_kernel(F f, int64_t n) {
    int64_t i = static_cast<int64_t>(blockIdx.x) * kRenderBlock + threadIdx.x;
    if (i < n) f(i);
}

// Launches render_kernel<MinBlocks> over n work items on the default stream (no wait).
template <int MinBlocks, class F>
void launch_render(const F& f, int64_t n) {
    if (n == 0) return;
    render_kernel<MinBlocks><<<static_cast<unsigned>((n + kRenderBlock - 1) / kRenderBlock), kRenderBlock>>>(f, n);
    cudaError_t err = cudaGetLastError();
    if (err != cudaSuccess) throw std::runtime_error(std::string("render kernel launch: ") + cudaGetErrorString(err));
}

#endif

// Work units (interrupt.h: about one sample each) of one pixel's ray setup.
constexpr double kRaySetupWork = 10.0;

// Ray segment of each pixel, for callers that enumerate bricks themselves.
struct RaySetupFunctor {
    CameraParams cam;
    PixelDirection pixel_dir;  // pixel_direction(cam, frame)
    VolumeFrame frame;
    float dt;
    float* entry;
    float* dir;
    float* length;
    int64_t* count;

    BVH_HD void operator()(int64_t pix) const {
        RaySegment r = pixel_segment(cam, pixel_dir, frame, dt, pix);
        for (int a = 0; a < 3; ++a) {
            entry[3 * pix + a] = r.e[a];
            dir[3 * pix + a] = r.d[a];
        }
        length[pix] = r.K > 0 ? r.L : 0.0f;
        count[pix] = r.K;
    }
};

struct PositiveCount {
    BVH_HD int64_t operator()(int32_t v) const { return v > 0 ? 1 : 0; }
};

struct NegativeCount {
    BVH_HD int64_t operator()(int32_t v) const { return v < 0 ? 1 : 0; }
};

// Refuses a render whose inputs do not fit its path: a pre-integrated table too long, a brick
// sequence without one list per pixel, a tree path without a tree, a grid of other bricks, an
// ordered traversal of a wide tree.
static void check_render_inputs(const TransferFunctionData& tfd, const TreeCore* tree, const BrickSequenceData* seq,
                                const RenderParams& params, const DeviceVolume& s, int64_t n_pix) {
    if (params.classification == SampleClassification::preintegrated &&
        static_cast<int>(tfd.table.size()) > kMaxSegmentTableEntries)
        throw std::invalid_argument("pre-integration takes transfer functions of at most " +
                                    std::to_string(kMaxSegmentTableEntries) + " entries");
    if (params.path == RenderPath::sequence && (!seq || seq->n_rays != n_pix))
        throw std::invalid_argument("brick sequence must hold one list per pixel");
    bool needs_tree = params.path == RenderPath::bvh || params.path == RenderPath::bvh_ordered ||
                      params.path == RenderPath::automatic;
    if (needs_tree && !tree) throw std::invalid_argument("bvh path needs a tree");
    if (params.path == RenderPath::grid && (!params.grid || params.grid->cell_count() != s.grid.count()))
        throw std::invalid_argument("grid path needs a cell grid of this volume's bricks");
    if (params.path == RenderPath::bvh_ordered && tree && tree->width() != 2)
        throw std::invalid_argument("the ordered traversal takes binary trees only");
}

// What the tracers read of a tree (none: nullptr, width 2): its width, its wide nodes (4- and
// 8-wide trees) and their count, and its brick occupancy (none: words nullptr).
struct TreeView {
    int width = 2;               // 2, 4 or 8
    const void* wide = nullptr;  // WideNode4 or WideNode8 array, or nullptr for a binary tree
    int64_t n_nodes = 0;         // binary or wide nodes
    BrickOccupancy occ;          // the tree's brick occupancy over this volume's bricks

    // The view of `tree` (or nullptr) over the bricks of `s`; refuses an occupancy of other bricks.
    static TreeView of(const TreeCore* tree, const DeviceVolume& s) {
        TreeView v;
        v.width = tree ? tree->width() : 2;
        v.n_nodes = tree ? tree->node_count() : 0;
        if (tree && v.width == 4) {
            v.wide = raw(tree->impl->wide4);
            v.n_nodes = tree->wide_count();
        } else if (tree && v.width == 8) {
            v.wide = raw(tree->impl->wide8);
            v.n_nodes = tree->wide_count();
        }
        v.occ = BrickOccupancy{nullptr, s.grid.bnx, s.grid.bny, s.grid.bnz, log2_pow2(s.grid.B)};
        if (tree && !tree->impl->occupancy.empty()) {
            if (static_cast<int64_t>(tree->impl->occupancy.size()) != occupancy_words(s.grid.count()))
                throw std::invalid_argument("the tree's brick occupancy does not match this volume's bricks");
            v.occ.words = raw(tree->impl->occupancy);
        }
        return v;
    }
};

// Calls f(width tag) with a tree width of 2, 4 or 8 as a compile-time constant.
template <class F>
void with_width(int width, F&& f) {
    if (width == 4)
        f(std::integral_constant<int, 4>{});
    else if (width == 8)
        f(std::integral_constant<int, 8>{});
    else
        f(std::integral_constant<int, 2>{});
}

// Renders every pixel with tracer `tr` into `po`: on CUDA one launch over the tiled pixels with the
// path's occupancy; on the CPU bands of pixels (about kRenderBandSamples samples each), checking
// for an interrupt between them.
template <class Tracer>
void draw_pixels(const Tracer& tr, const PixelOutputs& po, const CameraParams& cam, const DeviceVolume& s, float step) {
    PixelRenderer<Tracer> f{tr, po};
    int64_t n_pix = static_cast<int64_t>(cam.width) * cam.height;
#if defined(__CUDACC__)
    (void)s;
    (void)step;
    (void)n_pix;
    using Tiled = TiledPixels<decltype(f)>;
    Tiled tiled{f, cam.width, cam.height, (cam.width + Tiled::kTileW - 1) / Tiled::kTileW};
    int64_t items = Tiled::work_items(cam.width, cam.height);
    if constexpr (Tracer::kPath == RenderPath::naive) {
        launch_render<4>(tiled, items);  // 64 registers, 50 % occupancy, as under thrust::for_each
    } else if constexpr (Tracer::kPath == RenderPath::bvh && Tracer::kWidth == 2) {
        // 3 blocks per SM (at most 85 registers, 37.5 % occupancy): faster than 2 (128 registers,
        // no spills) on every shape at 1024^3 on an H200 (run 4, da8aaba, reports/gpu_notes.md:
        // binary 10.14 against 11.41 ms, merged 9.40 against 10.54).
        launch_render<3>(tiled, items);
    } else {
        launch_render<2>(tiled, items);
    }
#else
    double ray_samples = sqrt(double(s.nx) * s.nx + double(s.ny) * s.ny + double(s.nz) * s.nz) / step;
    int64_t band = static_cast<int64_t>(kRenderBandSamples / (ray_samples > 1.0 ? ray_samples : 1.0));
    band = band < kRenderBandMinPixels   ? kRenderBandMinPixels
           : band > kRenderBandMaxPixels ? kRenderBandMaxPixels
                                         : band;
    for (int64_t begin = 0; begin < n_pix; begin += band) {
        int64_t end = begin + band < n_pix ? begin + band : n_pix;
#pragma omp parallel for schedule(dynamic, kRenderChunkPixels)
        for (int64_t pix = begin; pix < end; ++pix) f(pix);
        if (end < n_pix) check_interrupt();
    }
#endif
}

// The automatic path's probe and choice: traces the probe layout's rays with the BVH tracer of a
// tree of width `width`, sums their counts and prices both paths (path_cost.h); records the probe's
// rays, counts, costs and time (since `timer` started, less the cell map's) in `out`, and returns
// whether the BVH path costs no more than naive marching.
template <class Tracer>
bool probe_prefers_bvh(ScratchPolicies& policies, const Tracer& bvh_tracer, const CameraParams& cam, int width,
                       PhaseTimer& timer, RenderOutput& out) {
    ProbeLayout layout = ProbeLayout::of(cam.width, cam.height);
    int64_t n_probe = layout.items();
    thrust::device_vector<ProbeCounts> probe(n_probe);
    thrust::for_each(policies.async_policy(), thrust::counting_iterator<int64_t>(0),
                     thrust::counting_iterator<int64_t>(n_probe),
                     ProbeRenderer<Tracer>{bvh_tracer, layout, cam.width, cam.height, raw(probe)});
    ProbeCounts sum =
        thrust::reduce(policies.policy(), probe.begin(), probe.end(), ProbeCounts{0, 0, 0, 0, 0, 0, 0}, ProbeSum{});
    PathCost cost = path_cost(width);
    double rays = static_cast<double>(std::max<int64_t>(sum.rays, 1));
    out.probe_rays = layout.rays(cam.width, cam.height);
    int64_t counts[7] = {sum.naive_samples, sum.samples, sum.skips, sum.fetches, sum.tests, sum.leaves, sum.rays};
    std::copy(counts, counts + 7, out.probe_counts);
    out.cost_naive = cost.naive(sum.naive_samples, sum.samples) / rays;
    out.cost_bvh = cost.bvh(sum.samples, sum.skips, sum.fetches, sum.tests, sum.leaves) / rays;
    out.probe_ms = timer.stop() - out.cell_map_ms;
    return out.cost_bvh <= out.cost_naive;
}

// Draws the image along `path` with tracers tracer(type tag, path tag, width tag) and draw(tracer),
// the tree's width `width` chosen at compile time; the automatic path probes first
// (probe_prefers_bvh) and records the path it took in out.path. Before a naive draw, ensure_naive()
// makes the naive marcher's brick occupancy.
template <class Tag, class MakeTracer, class Draw, class EnsureNaive>
void draw_path(RenderPath path, Tag tag, int width, const MakeTracer& tracer, const Draw& draw,
               const EnsureNaive& ensure_naive, ScratchPolicies& policies, const CameraParams& cam, PhaseTimer& timer,
               RenderOutput& out) {
    using W2 = std::integral_constant<int, 2>;
    using NaiveTag = std::integral_constant<RenderPath, RenderPath::naive>;
    using BvhTag = std::integral_constant<RenderPath, RenderPath::bvh>;
    switch (path) {
        case RenderPath::naive:
            ensure_naive();
            draw(tracer(tag, NaiveTag{}, W2{}));
            break;
        case RenderPath::bvh:
            with_width(width, [&](auto w) { draw(tracer(tag, BvhTag{}, w)); });
            break;
        case RenderPath::sequence:
            draw(tracer(tag, std::integral_constant<RenderPath, RenderPath::sequence>{}, W2{}));
            break;
        case RenderPath::bvh_ordered:
            draw(tracer(tag, std::integral_constant<RenderPath, RenderPath::bvh_ordered>{}, W2{}));
            break;
        case RenderPath::grid:
            draw(tracer(tag, std::integral_constant<RenderPath, RenderPath::grid>{}, W2{}));
            break;
        case RenderPath::automatic:
            with_width(width, [&](auto w) {
                auto bvh_tracer = tracer(tag, BvhTag{}, w);
                if (probe_prefers_bvh(policies, bvh_tracer, cam, decltype(w)::value, timer, out)) {
                    out.path = RenderPath::bvh;
                    draw(bvh_tracer);
                } else {
                    out.path = RenderPath::naive;
                    ensure_naive();
                    draw(tracer(tag, NaiveTag{}, W2{}));
                }
            });
            break;
    }
}

// The per-pixel image and work counters of one render, by reference.
struct PixelVectors {
    thrust::device_vector<Rgba>& image;
    thrust::device_vector<int32_t>&samples, &skips, &fetches, &tests, &leaves;
    thrust::device_vector<uint8_t>& in_volume;
};

// Copies the image to `out` and reduces the per-pixel counters to its totals (and, with
// pixel_stats, copies the samples, fetches, box tests and leaves of every pixel).
static void reduce_counters(ScratchPolicies& policies, PixelVectors px, bool pixel_stats, RenderOutput& out) {
    int64_t n_pix = static_cast<int64_t>(px.image.size());
    out.image.resize(4 * n_pix);
    thrust::copy(px.image.begin(), px.image.end(), reinterpret_cast<Rgba*>(out.image.data()));
    out.total_samples = thrust::reduce(policies.policy(), px.samples.begin(), px.samples.end(), int64_t(0));
    out.total_skips = thrust::reduce(policies.policy(), px.skips.begin(), px.skips.end(), int64_t(0));
    out.total_fetches = thrust::reduce(policies.policy(), px.fetches.begin(), px.fetches.end(), int64_t(0));
    out.total_box_tests = thrust::reduce(policies.policy(), px.tests.begin(), px.tests.end(), int64_t(0));
    out.queue_overflows = thrust::transform_reduce(policies.policy(), px.leaves.begin(), px.leaves.end(),
                                                   NegativeCount{}, int64_t(0), thrust::plus<int64_t>());
    out.total_leaves =
        thrust::reduce(policies.policy(), px.leaves.begin(), px.leaves.end(), int64_t(0)) + out.queue_overflows;
    out.rays_hit = thrust::transform_reduce(policies.policy(), px.samples.begin(), px.samples.end(), PositiveCount{},
                                            int64_t(0), thrust::plus<int64_t>());
    out.rays_in_volume = thrust::reduce(policies.policy(), px.in_volume.begin(), px.in_volume.end(), int64_t(0));
    if (pixel_stats) {
        std::pair<thrust::device_vector<int32_t>*, std::vector<int32_t>*> copies[] = {{&px.samples, &out.samples},
                                                                                      {&px.fetches, &out.fetches},
                                                                                      {&px.tests, &out.box_tests},
                                                                                      {&px.leaves, &out.leaves}};
        for (auto& c : copies) {
            c.second->resize(n_pix);
            thrust::copy(c.first->begin(), c.first->end(), c.second->begin());
        }
    }
}

RenderOutput VolumeCore::render(const TransferFunctionData& tfd, const CameraParams& cam, const TreeCore* tree,
                                const BrickSequenceData* seq, const RenderParams& params) {
    const DeviceVolume& s = impl->volume;  // the renderer keeps no state of its own
    ScratchPolicies& policies = *impl;
    int64_t n_pix = static_cast<int64_t>(cam.width) * cam.height;
    check_render_inputs(tfd, tree, seq, params, s, n_pix);
    DeviceTF tf(tfd, params.step);
    bool preintegrated = params.classification == SampleClassification::preintegrated;
    thrust::device_vector<Rgba> image(n_pix);
    thrust::device_vector<int32_t> samples(n_pix), skips(n_pix), fetches(n_pix), tests(n_pix), leaves(n_pix);
    thrust::device_vector<uint8_t> in_volume(n_pix);
    thrust::device_vector<int64_t> seq_offsets;
    thrust::device_vector<int32_t> seq_bricks;
    if (params.path == RenderPath::sequence) {
        seq_offsets.assign(seq->offsets, seq->offsets + n_pix + 1);
        seq_bricks.assign(seq->bricks, seq->bricks + seq->offsets[n_pix]);
    }
    const TreeView view = TreeView::of(tree, s);
    const BrickOccupancy& occ = view.occ;
    RenderOutput out;
    out.width = cam.width;
    out.height = cam.height;
    out.path = params.path;
    // The naive marcher's brick test: the range-mode classification of the volume's bricks for this
    // TF, made when a naive render is drawn (one range query per brick, part of its time) and kept
    // with the cell map for the next render with the same TF and step (state/render_maps.h).
    RenderMapsCache& maps = impl->render_maps;
    maps.key_to(tfd, params.step);
    BrickOccupancy naive_occ = occ;
    naive_occ.words = maps.brick_words.empty() ? nullptr : raw(maps.brick_words);
    auto classify_for_naive = [&]() { naive_occ = maps.naive_occupancy(s, tf.view, policies, occ); };
    // The segment table of a pre-integrated render (built when the TF or step changed).
    SegmentTable segments{nullptr, 0, {-1.0f, -1.0f}};
    if (preintegrated) segments = impl->segment_table.table_for(tfd, params.step, out.preintegration_ms);
    // CPU only: the cell map of the samples' per-cell test (cell_occupancy.h), for a uint8 volume
    // under a table that clears its low values, filled for the bricks the range-mode classification
    // keeps (part of the render's time where it is filled, kept for the next render with the same
    // TF and step; under pre-integration the other bricks' cells are opened); every path samples
    // through it.
    CellMap cell_map;
    auto map_cells = [&](auto type_tag) {
#if !defined(__CUDACC__)
        if constexpr (std::is_same<decltype(type_tag), uint8_t>::value) {
            // Under pre-integration a clear cell's samples must lie at most at the segment table's
            // clear_through (SegmentClassification::skips_clear), at most the point table's.
            TFTable clears = tf.view;
            if (preintegrated) clears.clear_through = min_of(clears.clear_through, segments.clear.clear_through);
            int limit = uint8_clear_limit(clears);
            if (!params.cell_map || limit < 0) return;
            double voxels = double(s.nx) * s.ny * s.nz;
            double diagonal = sqrt(double(s.nx) * s.nx + double(s.ny) * s.ny + double(s.nz) * s.nz);
            if (static_cast<double>(n_pix) * diagonal / params.step < kCellMapMinSamplesPerVoxel * voxels) return;
            if (!naive_occ.words) classify_for_naive();
            cell_map = maps.cell_map(s, naive_occ, limit, preintegrated, policies, out.cell_map_ms);
            out.cell_map = true;
        }
#else
        (void)type_tag;
#endif
    };
    PixelOutputs po{raw(image), raw(samples), raw(skips), raw(fetches), raw(tests), raw(leaves), raw(in_volume)};
    // Tracer of voxel type T, path P, tree width W and classification table `table`.
    auto tracer_of = [&](auto type_tag, auto path_tag, auto width_tag, auto table) {
        using T = decltype(type_tag);
        constexpr RenderPath P = decltype(path_tag)::value;
        constexpr int W = decltype(width_tag)::value;
        VoxelGrid<T> grid = s.voxel_grid<T>();
        grid.cell_map = cell_map;
        return PixelTracer<T, P, W, decltype(table)>{{grid, table, params.step, 1.0f - params.ert},
                                                     cam,
                                                     pixel_direction(cam, s.frame),
                                                     s.frame,
                                                     tree ? raw(tree->impl->nodes) : nullptr,
                                                     view.wide,
                                                     view.n_nodes,
                                                     s.grid,
                                                     occ,
                                                     naive_occ,
                                                     raw(seq_offsets),
                                                     raw(seq_bricks),
                                                     params.grid ? raw(params.grid->impl->cells) : nullptr};
    };
    // Renders every pixel with `tr`.
    auto draw = [&](auto tr) { draw_pixels(tr, po, cam, s, params.step); };
    PhaseTimer timer;
    // Renders with voxel type tag `tag` and classification table `table` (the point table, or it and
    // the segment table).
    auto render_with = [&](auto tag, auto table) {
        map_cells(tag);
        auto tracer = [&](auto type_tag, auto path_tag, auto width_tag) {
            return tracer_of(type_tag, path_tag, width_tag, table);
        };
        auto ensure_naive = [&] {
            if (!naive_occ.words) classify_for_naive();
        };
        draw_path(params.path, tag, view.width, tracer, draw, ensure_naive, policies, cam, timer, out);
    };
    timer.start();
    s.with_voxel_type([&](auto tag) {
        if (preintegrated)
            render_with(tag, PreintegratedTF{tf.view, segments});
        else
            render_with(tag, tf.view);
    });
    out.ms = timer.stop();
    reduce_counters(policies, {image, samples, skips, fetches, tests, leaves, in_volume}, params.pixel_stats, out);
    return out;
}

RaySetupOutput VolumeCore::ray_setup(const CameraParams& cam, float step) {
    int64_t n_pix = static_cast<int64_t>(cam.width) * cam.height;
    thrust::device_vector<float> entry(3 * n_pix), dir(3 * n_pix), length(n_pix);
    thrust::device_vector<int64_t> count(n_pix);
    const VolumeFrame& frame = impl->volume.frame;
    RaySetupFunctor setup{cam, pixel_direction(cam, frame), frame, step, raw(entry), raw(dir), raw(length), raw(count)};
    run_banded(n_pix, interrupt_band(kRaySetupWork), [&](int64_t begin, int64_t end) {
        thrust::for_each(thrust::device, thrust::counting_iterator<int64_t>(begin),
                         thrust::counting_iterator<int64_t>(end), setup);
    });
    RaySetupOutput out;
    out.width = cam.width;
    out.height = cam.height;
    out.entry.resize(3 * n_pix);
    out.dir.resize(3 * n_pix);
    out.length.resize(n_pix);
    out.samples.resize(n_pix);
    thrust::copy(entry.begin(), entry.end(), out.entry.begin());
    thrust::copy(dir.begin(), dir.end(), out.dir.begin());
    thrust::copy(length.begin(), length.end(), out.length.begin());
    thrust::copy(count.begin(), count.end(), out.samples.begin());
    return out;
}

}  // namespace BVH_NS
}  // namespace bvh
