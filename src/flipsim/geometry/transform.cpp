#include "flipsim/geometry/transform.h"

namespace flipsim {

Mat3 rotation_xyz_degrees(const Vec3d& deg) {
    constexpr double k = 3.14159265358979323846 / 180.0;
    const double cx = std::cos(deg.x * k), sx = std::sin(deg.x * k);
    const double cy = std::cos(deg.y * k), sy = std::sin(deg.y * k);
    const double cz = std::cos(deg.z * k), sz = std::sin(deg.z * k);
    Mat3 rx, ry, rz;
    rx.m[1][1] = cx; rx.m[1][2] = -sx; rx.m[2][1] = sx; rx.m[2][2] = cx;
    ry.m[0][0] = cy; ry.m[0][2] = sy; ry.m[2][0] = -sy; ry.m[2][2] = cy;
    rz.m[0][0] = cz; rz.m[0][1] = -sz; rz.m[1][0] = sz; rz.m[1][1] = cz;
    return rz * ry * rx;
}

Mat3 rotation_vector(const Vec3d& r) {
    const double angle = length(r);
    Mat3 R;
    if (angle == 0.0) return R;
    const Vec3d a = r / angle;
    const double c = std::cos(angle), s = std::sin(angle), t = 1 - c;
    R.m[0][0] = c + a.x * a.x * t;       R.m[0][1] = a.x * a.y * t - a.z * s; R.m[0][2] = a.x * a.z * t + a.y * s;
    R.m[1][0] = a.y * a.x * t + a.z * s; R.m[1][1] = c + a.y * a.y * t;       R.m[1][2] = a.y * a.z * t - a.x * s;
    R.m[2][0] = a.z * a.x * t - a.y * s; R.m[2][1] = a.z * a.y * t + a.x * s; R.m[2][2] = c + a.z * a.z * t;
    return R;
}

}  // namespace flipsim
