#include "flipsim/geometry/shapes.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace flipsim {

double Shape::sdf(const Vec3d& p_world) const {
    switch (kind) {
    case ShapeKind::Sphere: return length(p_world - center) - radius;
    case ShapeKind::Plane: return dot(p_world - point, normal);
    case ShapeKind::Mesh: return mesh->sample(p_world);
    default: break;
    }
    const Vec3d p = rotated ? center + rotation.transposed() * (p_world - center) : p_world;
    if (kind == ShapeKind::Box) {
        Vec3d q;
        const Vec3d h = (max - min) * 0.5;
        for (int a = 0; a < 3; ++a) q[a] = std::abs(p[a] - center[a]) - h[a];
        const Vec3d qp(std::max(q.x, 0.0), std::max(q.y, 0.0), std::max(q.z, 0.0));
        return length(qp) + std::min(std::max(q.x, std::max(q.y, q.z)), 0.0);
    }
    if (kind == ShapeKind::Ellipsoid) {
        const Vec3d d = p - center;
        const Vec3d q0(d.x / radii.x, d.y / radii.y, d.z / radii.z);
        const Vec3d q1(q0.x / radii.x, q0.y / radii.y, q0.z / radii.z);
        const double k0 = length(q0), k1 = length(q1);
        if (k1 == 0.0) return -std::min(radii.x, std::min(radii.y, radii.z));
        return k0 * (k0 - 1.0) / k1;
    }
    // Capped cylinder: a 2D box in (radial distance, axial distance).
    const Vec3d d = p - center;
    const double along = d[axis];
    const double radial = std::sqrt(std::max(dot(d, d) - along * along, 0.0));
    const double qx = radial - radius, qy = std::abs(along) - 0.5 * height;
    const double ox = std::max(qx, 0.0), oy = std::max(qy, 0.0);
    return std::sqrt(ox * ox + oy * oy) + std::min(std::max(qx, qy), 0.0);
}

bool Shape::contains(const Vec3d& p) const {
    if (kind == ShapeKind::Box && !rotated)  // half-open, so boxes that share a side do not overlap
        return p.x >= min.x && p.x < max.x && p.y >= min.y && p.y < max.y && p.z >= min.z && p.z < max.z;
    if (kind == ShapeKind::Sphere) return dot(p - center, p - center) < radius * radius;
    return sdf(p) < 0.0;
}

void Shape::bounds(Vec3d& lo, Vec3d& hi) const {
    const double inf = std::numeric_limits<double>::infinity();
    switch (kind) {
    case ShapeKind::Sphere:
        lo = center - Vec3d(radius, radius, radius);
        hi = center + Vec3d(radius, radius, radius);
        return;
    case ShapeKind::Plane:
        lo = {-inf, -inf, -inf};
        hi = {inf, inf, inf};
        return;
    case ShapeKind::Mesh:
        lo = mesh->lo();
        hi = mesh->hi();
        return;
    default: break;
    }
    Vec3d h;
    if (kind == ShapeKind::Box) {
        h = (max - min) * 0.5;
    } else if (kind == ShapeKind::Ellipsoid) {
        h = radii;  // its box, rotated below (a bound)
    } else {
        h = Vec3d(radius, radius, radius);
        h[axis] = 0.5 * height;
    }
    // Extent of the rotated box: |R|·h.
    for (int a = 0; a < 3; ++a) {
        double e = h[a];
        if (rotated) e = std::abs(rotation.m[a][0]) * h.x + std::abs(rotation.m[a][1]) * h.y + std::abs(rotation.m[a][2]) * h.z;
        lo[a] = center[a] - e;
        hi[a] = center[a] + e;
    }
}

}  // namespace flipsim
