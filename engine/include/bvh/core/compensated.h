// compensated.h — Kahan-compensated float32 sums (Kahan, "Further remarks on reducing truncation
// errors", CACM 1965): the colour sums and the transmittance of a ray (marcher.h,
// preintegration.h), whose error then stays near one rounding however many samples add to them.
// Each needs contraction off (no FMA folding of the compensation), which the build sets.
#pragma once

#include "bvh/core/platform.h"

namespace bvh {

// sum += x with Kahan compensation comp (the exact sum is sum - comp).
BVH_HDI_SAMPLE void kahan_add(float& sum, float& comp, float x) {
    float y = x - comp;
    float t = sum + y;
    comp = (t - sum) - y;
    sum = t;
}

// Absorbs weight w (= T * alpha) into transmittance T with compensation cT: T is the running sum
// 1 - (sum of the weights), whose float32 error no longer grows with the samples (a plain T - w
// rounds at every sample: 1.5e-4 relative after 15k samples); the product T * alpha still rounds,
// a relative error of at most alpha * 2^-24 per sample, bounded by the ray's optical depth.
BVH_HDI_SAMPLE void absorb(float& T, float& cT, float w) { kahan_add(T, cT, -w); }

}  // namespace bvh
