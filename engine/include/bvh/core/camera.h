// camera.h — world-space camera rays, computed in double per pixel. Orthographic (the
// paper's setup) and perspective (pinhole) models share one parameter record.
#pragma once

#include "bvh/core/vec.h"

namespace bvh {

enum CameraKind : int { kOrthographic = 0, kPerspective = 1 };
constexpr int kMaxImageSide = 1 << 16;            // pixels per image side
constexpr long long kMaxImagePixels = 1LL << 28;  // pixels per image (a 4 GiB float32 RGBA image)

// Camera parameters in world space; forward/right/up form an orthonormal basis.
struct CameraParams {
    int kind;              // CameraKind
    int width, height;     // image size in pixels
    double eye[3];         // ortho: centre of the image plane; perspective: centre of projection
    double forward[3];     // viewing direction
    double right[3];       // image x axis
    double up[3];          // image y axis (rows go down the image)
    double pixel_size;     // ortho: world units per pixel
    double tan_half_fovy;  // perspective: tan(vertical field of view / 2)
};

// World-space ray (origin, direction; direction unit length for perspective).
struct WorldRay {
    V3d o, d;
};

// Ray through the centre of pixel (ix, iy); iy = 0 is the top row.
BVH_HDI WorldRay camera_ray(const CameraParams& c, int ix, int iy) {
    V3d eye{c.eye[0], c.eye[1], c.eye[2]};
    V3d fw{c.forward[0], c.forward[1], c.forward[2]};
    V3d rt{c.right[0], c.right[1], c.right[2]};
    V3d up{c.up[0], c.up[1], c.up[2]};
    double u = (ix + 0.5) - 0.5 * c.width;
    double v = 0.5 * c.height - (iy + 0.5);
    if (c.kind == kOrthographic) {
        return {eye + rt * (u * c.pixel_size) + up * (v * c.pixel_size), fw};
    }
    double s = 2.0 * c.tan_half_fovy / c.height;
    return {eye, normalize(fw + rt * (u * s) + up * (v * s))};
}

}  // namespace bvh
