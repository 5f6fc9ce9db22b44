// render.cu — one functor per pixel, run by thrust::for_each on either backend: the naive
// marcher, the BVH traversal (Algorithm 1 of Zellmann, Hellmann and Lang 2019) and the
// brick-sequence marcher (per-ray ordered brick lists, e.g. from Embree). All three share
// ray setup, sampling, classification and compositing (marcher.h), so their images are
// equal bit for bit on one backend.
#include <thrust/copy.h>
#include <thrust/for_each.h>
#include <thrust/iterator/counting_iterator.h>
#include <thrust/reduce.h>
#include <thrust/transform_reduce.h>

#include <type_traits>

#include "bvh/core_impl.h"
#include "bvh/traversal.h"

namespace bvh {
namespace BVH_NS {

// Everything a pixel functor reads; the path (a template parameter, so that each path's
// kernel gets only its own registers and stack) decides how the samples are visited.
template <class T, RenderPath Path>
struct PixelRenderer {
    VoxelGrid<T> grid;
    TFTable tf;
    CameraParams cam;
    VolumeFrame frame;
    float dt, t_stop;  // step; early termination when transmittance <= t_stop
    const Node* nodes;
    int64_t n_nodes;
    BrickGrid bricks;
    const int64_t* seq_offsets;
    const int32_t* seq_bricks;
    Rgba* image;
    int32_t* samples;
    int32_t* nodes_visited;
    int32_t* leaves_visited;

    BVH_HD void operator()(int64_t pix) const {
        RaySegment r = pixel_segment(cam, frame, dt, pix);
        MarchState st = march_start();
        TraversalCounts cnt{0, 0};
        if (r.K > 0) {
            if constexpr (Path == RenderPath::naive) {
                march_range(r, 0, r.K, grid, tf, dt, t_stop, st);
            } else if constexpr (Path == RenderPath::bvh) {
                traverse_bvh(nodes, n_nodes, r, grid, tf, dt, t_stop, st, cnt);
            } else if constexpr (Path == RenderPath::bvh_ordered) {
                if (!traverse_bvh_ordered(nodes, n_nodes, r, grid, tf, dt, t_stop, st, cnt)) cnt.leaves = -1;
            } else {
                for (int64_t q = seq_offsets[pix]; q < seq_offsets[pix + 1] && !st.done; ++q) {
                    float lo[3], hi[3];
                    bricks.box(bricks.coord(seq_bricks[q]), lo, hi);
                    ++cnt.leaves;
                    march_box(r, lo, hi, grid, tf, dt, t_stop, st);
                }
            }
        }
        image[pix] = {st.r, st.g, st.b, opacity(st)};
        samples[pix] = static_cast<int32_t>(st.samples);
        nodes_visited[pix] = cnt.nodes;
        leaves_visited[pix] = cnt.leaves;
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
    static constexpr int kTileW = 8, kTileH = 4;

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

// Ray segment of each pixel, for callers that enumerate bricks themselves.
struct RaySetupFunctor {
    CameraParams cam;
    VolumeFrame frame;
    float dt;
    float* entry;
    float* dir;
    float* length;
    int64_t* count;

    BVH_HD void operator()(int64_t pix) const {
        RaySegment r = pixel_segment(cam, frame, dt, pix);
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

RenderOutput VolumeCore::render(const TransferFunctionData& tfd, const CameraParams& cam, const TreeCore* tree,
                                const BrickSequenceData* seq, const RenderParams& params) {
    Impl& s = *impl;
    int64_t n_pix = static_cast<int64_t>(cam.width) * cam.height;
    DeviceTF tf(tfd, params.step);
    thrust::device_vector<Rgba> image(n_pix);
    thrust::device_vector<int32_t> samples(n_pix), nodes(n_pix), leaves(n_pix);
    thrust::device_vector<int64_t> seq_offsets;
    thrust::device_vector<int32_t> seq_bricks;
    if (params.path == RenderPath::sequence) {
        if (!seq || seq->n_rays != n_pix) throw std::invalid_argument("brick sequence must hold one list per pixel");
        seq_offsets.assign(seq->offsets, seq->offsets + n_pix + 1);
        seq_bricks.assign(seq->bricks, seq->bricks + seq->offsets[n_pix]);
    }
    if ((params.path == RenderPath::bvh || params.path == RenderPath::bvh_ordered) && !tree)
        throw std::invalid_argument("bvh path needs a tree");
    RenderOutput out;
    PhaseTimer timer;
    // Renders with the functor of voxel type T and path P.
    auto run = [&](auto type_tag, auto path_tag) {
        using T = decltype(type_tag);
        constexpr RenderPath P = decltype(path_tag)::value;
        PixelRenderer<T, P> f{s.voxel_grid<T>(), tf.view, cam, s.frame, params.step, 1.0f - params.ert,
                              tree ? raw(tree->impl->nodes) : nullptr, tree ? tree->node_count() : 0, s.grid,
                              raw(seq_offsets), raw(seq_bricks), raw(image), raw(samples), raw(nodes), raw(leaves)};
        timer.start();
#if defined(__CUDACC__)
        using Tiled = TiledPixels<PixelRenderer<T, P>>;
        thrust::for_each(s.async_policy(), thrust::counting_iterator<int64_t>(0),
                         thrust::counting_iterator<int64_t>(Tiled::work_items(cam.width, cam.height)),
                         Tiled{f, cam.width, cam.height, (cam.width + Tiled::kTileW - 1) / Tiled::kTileW});
#else
        double ray_samples = sqrt(double(s.nx) * s.nx + double(s.ny) * s.ny + double(s.nz) * s.nz) / params.step;
        int64_t band = static_cast<int64_t>(kRenderBandSamples / (ray_samples > 1.0 ? ray_samples : 1.0));
        band = band < kRenderBandMinPixels ? kRenderBandMinPixels : band > kRenderBandMaxPixels ? kRenderBandMaxPixels : band;
        for (int64_t begin = 0; begin < n_pix; begin += band) {
            int64_t end = begin + band < n_pix ? begin + band : n_pix;
            thrust::for_each(thrust::device, thrust::counting_iterator<int64_t>(begin),
                             thrust::counting_iterator<int64_t>(end), f);
            if (end < n_pix && params.interrupted && params.interrupted(params.interrupt_ctx)) {
                out.interrupted = true;
                break;
            }
        }
#endif
        out.ms = timer.stop();
    };
    s.with_voxel_type([&](auto tag) {
        switch (params.path) {
            case RenderPath::naive: run(tag, std::integral_constant<RenderPath, RenderPath::naive>{}); break;
            case RenderPath::bvh: run(tag, std::integral_constant<RenderPath, RenderPath::bvh>{}); break;
            case RenderPath::sequence: run(tag, std::integral_constant<RenderPath, RenderPath::sequence>{}); break;
            case RenderPath::bvh_ordered:
                run(tag, std::integral_constant<RenderPath, RenderPath::bvh_ordered>{});
                break;
        }
    });
    out.image.resize(4 * n_pix);
    thrust::copy(image.begin(), image.end(), reinterpret_cast<Rgba*>(out.image.data()));
    out.total_samples = thrust::reduce(s.policy(), samples.begin(), samples.end(), int64_t(0));
    out.total_nodes = thrust::reduce(s.policy(), nodes.begin(), nodes.end(), int64_t(0));
    out.queue_overflows = thrust::transform_reduce(s.policy(), leaves.begin(), leaves.end(), NegativeCount{},
                                                   int64_t(0), thrust::plus<int64_t>());
    out.total_leaves = thrust::reduce(s.policy(), leaves.begin(), leaves.end(), int64_t(0)) + out.queue_overflows;
    out.rays_hit = thrust::transform_reduce(s.policy(), samples.begin(), samples.end(), PositiveCount{},
                                            int64_t(0), thrust::plus<int64_t>());
    if (params.pixel_stats) {
        out.samples.resize(n_pix);
        out.nodes.resize(n_pix);
        out.leaves.resize(n_pix);
        thrust::copy(samples.begin(), samples.end(), out.samples.begin());
        thrust::copy(nodes.begin(), nodes.end(), out.nodes.begin());
        thrust::copy(leaves.begin(), leaves.end(), out.leaves.begin());
    }
    return out;
}

RaySetupOutput VolumeCore::ray_setup(const CameraParams& cam, float step) {
    int64_t n_pix = static_cast<int64_t>(cam.width) * cam.height;
    thrust::device_vector<float> entry(3 * n_pix), dir(3 * n_pix), length(n_pix);
    thrust::device_vector<int64_t> count(n_pix);
    thrust::for_each(thrust::device, thrust::counting_iterator<int64_t>(0), thrust::counting_iterator<int64_t>(n_pix),
                     RaySetupFunctor{cam, impl->frame, step, raw(entry), raw(dir), raw(length), raw(count)});
    RaySetupOutput out;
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
