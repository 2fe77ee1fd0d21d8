#include "flipsim/geometry/mesh.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <unordered_map>

namespace flipsim {

MeshReport inspect_mesh(const TriangleMesh& m) {
    MeshReport r;
    std::unordered_map<uint64_t, uint32_t> edge_uses;
    edge_uses.reserve(m.triangles.size() * 3);
    for (const auto& t : m.triangles) {
        const Vec3d& a = m.vertices[t[0]];
        const Vec3d& b = m.vertices[t[1]];
        const Vec3d& c = m.vertices[t[2]];
        const Vec3d n = cross(b - a, c - a);
        const double scale = std::max({dot(b - a, b - a), dot(c - a, c - a), dot(c - b, c - b)});
        if (!(length(n) > 1e-12 * scale) || t[0] == t[1] || t[1] == t[2] || t[0] == t[2]) {
            ++r.degenerate_triangles;
            continue;
        }
        for (int e = 0; e < 3; ++e) {
            const uint32_t u = t[size_t(e)], v = t[size_t((e + 1) % 3)];
            ++edge_uses[(uint64_t(std::min(u, v)) << 32) | std::max(u, v)];
        }
    }
    for (const auto& [edge, uses] : edge_uses) {
        (void)edge;
        if (uses == 1) ++r.boundary_edges;
        else if (uses > 2) ++r.nonmanifold_edges;
    }
    return r;
}

void transform_mesh(TriangleMesh& m, const Vec3d& scale, const Mat3& R, const Vec3d& translate) {
    for (Vec3d& v : m.vertices) v = R * Vec3d(v.x * scale.x, v.y * scale.y, v.z * scale.z) + translate;
    if (scale.x * scale.y * scale.z < 0)
        for (auto& t : m.triangles) std::swap(t[1], t[2]);
}

void mesh_bounds(const TriangleMesh& m, Vec3d& lo, Vec3d& hi) {
    const double inf = std::numeric_limits<double>::infinity();
    lo = {inf, inf, inf};
    hi = {-inf, -inf, -inf};
    for (const Vec3d& v : m.vertices)
        for (int a = 0; a < 3; ++a) {
            lo[a] = std::min(lo[a], v[a]);
            hi[a] = std::max(hi[a], v[a]);
        }
}

double point_triangle_distance(const Vec3d& p, const Vec3d& a, const Vec3d& b, const Vec3d& c) {
    // Closest point by Voronoi regions (Ericson, Real-Time Collision Detection §5.1.5).
    const Vec3d ab = b - a, ac = c - a, ap = p - a;
    const double d1 = dot(ab, ap), d2 = dot(ac, ap);
    if (d1 <= 0 && d2 <= 0) return length(ap);
    const Vec3d bp = p - b;
    const double d3 = dot(ab, bp), d4 = dot(ac, bp);
    if (d3 >= 0 && d4 <= d3) return length(bp);
    const double vc = d1 * d4 - d3 * d2;
    if (vc <= 0 && d1 >= 0 && d3 <= 0) return length(p - (a + ab * (d1 / (d1 - d3))));
    const Vec3d cp = p - c;
    const double d5 = dot(ab, cp), d6 = dot(ac, cp);
    if (d6 >= 0 && d5 <= d6) return length(cp);
    const double vb = d5 * d2 - d1 * d6;
    if (vb <= 0 && d2 >= 0 && d6 <= 0) return length(p - (a + ac * (d2 / (d2 - d6))));
    const double va = d3 * d6 - d5 * d4;
    if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0)
        return length(p - (b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)))));
    const double denom = 1.0 / (va + vb + vc);
    return length(p - (a + ab * (vb * denom) + ac * (vc * denom)));
}

double winding_number(const TriangleMesh& m, const Vec3d& p) {
    double sum = 0;
    for (const auto& t : m.triangles) {
        const Vec3d a = m.vertices[t[0]] - p, b = m.vertices[t[1]] - p, c = m.vertices[t[2]] - p;
        const double la = length(a), lb = length(b), lc = length(c);
        const double det = dot(a, cross(b, c));
        const double den = la * lb * lc + dot(a, b) * lc + dot(a, c) * lb + dot(b, c) * la;
        sum += 2.0 * std::atan2(det, den);
    }
    return sum / (4.0 * 3.14159265358979323846);
}

}  // namespace flipsim
