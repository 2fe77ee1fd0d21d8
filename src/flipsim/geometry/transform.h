/// @file geometry/transform.h
/// 3x3 rotations and rigid transforms for placing meshes and moving obstacles.
/// Euler angles are degrees, applied about x, then y, then z (R = Rz·Ry·Rx).
#pragma once
#include <cmath>

#include "flipsim/core/types.h"

namespace flipsim {

template <class T> constexpr Vec3<T> cross(const Vec3<T>& a, const Vec3<T>& b) {
    return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}

/// (f(p + h e_a) − f(p − h e_a)) along each axis a: 2h times the central-difference gradient of
/// a scalar field (an SDF's, for its normal).
template <class F>
Vec3d central_difference(F&& f, const Vec3d& p, double h) {
    Vec3d g;
    for (int a = 0; a < 3; ++a) {
        Vec3d q1 = p, q0 = p;
        q1[a] += h;
        q0[a] -= h;
        g[a] = f(q1) - f(q0);
    }
    return g;
}

struct Mat3 {
    double m[3][3] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}};

    Vec3d operator*(const Vec3d& v) const {
        return {m[0][0] * v.x + m[0][1] * v.y + m[0][2] * v.z,
                m[1][0] * v.x + m[1][1] * v.y + m[1][2] * v.z,
                m[2][0] * v.x + m[2][1] * v.y + m[2][2] * v.z};
    }
    Mat3 operator*(const Mat3& o) const {
        Mat3 r;
        for (int i = 0; i < 3; ++i)
            for (int j = 0; j < 3; ++j)
                r.m[i][j] = m[i][0] * o.m[0][j] + m[i][1] * o.m[1][j] + m[i][2] * o.m[2][j];
        return r;
    }
    Mat3 transposed() const {
        Mat3 r;
        for (int i = 0; i < 3; ++i)
            for (int j = 0; j < 3; ++j) r.m[i][j] = m[j][i];
        return r;
    }
    bool is_identity() const {
        for (int i = 0; i < 3; ++i)
            for (int j = 0; j < 3; ++j)
                if (m[i][j] != (i == j ? 1.0 : 0.0)) return false;
        return true;
    }
};

/// Rotation by Euler angles in degrees: first about x, then y, then z.
Mat3 rotation_xyz_degrees(const Vec3d& degrees);
/// Rotation by |r| radians about r/|r| (Rodrigues); identity for r = 0.
Mat3 rotation_vector(const Vec3d& r);

/// x -> R·x + t.
struct RigidTransform {
    Mat3 R;
    Vec3d t;
    Vec3d apply(const Vec3d& x) const { return R * x + t; }
    Vec3d inverse_apply(const Vec3d& y) const { return R.transposed() * (y - t); }
};

}  // namespace flipsim
