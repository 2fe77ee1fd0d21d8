/// @file geometry/shapes.h
/// Analytic primitives used for liquid sources. Signed distance convention: negative inside.
#pragma once
#include <algorithm>
#include <cmath>

#include "flipsim/core/types.h"

namespace flipsim {

enum class ShapeKind { Box, Sphere };

struct Shape {
    ShapeKind kind = ShapeKind::Box;
    Vec3d min, max;      ///< Box corners
    Vec3d center;        ///< Sphere centre
    double radius = 0;   ///< Sphere radius

    static Shape box(Vec3d lo, Vec3d hi) { Shape s; s.kind = ShapeKind::Box; s.min = lo; s.max = hi; return s; }
    static Shape sphere(Vec3d c, double r) { Shape s; s.kind = ShapeKind::Sphere; s.center = c; s.radius = r; return s; }

    /// Signed distance to the surface (exact for both kinds), < 0 inside.
    double sdf(const Vec3d& p) const {
        if (kind == ShapeKind::Sphere) return length(p - center) - radius;
        Vec3d q, c = (min + max) * 0.5, h = (max - min) * 0.5;
        for (int a = 0; a < 3; ++a) q[a] = std::abs(p[a] - c[a]) - h[a];
        const Vec3d qp(std::max(q.x, 0.0), std::max(q.y, 0.0), std::max(q.z, 0.0));
        return length(qp) + std::min(std::max(q.x, std::max(q.y, q.z)), 0.0);
    }
    bool contains(const Vec3d& p) const {
        if (kind == ShapeKind::Sphere) return dot(p - center, p - center) < radius * radius;
        return p.x >= min.x && p.x < max.x && p.y >= min.y && p.y < max.y && p.z >= min.z &&
               p.z < max.z;
    }
};

}  // namespace flipsim
