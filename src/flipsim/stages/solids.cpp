#include "flipsim/stages/solids.h"

#include <algorithm>
#include <cmath>

#include "flipsim/core/parallel.h"
#include "flipsim/grid/sample.h"

namespace flipsim {

namespace {
/// Fraction of the segment [a, b] where φ < 0, φ linear between the end values.
double inside_1d(double a, double b) {
    if (a < 0 && b < 0) return 1;
    if (a < 0) return a / (a - b);
    if (b < 0) return b / (b - a);
    return 0;
}

/// Area fraction of the unit square where φ < 0 (corners listed counter-clockwise).
double inside_2d(double c0, double c1, double c2, double c3) {
    double v[4] = {c0, c1, c2, c3};
    const int in = (v[0] < 0) + (v[1] < 0) + (v[2] < 0) + (v[3] < 0);
    auto rotate = [&] { const double t = v[0]; v[0] = v[1]; v[1] = v[2]; v[2] = v[3]; v[3] = t; };
    if (in == 0) return 0;
    if (in == 4) return 1;
    if (in == 1) {  // one inside corner: a triangle
        while (!(v[0] < 0)) rotate();
        return 0.5 * inside_1d(v[0], v[3]) * inside_1d(v[0], v[1]);
    }
    if (in == 3) {  // one outside corner: the square minus a triangle
        while (v[0] < 0) rotate();
        return 1 - 0.5 * (1 - inside_1d(v[0], v[3])) * (1 - inside_1d(v[0], v[1]));
    }
    // Two inside corners.
    while (!(v[0] < 0) || !(v[1] < 0 || v[2] < 0)) rotate();
    if (v[1] < 0) return 0.5 * (inside_1d(v[0], v[3]) + inside_1d(v[1], v[2]));  // adjacent: a trapezoid
    // Diagonal: the centre's sign decides whether the two inside corners connect.
    const double mid = 0.25 * (v[0] + v[1] + v[2] + v[3]);
    if (mid < 0) {
        return 1 - 0.5 * (1 - inside_1d(v[0], v[3])) * (1 - inside_1d(v[2], v[3])) -
               0.5 * (1 - inside_1d(v[0], v[1])) * (1 - inside_1d(v[2], v[1]));
    }
    return 0.5 * inside_1d(v[0], v[1]) * inside_1d(v[0], v[3]) +
           0.5 * inside_1d(v[2], v[1]) * inside_1d(v[2], v[3]);
}
}  // namespace

double open_area_fraction(double bl, double br, double tl, double tr) {
    return 1.0 - inside_2d(bl, br, tr, tl);
}

namespace {
/// SolidGrid::source: each cell's open fraction at the substep's start and end from 4³
/// samples of the union SDF, each smoothed over its own spacing (so the fraction changes
/// smoothly as the surface passes), differenced.
void deforming_source(const SolidStep& solids, const GridSpec& g, SolidGrid& out) {
    if (!solids.any_deforming() || !(solids.dt() > 0)) {
        out.source = Array3<float>();
        return;
    }
    out.source.resize(g.n);
    out.source.fill(0.0f);
    const double h = g.dx / 4;
    const double scale = g.dx / solids.dt();
    parallel_for_each(g.n.count(), [&](size_t c) {
        const Index3 ijk = unflat_index(g.n, c);
        const Vec3d centre = g.cell_center(ijk.x, ijk.y, ijk.z);
        if (!solids.may_touch(centre, centre, g.dx)) return;
        const int o = solids.nearest_index(centre, 0);
        if (o < 0 || !solids.obstacle(size_t(o)).deforming()) return;
        double open[2] = {0, 0};
        for (int e = 0; e < 2; ++e) {
            const int at = e == 0 ? 0 : SolidStep::kSamples;
            for (int sz = 0; sz < 4; ++sz)
                for (int sy = 0; sy < 4; ++sy)
                    for (int sx = 0; sx < 4; ++sx) {
                        const Vec3d p = g.origin + Vec3d(ijk.x + (sx + 0.5) / 4, ijk.y + (sy + 0.5) / 4, ijk.z + (sz + 0.5) / 4) * g.dx;
                        open[e] += std::clamp(0.5 + solids.phi(p, at) / h, 0.0, 1.0) / 64.0;
                    }
        }
        out.source[c] = float(scale * (open[1] - open[0]));
    }, 256);
}
}  // namespace

void build_solid_grid(const SolidStep& solids, const DomainSides& sides, bool cut_cells,
                      const GridSpec& g, SolidGrid& out, const InflowClips* clips) {
    const Index3 n = g.n;
    out.has_obstacles = !solids.empty();
    out.has_solid_velocity = out.has_obstacles || sides.any_inflow();
    if (out.weights.u.size() != g.face_size(0)) out.weights = FaceWeights(g, 1.0f);
    // Without obstacles or inflow sides every closed face is a wall at rest: no solid
    // velocities, open fractions or distances are stored (21 B a cell), and every reader
    // goes by has_obstacles / has_solid_velocity.
    if (out.has_solid_velocity) {
        if (out.velocity.u.size() != g.face_size(0)) out.velocity.resize(g);
        out.velocity.fill(0.0f);
    } else {
        out.velocity = MacVelocity{};
    }
    constexpr float kFar = 1e30f;
    const int mid = SolidStep::kSamples / 2;

    if (!out.has_obstacles) {
        for (int a = 0; a < 3; ++a) out.weights[a].fill(1.0f);
        out.open = {};
        out.center_phi = {};
        out.node_phi = {};
        out.source = {};
    } else {
        if (out.open.size() != n) { out.open.resize(n); out.center_phi.resize(n); }
        // Solid SDF at the grid nodes, evaluated only near an obstacle.
        const Index3 nn{n.x + 1, n.y + 1, n.z + 1};
        Array3<float>& node = out.node_phi;  // kept: moving obstacles rebuild it every substep
        if (node.size() != nn) node.resize(nn);
        const double reach = 2.0 * g.dx;
        parallel_rows(nn.y, nn.z, [&](int j, int k) {
            for (int i = 0; i < nn.x; ++i) {
                const Vec3d p = g.origin + Vec3d(i, j, k) * g.dx;
                node(i, j, k) = solids.may_touch(p, p, reach) ? float(solids.phi(p, mid)) : kFar;
            }
        });
        parallel_for_each(n.count(), [&](size_t c) {
            const auto [i, j, k] = unflat_index(n, c);
            double s = 0;
            for (int q = 0; q < 8; ++q) s += node(i + (q & 1), j + ((q >> 1) & 1), k + ((q >> 2) & 1));
            out.center_phi[c] = float(s / 8);
        }, 8192);
        for (int a = 0; a < 3; ++a) {
            const int b = (a + 1) % 3, c = (a + 2) % 3;
            const Index3 fs = g.face_size(a);
            Array3<float>& w = out.weights[a];
            parallel_rows(fs.y, fs.z, [&](int j, int k) {
                for (int i = 0; i < fs.x; ++i) {
                    Index3 f{i, j, k};
                    if (cut_cells) {
                        auto corner = [&](int db, int dc) {
                            Index3 q = f;
                            q[b] += db;
                            q[c] += dc;
                            return double(node(q.x, q.y, q.z));
                        };
                        w(i, j, k) = float(open_area_fraction(corner(0, 0), corner(1, 0), corner(0, 1), corner(1, 1)));
                    } else {
                        Index3 lo = f;
                        lo[a] -= 1;
                        const bool solid_lo = lo[a] >= 0 && out.center_phi(lo.x, lo.y, lo.z) < 0;
                        const bool solid_hi = f[a] < n[a] && out.center_phi(i, j, k) < 0;
                        w(i, j, k) = (solid_lo || solid_hi) ? 0.0f : 1.0f;
                    }
                }
            });
        }
        // Open volume: the share of 4³ sample points outside the solids, by the exact SDF
        // (seeding uses it too). The mean of the face fractions is off by a particle or more
        // per cell at curved walls, and a sphere can bulge into a cell without reaching any
        // of its faces' corners; both matter to the fill of part-solid cells.
        parallel_for_each(n.count(), [&](size_t cc) {
            const auto [i, j, k] = unflat_index(n, cc);
            if (!cut_cells) { out.open[cc] = out.center_phi[cc] < 0 ? 0.0f : 1.0f; return; }
            const double faces = out.weights.u(i, j, k) + out.weights.u(i + 1, j, k) + out.weights.v(i, j, k) +
                                 out.weights.v(i, j + 1, k) + out.weights.w(i, j, k) + out.weights.w(i, j, k + 1);
            if (faces <= 0) { out.open[cc] = 0.0f; return; }
            if (faces >= 6 && out.center_phi[cc] > 0.9 * g.dx) { out.open[cc] = 1.0f; return; }
            int outside = 0;
            for (int sz = 0; sz < 4; ++sz)
                for (int sy = 0; sy < 4; ++sy)
                    for (int sx = 0; sx < 4; ++sx) {
                        const Vec3d p = g.origin + Vec3d(i + (sx + 0.5) / 4, j + (sy + 0.5) / 4, k + (sz + 0.5) / 4) * g.dx;
                        outside += solids.phi(p, mid) > 0;
                    }
            out.open[cc] = std::max(float(outside) / 64.0f, 1e-3f);
        }, 1024);
        // Solid velocity on faces that are not fully open.
            for (int a = 0; a < 3; ++a) {
            const Index3 fs = g.face_size(a);
            parallel_rows(fs.y, fs.z, [&](int j, int k) {
                for (int i = 0; i < fs.x; ++i) {
                    if (out.weights[a](i, j, k) >= 1.0f) continue;
                    const Vec3d p = g.face_center(a, i, j, k);
                    if (!solids.may_touch(p, p, g.dx)) continue;
                    out.velocity[a](i, j, k) = float(solids.velocity(p)[a]);
                    // A deforming obstacle's part of the flux is the cells' source below.
                    const int o = solids.nearest_index(p, 0);
                    if (o >= 0 && solids.obstacle(size_t(o)).deforming()) out.velocity[a](i, j, k) = 0.0f;
                }
            });
        }
        deforming_source(solids, g, out);
    }
    // Domain sides: closed walls at rest (an inflow's with its velocity), unless declared open.
    close_domain_walls(sides, out.weights, out.has_solid_velocity ? &out.velocity : nullptr, &g, clips);
}

}  // namespace flipsim

namespace flipsim {

void extend_liquid_into_solids(const SolidGrid& solid, const Vec3d& up, double dx, CellLabels& labels,
                               Array3<float>& phi) {
    if (!solid.has_obstacles) return;
    const Index3 n = labels.size();
    // valid: 1 = outside the solid (or filled in by an earlier layer), 0 = still to be filled.
    std::vector<uint8_t> valid(n.count()), next;
    parallel_for_each(n.count(), [&](size_t c) {
        valid[c] = !(solid.center_phi[c] < 0) || solid.open[c] <= 0.0f;
    }, 16384);
    // Real air: AIR cells whose centre is outside every solid. Away from it (deep in the liquid)
    // the level set next to a solid is unreliable (its kernel sees the solid as empty), and a
    // wet neighbour is all it takes to be wet.
    std::vector<uint8_t> near_air(n.count());
    parallel_for_each(n.count(), [&](size_t c) {
        const Index3 me = unflat_index(n, c);
        uint8_t near = 0;
        for (int dk = -1; dk <= 1 && !near; ++dk)
            for (int dj = -1; dj <= 1 && !near; ++dj)
                for (int di = -1; di <= 1 && !near; ++di) {
                    const int i = me.x + di, j = me.y + dj, k = me.z + dk;
                    if (labels.in_bounds(i, j, k) && labels(i, j, k) == kAir && !(solid.center_phi(i, j, k) < 0)) near = 1;
                }
        near_air[c] = near;
    }, 4096);
    std::vector<float> new_phi(n.count());
    for (int layer = 0; layer < 2; ++layer) {
        next = valid;
        parallel_for_each(n.count(), [&](size_t c) {
            if (valid[c]) return;
            const Index3 me = unflat_index(n, c);
            double best = 1e30;
            int count = 0;
            for (int a = 0; a < 3; ++a)
                for (int side = 0; side < 2; ++side) {
                    Index3 nb = me, face = me;
                    nb[a] += side ? 1 : -1;
                    if (side) face[a] += 1;
                    if (nb[a] < 0 || nb[a] >= n[a]) continue;
                    if (solid.weights[a](face.x, face.y, face.z) <= 0.0f) continue;
                    const size_t q = flat_index(n, nb.x, nb.y, nb.z);
                    if (!valid[q] && labels[q] != kFluid) continue;
                    ++count;
                    // Resting liquid's φ grows along `up`: a cell above its source is drier.
                    const double rise = side ? -up[a] : up[a];
                    // A FLUID cell whose own centre is in the solid has an unreliable φ, but
                    // it holds liquid: at least half a cell of it.
                    double pq = phi[q];
                    if (!valid[q]) pq = std::min(pq, -0.5 * dx);
                    best = std::min(best, pq + dx * rise);
                }
            if (count == 0) return;
            if (!near_air[c]) best = std::min(best, -dx);
            new_phi[c] = float(best);
            next[c] = 2;  // filled in this layer
        }, 4096);
        parallel_for_each(n.count(), [&](size_t c) {
            if (next[c] != 2) return;
            phi[c] = new_phi[c];
            if (new_phi[c] < 0 && labels[c] != kFluid) labels[c] = kFluid;
            next[c] = 1;
        }, 16384);
        valid.swap(next);
    }
}

}  // namespace flipsim

namespace flipsim {

void constrain_velocity_at_solids(const SolidStep& solids, const SolidGrid& solid, const GridSpec& g,
                                  MacVelocity& vel, MacVelocity& before) {
    if (!solid.has_obstacles) return;
    const int mid = SolidStep::kSamples / 2;
    const double h = 0.05 * g.dx;
    before = vel;  // every face reads the field as it was (Jacobi), whatever the axis order
    for (int a = 0; a < 3; ++a) {
        const Index3 fs = g.face_size(a);
        const Array3<float>& w = solid.weights[a];
        parallel_rows(fs.y, fs.z, [&](int j, int k) {
            for (int i = 0; i < fs.x; ++i) {
                if (w(i, j, k) > 0.0f) continue;
                const Index3 q{i, j, k};
                if (q[a] == 0 || q[a] == fs[a] - 1) continue;  // domain walls: the axis component is the normal
                const Vec3d p = g.face_center(a, i, j, k);
                if (!solids.may_touch(p, p, 2 * g.dx) || !(solids.phi(p, mid) > -2 * g.dx)) continue;
                const Vec3d v = sample_velocity(before, g, p);
                const Vec3d n = solids.normal(p, h, mid);
                const Vec3d vs = solids.velocity(p);
                vel[a](i, j, k) = float((v - n * (dot(v, n) - dot(vs, n)))[a]);
            }
        });
    }
}

void release_obstacle_faces(const SolidGrid& solid, const GridSpec& g, FaceFlags& valid) {
    if (!solid.has_obstacles) return;
    for (int a = 0; a < 3; ++a) {
        const Index3 fs = g.face_size(a);
        const Array3<float>& w = solid.weights[a];
        parallel_rows(fs.y, fs.z, [&](int j, int k) {
            for (int i = 0; i < fs.x; ++i) {
                const Index3 q{i, j, k};
                if (q[a] == 0 || q[a] == fs[a] - 1) continue;
                if (w(i, j, k) <= 0.0f) valid[a](i, j, k) = 0;
            }
        });
    }
}

}  // namespace flipsim
