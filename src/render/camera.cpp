#include "render/camera.h"

#include <algorithm>
#include <cmath>

#include "flipsim/geometry/transform.h"

namespace flipsim::render {

namespace {

constexpr double kPi = 3.14159265358979323846;

Vec3d unit(const Vec3d& v) { return v / length(v); }

}  // namespace

Vec3d scene_up(const Scene& scene) {
    const double g = length(scene.gravity);
    return g > 0 ? scene.gravity * (-1.0 / g) : Vec3d{0, 1, 0};
}

void horizontal_axes(const Vec3d& up, Vec3d& a, Vec3d& b) {
    // The axis most perpendicular to up, made exactly perpendicular; b completes the frame.
    int best = 0;
    for (int k = 1; k < 3; ++k)
        if (std::abs(up[k]) < std::abs(up[best])) best = k;
    // For gravity along -y this picks x (the first of x and z): a = x, b = x × ... = z.
    Vec3d e{0, 0, 0};
    e[best] = 1;
    a = unit(e - up * dot(e, up));
    b = unit(cross(a, up));
}

Camera Camera::for_scene(const Scene& scene) {
    const PreviewSettings& pr = scene.output.preview;
    Camera c;
    c.width = pr.width;
    c.height = pr.height;
    c.fov_degrees = pr.fov;
    const Vec3d lo = scene.domain_min, hi = scene.domain_max;
    const Vec3d up = scene_up(scene);
    c.target = pr.camera_target ? *pr.camera_target : (lo + hi) * 0.5;
    Vec3d a, b;
    horizontal_axes(up, a, b);
    auto basis = [&](const Vec3d& from) {
        c.forward = unit(c.target - from);
        // Looking straight up or down: any right vector perpendicular to the view will do.
        Vec3d r = cross(c.forward, up);
        if (length(r) < 1e-9) r = cross(c.forward, a);
        c.right = unit(r);
        c.up = cross(c.right, c.forward);
    };
    if (pr.camera_position) {
        c.position = *pr.camera_position;
        basis(c.position);
        return c;
    }
    const double az = 35.0 * kPi / 180.0, el = 25.0 * kPi / 180.0;
    const Vec3d back = unit((b * std::cos(az) + a * std::sin(az)) * std::cos(el) + up * std::sin(el));
    basis(c.target + back);
    // The closest distance at which every corner is inside 90 % of the frame.
    const double ty = std::tan(0.5 * c.fov_degrees * kPi / 180.0), tx = ty * double(c.width) / double(c.height);
    const double m = 0.9;
    double d = 0;
    for (int n = 0; n < 8; ++n) {
        const Vec3d p{(n & 1) ? hi.x : lo.x, (n & 2) ? hi.y : lo.y, (n & 4) ? hi.z : lo.z};
        const Vec3d r = p - c.target;
        const double f = dot(r, c.forward);
        d = std::max({d, std::abs(dot(r, c.right)) / (m * tx) - f, std::abs(dot(r, c.up)) / (m * ty) - f});
    }
    c.position = c.target + back * d;
    return c;
}

void Camera::image_plane(Vec3d& corner, Vec3d& step_x, Vec3d& step_y) const {
    const double ty = std::tan(0.5 * fov_degrees * kPi / 180.0), tx = ty * double(width) / double(height);
    corner = forward - right * tx + up * ty;  // the image's top-left corner at distance 1
    step_x = right * (2.0 * tx / double(width));
    step_y = up * (-2.0 * ty / double(height));
}

Vec3d Camera::ray_direction(double px, double py) const {
    Vec3d c, sx, sy;
    image_plane(c, sx, sy);
    return unit(c + sx * px + sy * py);
}

bool Camera::project(const Vec3d& p, double& px, double& py) const {
    const Vec3d r = p - position;
    const double f = dot(r, forward);
    if (f <= 0) return false;
    const double ty = std::tan(0.5 * fov_degrees * kPi / 180.0), tx = ty * double(width) / double(height);
    px = (dot(r, right) / (f * tx) + 1.0) * 0.5 * double(width);
    py = (1.0 - dot(r, up) / (f * ty)) * 0.5 * double(height);
    return true;
}

}  // namespace flipsim::render
