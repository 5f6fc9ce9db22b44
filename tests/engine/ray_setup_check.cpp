// ray_setup_check.cpp — checks that a pixel's ray set up from the image's shared direction
// (pixel_direction, ray.h) equals the ray set up in full (ray_segment of camera_ray) bit for bit,
// for orthographic cameras in random, axis-aligned, face-diagonal and nearly axis-aligned
// directions, random frames (origin, anisotropic spacing, sizes 1, 2, 2^k +- 1) and steps, and
// for perspective cameras (no shared direction); and that the shared form is used where it may be.
// Built and run by test_ray_setup.py; prints "ok <checks> <shared images>" or the first failure
// and exits 1.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <random>

#include "bvh/core/ray.h"

using namespace bvh;

static long checks = 0;

static void same_bits(const void* a, const void* b, size_t n, const char* what, int image, int64_t pix) {
    ++checks;
    if (std::memcmp(a, b, n) != 0) {
        std::printf("failed: %s differs, image %d pixel %lld\n", what, image, static_cast<long long>(pix));
        std::exit(1);
    }
}

static void unit(double v[3]) {
    double n = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    for (int a = 0; a < 3; ++a) v[a] /= n;
}

static void cross(const double a[3], const double b[3], double c[3]) {
    c[0] = a[1] * b[2] - a[2] * b[1];
    c[1] = a[2] * b[0] - a[0] * b[2];
    c[2] = a[0] * b[1] - a[1] * b[0];
}

int main() {
    std::mt19937 rng(20261220);
    std::uniform_real_distribution<double> u(-1.0, 1.0), pos(0.2, 3.0);
    const int sizes[] = {1, 2, 3, 7, 8, 9, 31, 33, 64};
    const double fixed[][3] = {{0, 0, 1},  {0, 0, -1}, {1, 0, 0},     {0, -1, 0},    {1, 1, 0},
                               {0, 1, -1}, {1, 1, 1},  {1e-21, 0, 1}, {1e-12, 1, 0}, {-1, 1e-30, 1e-30}};
    int shared_images = 0;
    for (int image = 0; image < 400; ++image) {
        VolumeFrame f;
        for (int a = 0; a < 3; ++a) {
            f.dims[a] = sizes[rng() % 9];
            f.spacing[a] = image % 3 == 0 ? 1.0 : pos(rng);
            f.origin[a] = image % 4 == 0 ? 0.0 : 5.0 * u(rng);
        }
        CameraParams c{};
        c.kind = image % 5 == 4 ? kPerspective : kOrthographic;
        c.width = 1 + static_cast<int>(rng() % 24);
        c.height = 1 + static_cast<int>(rng() % 24);
        double fw[3];
        if (image < 40)
            std::memcpy(fw, fixed[image % 10], sizeof fw);
        else
            fw[0] = u(rng), fw[1] = u(rng), fw[2] = u(rng);
        unit(fw);
        double helper[3] = {std::fabs(fw[1]) < 0.9 ? 0.0 : 1.0, std::fabs(fw[1]) < 0.9 ? 1.0 : 0.0, 0.0};
        double rt[3], up[3];
        cross(fw, helper, rt);
        unit(rt);
        cross(rt, fw, up);
        double extent = f.dims[0] * f.spacing[0] + f.dims[1] * f.spacing[1] + f.dims[2] * f.spacing[2];
        for (int a = 0; a < 3; ++a) {
            c.forward[a] = fw[a], c.right[a] = rt[a], c.up[a] = up[a];
            double centre = f.origin[a] + 0.5 * f.dims[a] * f.spacing[a];
            c.eye[a] = centre - 2.0 * extent * fw[a] + 0.3 * extent * u(rng) * (image % 2);
        }
        c.pixel_size = 1.3 * extent / (c.width > c.height ? c.width : c.height);
        c.tan_half_fovy = 0.4;
        float dt = image % 7 == 0 ? 0.03125f : static_cast<float>(pos(rng) * 0.5);
        PixelDirection dir = pixel_direction(c, f);
        if (dir.shared) ++shared_images;
        bool may_share = c.kind == kOrthographic;
        if (!may_share && dir.shared) {
            std::printf("failed: a perspective image shares a direction, image %d\n", image);
            return 1;
        }
        for (int64_t pix = 0; pix < static_cast<int64_t>(c.width) * c.height; ++pix) {
            RaySegment a = pixel_segment(c, dir, f, dt, pix);
            int ix = static_cast<int>(pix % c.width), iy = static_cast<int>(pix / c.width);
            RaySegment b = ray_segment(camera_ray(c, ix, iy), f, dt);
            same_bits(&a.e, &b.e, sizeof a.e, "entry", image, pix);
            same_bits(&a.d, &b.d, sizeof a.d, "direction", image, pix);
            same_bits(&a.inv, &b.inv, sizeof a.inv, "inverse direction", image, pix);
            same_bits(&a.ext, &b.ext, sizeof a.ext, "extent", image, pix);
            same_bits(&a.L, &b.L, sizeof a.L, "length", image, pix);
            same_bits(&a.zero_axes, &b.zero_axes, sizeof a.zero_axes, "zero axes", image, pix);
            same_bits(&a.K, &b.K, sizeof a.K, "sample count", image, pix);
        }
    }
    std::printf("ok %ld %d\n", checks, shared_images);
    return 0;
}
