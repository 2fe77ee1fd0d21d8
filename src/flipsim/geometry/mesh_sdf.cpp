#include "flipsim/geometry/mesh_sdf.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "flipsim/core/error.h"
#include "flipsim/core/parallel.h"
#include "flipsim/geometry/winding.h"

namespace flipsim {

double SdfGrid::sample(const Vec3d& p) const {
    Vec3d q, f;
    Index3 c;
    double outside = 0;
    for (int a = 0; a < 3; ++a) {
        const double lo = origin[a], hi = origin[a] + (n[a] - 1) * dx;
        const double x = std::clamp(p[a], lo, hi);
        outside += (p[a] - x) * (p[a] - x);
        const double g = (x - lo) / dx;
        int i = int(std::floor(g));
        i = std::clamp(i, 0, std::max(n[a] - 2, 0));
        c[a] = i;
        f[a] = std::clamp(g - i, 0.0, 1.0);
        q[a] = x;
    }
    auto v = [&](int di, int dj, int dk) { return double(at(c.x + di, c.y + dj, c.z + dk)); };
    const double c00 = v(0, 0, 0) * (1 - f.x) + v(1, 0, 0) * f.x;
    const double c10 = v(0, 1, 0) * (1 - f.x) + v(1, 1, 0) * f.x;
    const double c01 = v(0, 0, 1) * (1 - f.x) + v(1, 0, 1) * f.x;
    const double c11 = v(0, 1, 1) * (1 - f.x) + v(1, 1, 1) * f.x;
    const double val = (c00 * (1 - f.y) + c10 * f.y) * (1 - f.z) + (c01 * (1 - f.y) + c11 * f.y) * f.z;
    return val + std::sqrt(outside);
}

SdfGrid mesh_sdf(const TriangleMesh& mesh, double dx, int padding) {
    FLIPSIM_CHECK(!mesh.triangles.empty(), "mesh_sdf needs at least one triangle");
    FLIPSIM_CHECK(dx > 0, "mesh_sdf needs dx > 0");
    Vec3d lo, hi;
    mesh_bounds(mesh, lo, hi);
    SdfGrid g;
    g.dx = dx;
    for (int a = 0; a < 3; ++a) {
        g.origin[a] = lo[a] - padding * dx;
        g.n[a] = int(std::ceil((hi[a] - lo[a]) / dx)) + 2 * padding + 1;
    }
    const Index3 n = g.n;
    const size_t count = n.count();
    auto node = [&](int i, int j, int k) { return g.origin + Vec3d(i, j, k) * dx; };
    auto tri_dist = [&](const Vec3d& p, int32_t t) {
        const auto& tr = mesh.triangles[size_t(t)];
        return point_triangle_distance(p, mesh.vertices[tr[0]], mesh.vertices[tr[1]], mesh.vertices[tr[2]]);
    };
    std::vector<double> dist(count, std::numeric_limits<double>::infinity());
    std::vector<int32_t> closest(count, -1);

    // 1. Exact distances near each triangle. Triangles are bucketed by the node planes (k) they
    //    reach, so each plane is owned by one task and visits its triangles in index order.
    const double band = 1.5 * dx;
    std::vector<Index3> tlo(mesh.triangles.size()), thi(mesh.triangles.size());
    std::vector<std::vector<int32_t>> by_plane(size_t(n.z));
    for (size_t t = 0; t < mesh.triangles.size(); ++t) {
        Vec3d a = mesh.vertices[mesh.triangles[t][0]], b = mesh.vertices[mesh.triangles[t][1]],
              c = mesh.vertices[mesh.triangles[t][2]];
        for (int ax = 0; ax < 3; ++ax) {
            const double mn = std::min({a[ax], b[ax], c[ax]}) - band, mx = std::max({a[ax], b[ax], c[ax]}) + band;
            tlo[t][ax] = std::clamp(int(std::ceil((mn - g.origin[ax]) / dx)), 0, n[ax] - 1);
            thi[t][ax] = std::clamp(int(std::floor((mx - g.origin[ax]) / dx)), 0, n[ax] - 1);
        }
        for (int k = tlo[t].z; k <= thi[t].z; ++k) by_plane[size_t(k)].push_back(int32_t(t));
    }
    parallel_for_each(size_t(n.z), [&](size_t kk) {
        const int k = int(kk);
        for (int32_t t : by_plane[kk])
            for (int j = tlo[size_t(t)].y; j <= thi[size_t(t)].y; ++j)
                for (int i = tlo[size_t(t)].x; i <= thi[size_t(t)].x; ++i) {
                    const size_t c = flat_index(n, i, j, k);
                    const double d = tri_dist(node(i, j, k), t);
                    if (d < dist[c]) { dist[c] = d; closest[c] = t; }
                }
    }, 1);

    // 2. Fast sweeping: a node takes its neighbour's closest triangle when that one is nearer.
    for (int sweep = 0; sweep < 8; ++sweep) {
        const int di = (sweep & 1) ? -1 : 1, dj = (sweep & 2) ? -1 : 1, dk = (sweep & 4) ? -1 : 1;
        for (int kc = 0; kc < n.z; ++kc) {
            const int k = dk > 0 ? kc : n.z - 1 - kc;
            for (int jc = 0; jc < n.y; ++jc) {
                const int j = dj > 0 ? jc : n.y - 1 - jc;
                for (int ic = 0; ic < n.x; ++ic) {
                    const int i = di > 0 ? ic : n.x - 1 - ic;
                    const size_t c = flat_index(n, i, j, k);
                    const int nb[3][3] = {{i - di, j, k}, {i, j - dj, k}, {i, j, k - dk}};
                    for (const auto& q : nb) {
                        if (q[0] < 0 || q[0] >= n.x || q[1] < 0 || q[1] >= n.y || q[2] < 0 || q[2] >= n.z) continue;
                        const int32_t t = closest[flat_index(n, q[0], q[1], q[2])];
                        if (t < 0 || t == closest[c]) continue;
                        const double d = tri_dist(node(i, j, k), t);
                        if (d < dist[c]) { dist[c] = d; closest[c] = t; }
                    }
                }
            }
        }
    }

    // 3. Sign from the winding number (fast: far triangles as their clusters' dipoles).
    const FastWindingNumber winding(mesh);
    std::vector<int8_t> inside(count, -1);  // -1 unknown, 0 outside, 1 inside
    const double near = dx;  // a 6-neighbour step (length dx) that crosses the surface has an end within dx/2
    parallel_for_each(count, [&](size_t c) {
        if (dist[c] < near) {
            const Index3 q = unflat_index(n, c);
            inside[c] = std::abs(winding(node(q.x, q.y, q.z))) > 0.5 ? 1 : 0;
        }
    }, 64);
    std::vector<int32_t> queue;
    for (size_t seed = 0; seed < count; ++seed) {
        if (inside[seed] != -1) continue;
        // Collect the connected far region (6-neighbours), marking visited with 2.
        queue.clear();
        queue.push_back(int32_t(seed));
        inside[seed] = 2;
        for (size_t h = 0; h < queue.size(); ++h) {
            const Index3 q = unflat_index(n, size_t(queue[h]));
            for (int a = 0; a < 3; ++a)
                for (int s = -1; s <= 1; s += 2) {
                    Index3 r = q;
                    r[a] += s;
                    if (r[a] < 0 || r[a] >= n[a]) continue;
                    const size_t rc = flat_index(n, r.x, r.y, r.z);
                    if (inside[rc] != -1) continue;
                    inside[rc] = 2;
                    queue.push_back(int32_t(rc));
                }
        }
        const size_t samples = std::min<size_t>(queue.size(), 32);
        int votes_in = 0;
        for (size_t s = 0; s < samples; ++s) {
            const Index3 q = unflat_index(n, size_t(queue[s * queue.size() / samples]));
            votes_in += std::abs(winding(node(q.x, q.y, q.z))) > 0.5 ? 1 : 0;
        }
        if (votes_in == 0 || votes_in == int(samples)) {
            const int8_t v = votes_in ? 1 : 0;
            for (int32_t c : queue) inside[size_t(c)] = v;
        } else {  // the region passes through a hole: evaluate every node
            parallel_for_each(queue.size(), [&](size_t h) {
                const Index3 q = unflat_index(n, size_t(queue[h]));
                inside[size_t(queue[h])] = std::abs(winding(node(q.x, q.y, q.z))) > 0.5 ? 1 : 0;
            }, 64);
        }
    }
    g.phi.resize(count);
    for (size_t c = 0; c < count; ++c) g.phi[c] = float(inside[c] == 1 ? -dist[c] : dist[c]);
    return g;
}

}  // namespace flipsim
