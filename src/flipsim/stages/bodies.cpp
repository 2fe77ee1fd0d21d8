#include "flipsim/stages/bodies.h"

#include "flipsim/core/parallel.h"

namespace flipsim {

namespace {
struct Entry {
    uint32_t body;
    int32_t unknown;
    std::array<double, 6> j;
};
}  // namespace

void couple_bodies(const std::vector<CoupledBody>& bodies, const SolidStep& solids, const FaceWeights& weights,
                   const GridSpec& g, double density, PoissonSystem& A, std::vector<double>& b) {
    A.bodies.assign(bodies.size(), BodyCoupling{});
    if (bodies.empty()) return;
    std::vector<int> body_of(solids.size(), -1);
    for (size_t i = 0; i < bodies.size(); ++i) body_of[bodies[i].obstacle] = int(i);
    const int mid = SolidStep::kSamples / 2;
    const Index3 n = A.n;
    const size_t m = A.size();
    // Per chunk of unknowns its entries in unknown order, then joined in chunk order: each
    // body's list comes out ascending whatever the thread count.
    constexpr size_t kGrain = 4096;
    std::vector<std::vector<Entry>> parts((m + kGrain - 1) / kGrain);
    parallel_chunks(m, kGrain, [&](size_t b0, size_t e0) {
        std::vector<Entry>& out = parts[b0 / kGrain];
        for (size_t u = b0; u < e0; ++u) {
            if (!A.neumann_free && A.neumann_region[u] == int32_t(u)) continue;  // pinned
            const Index3 c = unflat_index(n, A.cell_of_unknown[u]);
            Entry here[4];
            int count = 0;
            for (int a = 0; a < 3; ++a)
                for (int side = 0; side < 2; ++side) {
                    Index3 f = c;
                    f[a] += side;
                    if (f[a] == 0 || f[a] == n[a]) continue;  // a domain side: a wall or open, never a body
                    const double w = weights[a](f.x, f.y, f.z);
                    if (!(w < 1.0)) continue;
                    Vec3d p = g.origin + Vec3d(f.x + 0.5, f.y + 0.5, f.z + 0.5) * g.dx;
                    p[a] -= 0.5 * g.dx;
                    const int o = solids.nearest_index(p, mid);
                    if (o < 0 || body_of[size_t(o)] < 0) continue;
                    const uint32_t bi = uint32_t(body_of[size_t(o)]);
                    int e = 0;
                    while (e < count && here[e].body != bi) ++e;
                    if (e == count) {
                        if (count == 4) continue;  // more than four bodies at one cell: the rest count as static
                        here[count++] = Entry{bi, int32_t(u), {}};
                    }
                    const double s = (side == 1 ? 1.0 : -1.0) * (1.0 - w);
                    Vec3d axis;
                    axis[a] = 1.0;
                    const Vec3d t = cross(p - bodies[bi].center, axis);
                    here[e].j[size_t(a)] += s;
                    for (int d = 0; d < 3; ++d) here[e].j[size_t(3 + d)] += s * t[d];
                }
            for (int e = 0; e < count; ++e) out.push_back(here[e]);
        }
    });
    for (const std::vector<Entry>& part : parts)
        for (const Entry& e : part) {
            BodyCoupling& c = A.bodies[e.body];
            c.unknowns.push_back(e.unknown);
            c.j.push_back(e.j);
        }
    const double scale = density * g.dx * g.dx * g.dx;
    for (size_t i = 0; i < bodies.size(); ++i) {
        BodyCoupling& c = A.bodies[i];
        const InverseMass& k = bodies[i].inverse;
        for (int r = 0; r < 3; ++r)
            for (int d = 0; d < 3; ++d) {
                c.K[r][d] = scale * k.linear.m[r][d];
                c.K[3 + r][3 + d] = scale * k.angular.m[r][d];
            }
        const std::array<double, 6> dy = {bodies[i].dv.x, bodies[i].dv.y, bodies[i].dv.z,
                                          bodies[i].dw.x, bodies[i].dw.y, bodies[i].dw.z};
        if (dy == std::array<double, 6>{}) continue;
        for (size_t e = 0; e < c.unknowns.size(); ++e) {
            double s = 0;
            for (int d = 0; d < 6; ++d) s += c.j[e][size_t(d)] * dy[size_t(d)];
            b[size_t(c.unknowns[e])] -= s;
        }
    }
}

void close_small_body_faces(const SolidStep& solids, const std::vector<bool>& rigid, const GridSpec& g,
                            double min_open, FaceWeights& weights) {
    const int mid = SolidStep::kSamples / 2;
    for (int a = 0; a < 3; ++a) {
        Array3<float>& w = weights[a];
        const Index3 fs = w.size();
        parallel_rows(fs.y, fs.z, [&](int j, int k) {
            for (int i = 0; i < fs.x; ++i) {
                float& f = w(i, j, k);
                if (!(f > 0.0f && f < float(min_open))) continue;
                const Index3 at{i, j, k};
                if (at[a] == 0 || at[a] == fs[a] - 1) continue;  // a domain side
                Vec3d p = g.origin + Vec3d(i + 0.5, j + 0.5, k + 0.5) * g.dx;
                p[a] -= 0.5 * g.dx;
                const int o = solids.nearest_index(p, mid);
                if (o >= 0 && rigid[size_t(o)]) f = 0.0f;
            }
        });
    }
}

void hold_body_faces(const SolidStep& solids, const FaceWeights& weights, const GridSpec& g, const MacVelocity& vel,
                     MacVelocity& old) {
    for (int a = 0; a < 3; ++a) {
        const Index3 fs = g.face_size(a);
        parallel_rows(fs.y, fs.z, [&](int j, int k) {
            for (int i = 0; i < fs.x; ++i) {
                if (weights[a](i, j, k) > 0.0f) continue;
                const Index3 at{i, j, k};
                if (at[a] == 0 || at[a] == fs[a] - 1) continue;  // a domain side
                const Vec3d p = g.face_center(a, i, j, k);
                if (!solids.may_touch(p, p, g.dx)) continue;
                const int o = solids.nearest_index(p);
                if (o >= 0 && solids.obstacle(size_t(o)).rigid() && solids.phi_of(size_t(o), p) < 0)
                    old[a](i, j, k) = vel[a](i, j, k);
            }
        });
    }
}

std::vector<std::array<double, 6>> body_velocity_changes(const PoissonSystem& A, std::span<const double> q) {
    BodyLoads loads;
    body_loads(A, q, loads);
    return loads;
}

}  // namespace flipsim
