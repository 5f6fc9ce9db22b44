// segment_table.h — the pre-integrated table (preintegration.h) of the last transfer function
// and step a pre-integrated render asked for: built on the host in float64 (one source for both
// backends) and uploaded when either changed, kept otherwise. Included only from .cu files.
#pragma once

#include <thrust/device_vector.h>

#include <chrono>
#include <vector>

#include "bvh/api.h"
#include "bvh/backend/device_support.h"
#include "bvh/render/preintegration.h"

namespace bvh {
namespace BVH_NS {

// The segment table of one volume's pre-integrated renders, and what it was built from.
struct SegmentTableCache {
    thrust::device_vector<Rgba> rgba;  // n * n records
    std::vector<Rgba> raw;             // the raw transfer-function table they were built from
    float step = 0.0f;                 // and the step (0: none built yet)
    SegmentTable view{nullptr, 0, {-1.0f, -1.0f}};

    // True if the table was built from raw table `tf` and step `dt`.
    bool holds(const TransferFunctionData& tf, float dt) const { return step == dt && same_entries(raw, tf.table); }

    // The table of raw transfer function `tf` for step dt; build_ms receives the time spent
    // building and uploading it (0 when the last one is reused).
    const SegmentTable& table_for(const TransferFunctionData& tf, float dt, double& build_ms) {
        build_ms = 0.0;
        if (holds(tf, dt)) return view;
        auto t0 = std::chrono::steady_clock::now();
        std::vector<Rgba> host;
        SegmentBounds clear = build_segment_table(tf.table, dt, host);
        rgba.assign(host.begin(), host.end());
        raw = tf.table;
        step = dt;
        view = {raw_pointer(), static_cast<int>(tf.table.size()), clear};
        build_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
        return view;
    }

private:
    const Rgba* raw_pointer() const { return thrust::raw_pointer_cast(rgba.data()); }
};

}  // namespace BVH_NS
}  // namespace bvh
