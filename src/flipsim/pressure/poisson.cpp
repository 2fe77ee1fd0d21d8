#include "flipsim/pressure/poisson.h"

#include <algorithm>
#include <atomic>

#include "flipsim/core/heap.h"
#include "flipsim/core/parallel.h"

namespace flipsim {

namespace {
int find_root(std::vector<int32_t>& parent, int32_t x) {
    while (parent[size_t(x)] != x) {
        parent[size_t(x)] = parent[size_t(parent[size_t(x)])];
        x = parent[size_t(x)];
    }
    return x;
}
}  // namespace

void build_poisson(const CellLabels& labels, const Array3<float>& phi,
                   const MacArrays<float>& weights, const PoissonOptions& opt, PoissonSystem& A) {
    const Index3 n = labels.size();
    A.n = n;
    A.bodies.clear();
    // Unknowns in cell order: count per x-row, prefix sums, then each row numbers its own.
    const size_t rows = size_t(n.y) * size_t(n.z);
    std::vector<uint32_t>& row_start = A.build_row_start;
    row_start.resize(rows + 1);
    A.unknown_of_cell.resize(n.count());
    parallel_for_each(rows, [&](size_t r) {
        const uint8_t* row = &labels[r * size_t(n.x)];
        uint32_t cnt = 0;
        for (int i = 0; i < n.x; ++i) cnt += row[i] == kFluid;
        row_start[r + 1] = cnt;
    }, 64);
    row_start[0] = 0;
    for (size_t r = 0; r < rows; ++r) row_start[r + 1] += row_start[r];
    const size_t m = row_start[rows];
    resize_tight(A.cell_of_unknown, m);
    parallel_for_each(rows, [&](size_t r) {
        const size_t base = r * size_t(n.x);
        uint32_t u = row_start[r];
        for (int i = 0; i < n.x; ++i) {
            const size_t c = base + size_t(i);
            if (labels[c] == kFluid) {
                A.unknown_of_cell[c] = int32_t(u);
                A.cell_of_unknown[u++] = uint32_t(c);
            } else {
                A.unknown_of_cell[c] = -1;
            }
        }
    }, 64);
    // Every entry below is written by the coefficient pass, so the arrays are only resized.
    resize_tight(A.diag, m);
    for (int a = 0; a < 3; ++a) {
        resize_tight(A.plus[a], m);
        resize_tight(A.nbr_plus[a], m);
        resize_tight(A.nbr_minus[a], m);
        resize_tight(A.theta[a][0], m);
        resize_tight(A.theta[a][1], m);
        for (int side = 0; side < 2; ++side) {
            if (opt.curvature) resize_tight(A.jump[a][side], m);
            else A.jump[a][side].clear();
        }
    }
    if (opt.curvature) resize_tight(A.jump_rhs, m);
    else A.jump_rhs.clear();
    const bool tension = opt.curvature != nullptr;
    std::vector<uint8_t>& touches_air = A.build_touches_air;
    resize_tight(touches_air, m);

    // The coefficients, row by row through plain pointers: each face's weight, label, unknown
    // and phi from the rows around (j, k), not from three-index lookups.
    parallel_rows(n.y, n.z, [&](int j, int k) {
        const size_t sy = size_t(n.x), sz = sy * size_t(n.y);
        const size_t base = flat_index(n, 0, j, k);
        const uint8_t* lab = labels.data();
        const int32_t* uoc = A.unknown_of_cell.data();
        const float* ph = phi.data();
        // Face weights: x faces i and i + 1 of row (j, k); y faces of rows j and j + 1; z faces
        // of slabs k and k + 1 (each component's array has one more face along its axis).
        const float* wx = &weights[0](0, j, k);
        const float* wym = &weights[1](0, j, k);
        const float* wyp = &weights[1](0, j + 1, k);
        const float* wzm = &weights[2](0, j, k);
        const float* wzp = &weights[2](0, j, k + 1);
        float* plus[3] = {A.plus[0].data(), A.plus[1].data(), A.plus[2].data()};
        int32_t* nplus[3] = {A.nbr_plus[0].data(), A.nbr_plus[1].data(), A.nbr_plus[2].data()};
        int32_t* nminus[3] = {A.nbr_minus[0].data(), A.nbr_minus[1].data(), A.nbr_minus[2].data()};
        float* theta[3][2] = {{A.theta[0][0].data(), A.theta[0][1].data()},
                              {A.theta[1][0].data(), A.theta[1][1].data()},
                              {A.theta[2][0].data(), A.theta[2][1].data()}};
        const double phi_snap = opt.theta_min * opt.dx;  // 0 without dx
        const bool ghost = opt.ghost_fluid;
        const double theta_min = opt.theta_min;
        for (int i = 0; i < n.x; ++i) {
            const size_t c = base + size_t(i);
            const int32_t uu = uoc[c];
            if (uu < 0) continue;
            const size_t u = size_t(uu);
            bool air = false;
            for (int a = 0; a < 3; ++a) {
                plus[a][u] = 0.0f;
                nplus[a][u] = -1;
                nminus[a][u] = -1;
            }
            double phi_i = ph[c];
            if (phi_i < 0.0) phi_i = std::min(phi_i, -phi_snap);
            double d = 0.0, jr = 0.0;
            // Face (a, side) with weight w to the neighbour cell nc (outside the domain: air).
            auto face = [&](int a, int side, double w, bool outside, size_t nc) {
                theta[a][side][u] = 0.0f;
                if (tension) A.jump[a][side][u] = 0.0f;
                if (w <= 0.0) return;
                // An open face on the domain side leads to air outside (p = 0 beyond the side).
                const uint8_t lb = outside ? uint8_t(kAir) : lab[nc];
                if (lb == kFluid) {
                    d += w;
                    const int32_t v = uoc[nc];
                    if (side == 1) { plus[a][u] = -float(w); nplus[a][u] = v; }
                    else nminus[a][u] = v;
                } else if (lb == kAir) {
                    double th = 1.0;
                    if (ghost && !outside) {
                        const double phi_j = phi_snap > 0.0 ? std::max(double(ph[nc]), phi_snap) : double(ph[nc]);
                        if (phi_i >= 0.0) th = theta_min;         // surface at the centre
                        else if (phi_j < 0.0) th = 1.0;           // surface beyond the air centre
                        else th = phi_i / (phi_i - phi_j);
                        th = std::clamp(th, theta_min, 1.0);
                    }
                    // Stored in single precision; the diagonal uses the stored value, so the
                    // matrix and the gradient update (which reads it back) stay consistent.
                    const float thf = float(th);
                    theta[a][side][u] = thf;
                    d += w / double(thf);
                    air = true;
                    // The Laplace pressure where the surface crosses the face (not beyond the
                    // domain's open sides, where the air is the outside's).
                    if (tension && !outside) {
                        const Array3<float>& kap = *opt.curvature;
                        const double kg = (1.0 - double(thf)) * double(kap[c]) + double(thf) * double(kap[nc]);
                        const float q = float(opt.jump_per_curvature * kg);
                        A.jump[a][side][u] = q;
                        jr += w * double(q) / double(thf);
                    }
                }
            };
            face(0, 0, wx[i], i == 0, c - 1);
            face(0, 1, wx[i + 1], i + 1 == n.x, c + 1);
            face(1, 0, wym[i], j == 0, c - sy);
            face(1, 1, wyp[i], j + 1 == n.y, c + sy);
            face(2, 0, wzm[i], k == 0, c - sz);
            face(2, 1, wzp[i], k + 1 == n.z, c + sz);
            if (d == 0.0) {
                // Solids close this cell on every side: no face uses its pressure. Decouple it
                // (q = b) rather than count it as an air-free region, which would keep the
                // multigrid from being used for the whole solve.
                d = 1.0;
                air = true;
            }
            touches_air[u] = air ? 1 : 0;
            A.diag[u] = d;
            if (tension) A.jump_rhs[u] = jr;
        }
    });

    // Regions with no air cell are singular (pure Neumann). Pin each one's lowest unknown to
    // p = 0 and decouple it; poisson_rhs removes the region's mean so the system is compatible.
    // Every union points the larger root at the smaller, so each region's root is its lowest
    // unknown whatever the order of the unions: the result does not depend on the threads.
    // Unknowns coupled along x are consecutive: each run of them starts as one set, its first
    // unknown the parent of all. Along y and z, a coupling whose x-predecessor pair is coupled
    // the same way joins sets already joined, so only the first of each run of them is tried.
    constexpr size_t kGrain = 8192;
    std::vector<int32_t>& parent = A.build_parent;
    resize_tight(parent, m);
    const int32_t* xminus = A.nbr_minus[0].data();
    parallel_chunks(m, kGrain, [&](size_t b, size_t e) {
        // The run that enters the chunk began before it (within one row of cells).
        int32_t run = int32_t(b);
        while (run > 0 && xminus[run] == run - 1) --run;
        for (size_t u = b; u < e; ++u) {
            if (!(u > 0 && xminus[u] == int32_t(u - 1))) run = int32_t(u);
            parent[u] = run;
        }
    });
    // The y and z couplings that may join two sets, found in parallel (in chunk order), then
    // joined one after another: a few per run of cells, not one per unknown.
    const int32_t* const plus_nb[2] = {A.nbr_plus[1].data(), A.nbr_plus[2].data()};
    const size_t chunks = (m + kGrain - 1) / kGrain;
    std::vector<std::vector<std::pair<int32_t, int32_t>>>& pairs = A.build_joins;
    if (pairs.size() < chunks) pairs.resize(chunks);  // kept: their storage is reused
    parallel_chunks(m, kGrain, [&](size_t b, size_t e) {
        std::vector<std::pair<int32_t, int32_t>>& mine = pairs[b / kGrain];
        mine.clear();
        for (size_t u = b; u < e; ++u) {
            const bool x_run = u > 0 && xminus[u] == int32_t(u - 1);
            for (const int32_t* nb : plus_nb) {
                const int32_t v = nb[u];
                // v > u (a +y or +z neighbour comes later in cell order), so v - 1 >= 0 and -1
                // (no neighbour) never matches it.
                if (v >= 0 && !(x_run && nb[u - 1] == v - 1 && xminus[v] == v - 1)) mine.push_back({int32_t(u), v});
            }
        }
    });
    for (size_t c = 0; c < chunks; ++c)
        for (const auto& [u, v] : pairs[c]) {
            const int ru = find_root(parent, u), rv = find_root(parent, v);
            if (ru != rv) parent[size_t(std::max(ru, rv))] = std::min(ru, rv);
        }
    // Each unknown's root (read-only walks of the finished forest) into neumann_region; then
    // the roots of regions with an air face, and the regions without one.
    std::vector<uint8_t>& root_has_air = A.build_root_has_air;
    resize_tight(root_has_air, m);
    resize_tight(A.neumann_region, m);
    parallel_chunks(m, kGrain, [&](size_t b, size_t e) {
        for (size_t u = b; u < e; ++u) {
            // parent[u] <= u: one found in this chunk already holds its root.
            int32_t r = parent[u];
            if (size_t(r) >= b && r != int32_t(u)) r = A.neumann_region[size_t(r)];
            while (parent[size_t(r)] != r) r = parent[size_t(r)];
            A.neumann_region[u] = r;
            root_has_air[u] = 0;
        }
    });
    parallel_chunks(m, kGrain, [&](size_t b, size_t e) {
        for (size_t u = b; u < e; ++u)
            if (touches_air[u]) std::atomic_ref<uint8_t>(root_has_air[size_t(A.neumann_region[u])]).store(1, std::memory_order_relaxed);
    });
    const size_t pinned = parallel_reduce_chunks(
        m, kGrain, size_t(0),
        [&](size_t b, size_t e) {
            size_t count = 0;
            for (size_t u = b; u < e; ++u) {
                const int32_t r = A.neumann_region[u];
                if (root_has_air[size_t(r)]) A.neumann_region[u] = -1;
                else count += r == int32_t(u);
            }
            return count;
        },
        [](size_t x, size_t y) { return x + y; });
    A.neumann_free = pinned == 0;
    if (A.neumann_free) return;
    for (size_t u = 0; u < m; ++u) {
        if (A.neumann_region[u] != int32_t(u)) continue;
        A.diag[u] = 1.0;
        for (int a = 0; a < 3; ++a) {
            const int32_t vp = A.nbr_plus[a][u], vm = A.nbr_minus[a][u];
            if (vp >= 0) { A.nbr_minus[a][size_t(vp)] = -1; A.plus[a][u] = 0; A.nbr_plus[a][u] = -1; }
            if (vm >= 0) { A.plus[a][size_t(vm)] = 0; A.nbr_plus[a][size_t(vm)] = -1; A.nbr_minus[a][u] = -1; }
        }
    }
}

double face_flux(const MacVelocity& vel, const MacArrays<float>& weights, const MacVelocity* solid,
                 int a, int i, int j, int k) {
    const double u = vel[a](i, j, k);
    if (!solid) return u;
    const double w = weights[a](i, j, k);
    return w * u + (1.0 - w) * double((*solid)[a](i, j, k));
}

double net_flux(const MacVelocity& vel, const MacArrays<float>& weights, const MacVelocity* solid,
                int i, int j, int k) {
    return face_flux(vel, weights, solid, 0, i + 1, j, k) - face_flux(vel, weights, solid, 0, i, j, k) +
           face_flux(vel, weights, solid, 1, i, j + 1, k) - face_flux(vel, weights, solid, 1, i, j, k) +
           face_flux(vel, weights, solid, 2, i, j, k + 1) - face_flux(vel, weights, solid, 2, i, j, k);
}

void poisson_rhs(const PoissonSystem& A, const MacVelocity& vel, const MacArrays<float>& weights,
                 std::vector<double>& b, const MacVelocity* solid) {
    const size_t m = A.size();
    const Index3 n = A.n;
    resize_tight(b, m);
    if (A.build_row_start.size() != size_t(n.y) * size_t(n.z) + 1) {  // A not from build_poisson
        parallel_for_each(m, [&](size_t u) {
            const auto [i, j, k] = unflat_index(n, A.cell_of_unknown[u]);
            b[u] = -net_flux(vel, weights, solid, i, j, k);
        }, 4096);
    } else {
        // Row by row: a row's unknowns are numbered consecutively, and its faces are rows of
        // the face arrays (net_flux's terms in its order).
        parallel_rows(n.y, n.z, [&](int j, int k) {
            const size_t r = size_t(j) + size_t(n.y) * size_t(k);
            uint32_t u = A.build_row_start[r];
            if (u == A.build_row_start[r + 1]) return;
            const int32_t* uoc = A.unknown_of_cell.data() + flat_index(n, 0, j, k);
            const float* f[3][2] = {{&vel[0](0, j, k), &vel[0](1, j, k)},
                                    {&vel[1](0, j, k), &vel[1](0, j + 1, k)},
                                    {&vel[2](0, j, k), &vel[2](0, j, k + 1)}};
            const float* w[3][2] = {{&weights[0](0, j, k), &weights[0](1, j, k)},
                                    {&weights[1](0, j, k), &weights[1](0, j + 1, k)},
                                    {&weights[2](0, j, k), &weights[2](0, j, k + 1)}};
            const float* sv[3][2] = {};
            if (solid)
                for (int a = 0; a < 3; ++a) {
                    sv[a][0] = &(*solid)[a](0, j, k);
                    sv[a][1] = a == 0 ? &(*solid)[0](1, j, k) : a == 1 ? &(*solid)[1](0, j + 1, k) : &(*solid)[2](0, j, k + 1);
                }
            auto flux = [&](int a, int side, int i) {  // face_flux
                const double v = f[a][side][i];
                if (!solid) return v;
                const double wf = w[a][side][i];
                return wf * v + (1.0 - wf) * double(sv[a][side][i]);
            };
            for (int i = 0; i < n.x; ++i) {
                if (uoc[i] < 0) continue;
                b[u++] = -(flux(0, 1, i) - flux(0, 0, i) + flux(1, 1, i) - flux(1, 0, i) + flux(2, 1, i) - flux(2, 0, i));
            }
        });
    }
    // The surface's pressure q_Γ moves to the right-hand side: w (q_i − q_Γ) / θ across each air face.
    if (!A.jump_rhs.empty()) parallel_for_each(m, [&](size_t u) { b[u] += A.jump_rhs[u]; }, 8192);
    make_compatible(A, b);
}

void make_compatible(const PoissonSystem& A, std::vector<double>& b) {
    // Air-free regions: remove the mean (serial sums, deterministic) and zero the pinned row.
    const size_t m = A.size();
    if (A.neumann_free) return;  // the usual case: every region touches air, nothing to allocate
    std::vector<double> sum(m, 0.0);
    std::vector<uint32_t> cnt(m, 0);
    for (size_t u = 0; u < m; ++u) {
        const int32_t r = A.neumann_region[u];
        if (r < 0) continue;
        sum[size_t(r)] += b[u];
        ++cnt[size_t(r)];
    }
    for (size_t u = 0; u < m; ++u) {
        const int32_t r = A.neumann_region[u];
        if (r < 0) continue;
        b[u] = r == int32_t(u) ? 0.0 : b[u] - sum[size_t(r)] / cnt[size_t(r)];
    }
}

void body_loads(const PoissonSystem& A, std::span<const double> x, BodyLoads& out) {
    out.resize(A.bodies.size());
    for (size_t b = 0; b < A.bodies.size(); ++b) {
        const BodyCoupling& c = A.bodies[b];
        std::array<double, 6> g{};
        for (size_t e = 0; e < c.unknowns.size(); ++e)
            for (int d = 0; d < 6; ++d) g[size_t(d)] += c.j[e][size_t(d)] * x[size_t(c.unknowns[e])];
        for (int r = 0; r < 6; ++r) {
            double h = 0;
            for (int d = 0; d < 6; ++d) h += c.K[r][d] * g[size_t(d)];
            out[b][size_t(r)] = h;
        }
    }
}

void apply_poisson_range(const PoissonSystem& A, std::span<const double> x, std::span<double> y,
                         size_t begin, size_t end, const BodyLoads* loads) {
    for (size_t u = begin; u < end; ++u) {
        double s = A.diag[u] * x[u];
        for (int a = 0; a < 3; ++a) {
            const int32_t vp = A.nbr_plus[a][u];
            if (vp >= 0) s += A.plus[a][u] * x[size_t(vp)];
            const int32_t vm = A.nbr_minus[a][u];
            if (vm >= 0) s += A.plus[a][size_t(vm)] * x[size_t(vm)];
        }
        y[u] = s;
    }
    if (!loads) return;
    for (size_t b = 0; b < A.bodies.size(); ++b) {
        const BodyCoupling& c = A.bodies[b];
        const std::array<double, 6>& h = (*loads)[b];
        auto e = std::lower_bound(c.unknowns.begin(), c.unknowns.end(), int32_t(begin));
        for (; e != c.unknowns.end() && size_t(*e) < end; ++e) {
            const std::array<double, 6>& j = c.j[size_t(e - c.unknowns.begin())];
            double s = 0;
            for (int d = 0; d < 6; ++d) s += j[size_t(d)] * h[size_t(d)];
            y[size_t(*e)] += s;
        }
    }
}

void apply_poisson(const PoissonSystem& A, std::span<const double> x, std::span<double> y) {
    BodyLoads loads;
    if (!A.bodies.empty()) body_loads(A, x, loads);
    const BodyLoads* l = A.bodies.empty() ? nullptr : &loads;
    parallel_chunks(A.size(), 4096, [&](size_t b, size_t e) { apply_poisson_range(A, x, y, b, e, l); });
}

void subtract_pressure_gradient(const PoissonSystem& A, std::span<const double> p,
                                const MacArrays<float>& weights, MacVelocity& vel) {
    const Index3 n = A.n;
    for (int a = 0; a < 3; ++a) {
        Index3 fs = n;
        fs[a] += 1;
        Array3<float>& u = vel[a];
        const Array3<float>& w = weights[a];
        const bool counted = A.build_row_start.size() == size_t(n.y) * size_t(n.z) + 1;
        auto row_has_fluid = [&](int j, int k) {
            if (j < 0 || k < 0 || j >= n.y || k >= n.z) return false;
            const size_t r = size_t(j) + size_t(n.y) * size_t(k);
            return A.build_row_start[r + 1] > A.build_row_start[r];
        };
        const int32_t* uoc = A.unknown_of_cell.data();
        const bool tension = !A.jump_rhs.empty();
        parallel_rows(fs.y, fs.z, [&](int j, int k) {
            // A face row beside no FLUID cell row has no face to update.
            if (counted && !row_has_fluid(j, k) && !(a == 1 && row_has_fluid(j - 1, k)) &&
                !(a == 2 && row_has_fluid(j, k - 1)))
                return;
            // The cell rows below and above the face row (x faces: the one row, cells i - 1
            // and i); null beyond the domain side, where air lies (build_poisson gave it a θ).
            const int32_t* below = nullptr;
            const int32_t* above = nullptr;
            if (a == 0) {
                below = above = uoc + flat_index(n, 0, j, k);
            } else if (a == 1) {
                if (j > 0) below = uoc + flat_index(n, 0, j - 1, k);
                if (j < n.y) above = uoc + flat_index(n, 0, j, k);
            } else {
                if (k > 0) below = uoc + flat_index(n, 0, j, k - 1);
                if (k < n.z) above = uoc + flat_index(n, 0, j, k);
            }
            const float* wr = &w(0, j, k);
            for (int i = 0; i < fs.x; ++i) {
                if (wr[i] <= 0.0f) continue;
                int32_t ul, uh;
                if (a == 0) {
                    ul = i > 0 ? below[i - 1] : -1;
                    uh = i < n.x ? above[i] : -1;
                } else {
                    ul = below ? below[i] : -1;
                    uh = above ? above[i] : -1;
                }
                if (ul < 0 && uh < 0) continue;
                double grad;
                if (ul >= 0 && uh >= 0) {
                    grad = p[size_t(uh)] - p[size_t(ul)];
                } else if (ul >= 0) {  // air (ghost pressure) or solid above
                    const double th = A.theta[a][1][size_t(ul)];
                    if (th <= 0.0) continue;
                    const double qg = tension ? double(A.jump[a][1][size_t(ul)]) : 0.0;
                    grad = (qg - p[size_t(ul)]) / th;
                } else {
                    const double th = A.theta[a][0][size_t(uh)];
                    if (th <= 0.0) continue;
                    const double qg = tension ? double(A.jump[a][0][size_t(uh)]) : 0.0;
                    grad = (p[size_t(uh)] - qg) / th;
                }
                u(i, j, k) -= float(grad);
            }
        });
    }
}

}  // namespace flipsim
