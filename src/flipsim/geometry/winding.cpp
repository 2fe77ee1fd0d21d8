#include "flipsim/geometry/winding.h"

#include <algorithm>
#include <cmath>

namespace flipsim {

namespace {
constexpr int kLeafSize = 8;
constexpr double kFourPi = 4.0 * 3.14159265358979323846;
constexpr int kPairA[6] = {0, 0, 0, 1, 1, 2}, kPairB[6] = {0, 1, 2, 1, 2, 2};

double solid_angle(const Vec3d& pa, const Vec3d& pb, const Vec3d& pc, const Vec3d& p) {
    const Vec3d a = pa - p, b = pb - p, c = pc - p;
    const double la = length(a), lb = length(b), lc = length(c);
    const double det = dot(a, cross(b, c));
    const double den = la * lb * lc + dot(a, b) * lc + dot(a, c) * lb + dot(b, c) * la;
    return 2.0 * std::atan2(det, den);
}
}  // namespace

FastWindingNumber::FastWindingNumber(const TriangleMesh& mesh, double beta) : mesh_(mesh), beta2_(beta * beta) {
    const size_t t = mesh.triangles.size();
    order_.resize(t);
    centroid_.resize(t);
    area_normal_.resize(t);
    for (size_t i = 0; i < t; ++i) {
        const auto& tr = mesh.triangles[i];
        const Vec3d& a = mesh.vertices[tr[0]];
        const Vec3d& b = mesh.vertices[tr[1]];
        const Vec3d& c = mesh.vertices[tr[2]];
        order_[i] = int(i);
        centroid_[i] = (a + b + c) * (1.0 / 3.0);
        area_normal_[i] = cross(b - a, c - a) * 0.5;
    }
    nodes_.reserve(t / 2 + 2);  // leaves hold 4 to 8 triangles
    nodes_.resize(1);
    build(0, 0, int(t));
}

/// Builds node `id` over order_[first, first + count) top-down: the centroids split at the median
/// of their longest extent, so the tree is balanced and its shape depends on the mesh alone.
void FastWindingNumber::build(int id, int first, int count) {
    Vec3d lo(1e300, 1e300, 1e300), hi(-1e300, -1e300, -1e300), center(0, 0, 0);
    double area = 0;
    Vec3d normal(0, 0, 0);
    for (int i = first; i < first + count; ++i) {
        const size_t t = size_t(order_[size_t(i)]);
        const double a = length(area_normal_[t]);
        center += centroid_[t] * a;
        area += a;
        normal += area_normal_[t];
        for (int ax = 0; ax < 3; ++ax) {
            lo[ax] = std::min(lo[ax], centroid_[t][ax]);
            hi[ax] = std::max(hi[ax], centroid_[t][ax]);
        }
    }
    center = area > 0 ? center * (1.0 / area) : (lo + hi) * 0.5;
    double r2 = 0, m[9] = {}, q[18] = {};
    for (int i = first; i < first + count; ++i) {
        const size_t t = size_t(order_[size_t(i)]);
        Vec3d d[3];
        for (int v = 0; v < 3; ++v) {
            d[v] = mesh_.vertices[mesh_.triangles[t][size_t(v)]] - center;
            r2 = std::max(r2, dot(d[v], d[v]));
        }
        const Vec3d g = centroid_[t] - center, n = area_normal_[t];
        for (int r = 0; r < 3; ++r)
            for (int c = 0; c < 3; ++c) m[3 * r + c] += g[r] * n[c];
        // ∫_T y yᵀ dA = area/12 · (Σ_corners y_v y_vᵀ + 9 ȳ ȳᵀ), y = x − center.
        for (int pr = 0; pr < 6; ++pr) {
            const int a = kPairA[pr], b = kPairB[pr];
            const double s = (d[0][a] * d[0][b] + d[1][a] * d[1][b] + d[2][a] * d[2][b] + 9 * g[a] * g[b]) / 12;
            for (int c = 0; c < 3; ++c) q[3 * pr + c] += s * n[c];
        }
    }
    Node& n = nodes_[size_t(id)];
    n.center = center;
    n.radius2 = r2;
    n.normal = normal;
    std::copy(m, m + 9, n.m);
    std::copy(q, q + 18, n.q);
    n.first = first;
    n.count = count;
    if (count <= kLeafSize) return;
    int axis = 0;
    for (int a = 1; a < 3; ++a)
        if (hi[a] - lo[a] > hi[axis] - lo[axis]) axis = a;
    const int half = count / 2;
    // Ties broken by index: the split, and so every sum, is the same on any machine.
    std::nth_element(order_.begin() + first, order_.begin() + first + half, order_.begin() + first + count, [&](int x, int y) {
        const double cx = centroid_[size_t(x)][axis], cy = centroid_[size_t(y)][axis];
        return cx < cy || (cx == cy && x < y);
    });
    const int child = int(nodes_.size());
    n.child = child;  // `n` is not used past the resize below, which may move it
    nodes_.resize(nodes_.size() + 2);
    build(child, first, half);
    build(child + 1, first + half, count - half);
}

double FastWindingNumber::exact(const Node& n, const Vec3d& p) const {
    double s = 0;
    for (int i = n.first; i < n.first + n.count; ++i) {
        const auto& tr = mesh_.triangles[size_t(order_[size_t(i)])];
        s += solid_angle(mesh_.vertices[tr[0]], mesh_.vertices[tr[1]], mesh_.vertices[tr[2]], p);
    }
    return s;
}

/// The solid angle ∫ (x − p)·n / |x − p|³ dA of a node's triangles, Taylor-expanded about its
/// centre c (r = c − p): K(r) = r/|r|³ against the zeroth moment (Σ area·n), ∂_a K_b =
/// δ_ab/|r|³ − 3 r_a r_b/|r|⁵ against the first, ½ ∂_a∂_b K_c = ½ (15 r_a r_b r_c/|r|⁷ −
/// 3 (δ_ab r_c + δ_ac r_b + δ_bc r_a)/|r|⁵) against the second.
double FastWindingNumber::far_field(const Node& n, const Vec3d& r, double d2) const {
    const double inv2 = 1.0 / d2, inv3 = inv2 / std::sqrt(d2), inv5 = inv3 * inv2, inv7 = inv5 * inv2;
    double rmr = 0;
    for (int a = 0; a < 3; ++a)
        for (int b = 0; b < 3; ++b) rmr += r[a] * double(n.m[3 * a + b]) * r[b];
    const double order1 = (double(n.m[0]) + double(n.m[4]) + double(n.m[8])) * inv3 - 3.0 * rmr * inv5;
    // Second order: Σ_abc Q_abc r_a r_b r_c, and the traces u_a = Σ_b Q_ab b (twice, by the
    // symmetry in a, b) and v_c = Σ_a Q_aac.
    double rrr = 0, ru = 0, rv = 0;
    for (int pr = 0; pr < 6; ++pr) {
        const int a = kPairA[pr], b = kPairB[pr];
        const double mult = a == b ? 1.0 : 2.0;  // the pair (b, a) stored once
        const float* qc = n.q + 3 * pr;
        rrr += mult * r[a] * r[b] * (r[0] * qc[0] + r[1] * qc[1] + r[2] * qc[2]);
        ru += mult * 0.5 * (r[a] * qc[b] + r[b] * qc[a]);
        if (a == b) rv += r[0] * qc[0] + r[1] * qc[1] + r[2] * qc[2];
    }
    const double order2 = 7.5 * rrr * inv7 - 1.5 * (2.0 * ru + rv) * inv5;
    return dot(r, n.normal) * inv3 + order1 + order2;
}

double FastWindingNumber::operator()(const Vec3d& p) const {
    if (nodes_.empty() || mesh_.triangles.empty()) return 0;
    double sum = 0;
    int stack[128];
    int top = 0;
    stack[top++] = 0;
    while (top > 0) {
        const Node& n = nodes_[size_t(stack[--top])];
        const Vec3d r = n.center - p;
        const double d2 = dot(r, r);
        if (d2 > beta2_ * n.radius2) {
            sum += far_field(n, r, d2);
        } else if (n.child < 0) {
            sum += exact(n, p);
        } else {
            stack[top++] = n.child + 1;
            stack[top++] = n.child;
        }
    }
    return sum / kFourPi;
}

}  // namespace flipsim
