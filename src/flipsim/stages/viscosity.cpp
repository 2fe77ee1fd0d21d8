#include "flipsim/stages/viscosity.h"

#include <algorithm>
#include <cmath>

#include "flipsim/core/parallel.h"
#include "flipsim/grid/cell_box.h"

namespace flipsim {

namespace {

constexpr double kMassFloor = 1e-6;  ///< of ρ, on solved faces whose control volume holds no liquid

Index3 unit(int a) {
    Index3 e{0, 0, 0};
    e[a] = 1;
    return e;
}

size_t stride(Index3 size, int a) { return a == 0 ? 1 : (a == 1 ? size_t(size.x) : size_t(size.x) * size_t(size.y)); }

/// Sizes `a` without clearing it when it already has that size: every entry is written before
/// it is read, and clearing the dozen arrays each substep cost more than a CG iteration.
template <class T>
void ensure(Array3<T>& a, Index3 size) {
    if (a.size() != size) a.resize(size);
}

/// The edge array along axis c spans the cells' nodes on the other two axes.
Index3 edge_size(Index3 n, int c) {
    Index3 s = n;
    for (int a = 0; a < 3; ++a)
        if (a != c) s[a] += 1;
    return s;
}

/// body(i, j, k) over every entry of an array of `size`, by rows in parallel.
template <class F>
void for_all(Index3 size, F&& body) {
    parallel_rows(size.y, size.z, [&](int j, int k) {
        for (int i = 0; i < size.x; ++i) body(i, j, k);
    });
}

/// A box of array indices, [lo, hi) per axis.
struct Range {
    Index3 lo, hi;
};

/// body(i, j, k) over the box, by rows in fixed chunks (in parallel).
template <class F>
void for_range(const Range& r, F&& body) {
    const int ny = r.hi.y - r.lo.y, nz = r.hi.z - r.lo.z;
    if (ny <= 0 || nz <= 0 || r.hi.x <= r.lo.x) return;
    parallel_rows(ny, nz, [&](int j, int k) {
        for (int i = r.lo.x; i < r.hi.x; ++i) body(i, r.lo.y + j, r.lo.z + k);
    });
}

/// Σ of f(i, j, k) over the box, by rows in fixed chunks combined in order (any thread count).
template <class F>
double range_sum(const Range& r, F&& f) {
    const int ny = r.hi.y - r.lo.y, nz = r.hi.z - r.lo.z;
    if (ny <= 0 || nz <= 0 || r.hi.x <= r.lo.x) return 0.0;
    return parallel_reduce_chunks(
        size_t(ny) * size_t(nz), 8, 0.0,
        [&](size_t b, size_t e) {
            double s = 0;
            for (size_t row = b; row < e; ++row) {
                const int j = r.lo.y + int(row % size_t(ny)), k = r.lo.z + int(row / size_t(ny));
                for (int i = r.lo.x; i < r.hi.x; ++i) s += f(i, j, k);
            }
            return s;
        },
        [](double x, double y) { return x + y; });
}

/// The boxes the solve works in: everything with liquid lies inside; outside it all weights
/// and masses are zero, so the solve never reads there (what the arrays hold there is stale).
struct Boxes {
    Range cells, edges[3], faces[3];
};

/// Stresses W·D(x) at the cell centres and the interior edges.
void stresses(const MacArrays<double>& x, const GridSpec& g, const Boxes& box, ViscosityScratch& sc) {
    const double inv_dx = 1.0 / g.dx;
    for (int a = 0; a < 3; ++a) {
        const Array3<double>& xa = x[a];
        const size_t sa = stride(xa.size(), a);
        Array3<double>& s = sc.cell_s[a];
        for_range(box.cells, [&](int i, int j, int k) {
            const float w = sc.cell_w(i, j, k);
            const size_t f = xa.flat(i, j, k);
            s(i, j, k) = w == 0.0f ? 0.0 : double(w) * (xa[f + sa] - xa[f]) * inv_dx;
        });
    }
    for (int c = 0; c < 3; ++c) {
        const int a = (c + 1) % 3, b = (c + 2) % 3;
        const Array3<double>& xa = x[a];
        const Array3<double>& xb = x[b];
        const size_t sab = stride(xa.size(), b), sba = stride(xb.size(), a);
        const Array3<float>& w = sc.edge_w[c];
        Array3<double>& s = sc.edge_s[c];
        for_range(box.edges[c], [&](int i, int j, int k) {
            const float we = w(i, j, k);
            if (we == 0.0f) {  // boundary edges hold 0 (their indices may lie off the face arrays)
                s(i, j, k) = 0.0;
                return;
            }
            const size_t fa = xa.flat(i, j, k), fb = xb.flat(i, j, k);
            s(i, j, k) = double(we) * 0.5 * ((xa[fa] - xa[fa - sab]) + (xb[fb] - xb[fb - sba])) * inv_dx;
        });
    }
}

/// The two other axes of a face's axis a, and the edge arrays (along the third) they pair with.
struct AxisPlan {
    int others[2], oc[2];
    explicit AxisPlan(int a) {
        for (int t = 0, b = 0; b < 3; ++b)
            if (b != a) {
                others[t] = b;
                oc[t++] = 3 - a - b;
            }
    }
};

/// (GᵀW D) at face (a; i, j, k) times dx: the stresses of the samples around it, differenced.
inline double face_div(const AxisPlan& plan, int a, int i, int j, int k, int na, const ViscosityScratch& sc) {
    const Array3<double>& cs = sc.cell_s[a];
    const Index3 idx{i, j, k};
    double div = 0.0;
    if (idx[a] > 0) {  // the cell below the face
        Index3 lo = idx;
        lo[a] -= 1;
        div += cs(lo.x, lo.y, lo.z);
    }
    if (idx[a] < na) div -= cs(i, j, k);
    for (int t = 0; t < 2; ++t) {
        const Array3<double>& es = sc.edge_s[plan.oc[t]];
        const size_t e = es.flat(i, j, k);
        div += 0.5 * (es[e] - es[e + stride(es.size(), plan.others[t])]);
    }
    return div;
}

/// y = mass_factor·m·x + Δt GᵀWG x on the solved faces (0 elsewhere), from the stresses of x.
void gather(const MacArrays<double>& x, double mass_factor, const GridSpec& g, double dt, const Boxes& box,
            ViscosityScratch& sc, MacArrays<double>& y) {
    const double k_s = dt / g.dx;
    for (int a = 0; a < 3; ++a) {
        const Array3<float>& m = sc.mass[a];
        const Array3<double>& xa = x[a];
        Array3<double>& ya = y[a];
        const int na = g.n[a];
        const AxisPlan plan(a);
        for_range(box.faces[a], [&](int i, int j, int k) {
            const size_t f = xa.flat(i, j, k);
            const float mf = m[f];
            if (mf == 0.0f) {
                ya[f] = 0.0;
                return;
            }
            ya[f] = mass_factor * double(mf) * xa[f] + k_s * face_div(plan, a, i, j, k, na, sc);
        });
    }
}

/// A closed face a rigid body moves: u_f = j·(v, w).
struct BodyFace {
    int axis;
    Index3 at;
    size_t flat;
    uint32_t body;
    std::array<double, 6> j;
};
using Vec6 = std::array<double, 6>;

double dot6(const Vec6& x, const Vec6& y) {
    double s = 0;
    for (int c = 0; c < 6; ++c) s += x[size_t(c)] * y[size_t(c)];
    return s;
}

/// Inverts the symmetric 6x6 matrix m on the free components (Gauss-Jordan with partial
/// pivoting), zero on the fixed ones.
std::array<Vec6, 6> inverse_free(std::array<Vec6, 6> m, const bool fixed[6]) {
    for (size_t r = 0; r < 6; ++r)
        if (fixed[r])
            for (size_t c = 0; c < 6; ++c) m[r][c] = m[c][r] = (r == c ? 1.0 : 0.0);
    std::array<Vec6, 6> inv{};
    for (size_t r = 0; r < 6; ++r) inv[r][r] = 1.0;
    for (size_t c = 0; c < 6; ++c) {
        size_t piv = c;
        for (size_t r = c + 1; r < 6; ++r)
            if (std::abs(m[r][c]) > std::abs(m[piv][c])) piv = r;
        std::swap(m[c], m[piv]);
        std::swap(inv[c], inv[piv]);
        const double d = m[c][c];
        if (d == 0.0) return {};  // singular: no preconditioning (the body keeps its velocity)
        for (size_t k = 0; k < 6; ++k) {
            m[c][k] /= d;
            inv[c][k] /= d;
        }
        for (size_t r = 0; r < 6; ++r) {
            if (r == c || m[r][c] == 0.0) continue;
            const double f = m[r][c];
            for (size_t k = 0; k < 6; ++k) {
                m[r][k] -= f * m[c][k];
                inv[r][k] -= f * inv[c][k];
            }
        }
    }
    for (size_t r = 0; r < 6; ++r)
        if (fixed[r])
            for (size_t c = 0; c < 6; ++c) inv[r][c] = inv[c][r] = 0.0;
    return inv;
}

}  // namespace

void cell_viscosity(const ParticleBins& bins, const Particles& particles, const std::vector<double>& table,
                    const GridSpec& g, Array3<float>& mu, Array3<float>& tmp) {
    mu.resize(g.n, 0.0f);
    const bool tagged = particles.has(kAttrSource);
    for_all(g.n, [&](int i, int j, int k) {
        const size_t c = g.cell_index(i, j, k);
        const uint32_t b = bins.begin(c), e = bins.end(c);
        double s = 0;
        for (uint32_t p = b; p < e; ++p) {
            const uint32_t src = tagged ? particles.source[p] : 0;
            s += src < table.size() ? table[src] : 0.0;
        }
        mu[c] = e > b ? float(s / double(e - b)) : -1.0f;
    });
    // Empty cells near the liquid take their neighbours' viscosity (the stress samples of the
    // surface band lie partly in them).
    for (int pass = 0; pass < 2; ++pass) {
        tmp = mu;
        for_all(g.n, [&](int i, int j, int k) {
            if (tmp(i, j, k) >= 0.0f) return;
            float m = -1.0f;
            for (int a = 0; a < 3; ++a)
                for (int d = -1; d <= 1; d += 2) {
                    Index3 q{i, j, k};
                    q[a] += d;
                    if (q[a] >= 0 && q[a] < g.n[a]) m = std::max(m, tmp(q.x, q.y, q.z));
                }
            mu(i, j, k) = m;
        });
    }
    for_all(g.n, [&](int i, int j, int k) { mu(i, j, k) = std::max(mu(i, j, k), 0.0f); });
}

ViscosityStats apply_viscosity(const Array3<float>& phi, const Array3<float>& mu, const FaceWeights& weights,
                               const Array3<float>* solid_phi, const GridSpec& g, const ViscosityParams& prm,
                               ViscosityScratch& sc, MacVelocity& vel, ViscousBodies* bodies) {
    ViscosityStats st;
    const Index3 n = g.n;
    const float dx = float(g.dx);
    auto solid_at = [&](int i, int j, int k) { return solid_phi && (*solid_phi)(i, j, k) < 0.0f; };
    for (int a = 0; a < 3; ++a) {
        const Index3 fs = g.face_size(a);
        ensure(sc.mass[a], fs);
        ensure(sc.inv_diag[a], fs);
        for (MacArrays<double>* v : {&sc.x, &sc.r, &sc.p, &sc.q}) ensure((*v)[a], fs);
        ensure(sc.cell_s[a], n);
        ensure(sc.edge_s[a], edge_size(n, a));
        ensure(sc.edge_w[a], edge_size(n, a));
    }
    ensure(sc.cell_w, n);
    // The box of the cells with liquid in reach (φ < dx: any sample around them may hold some),
    // grown by one cell: the solve works there only.
    const CellBox liquid = cell_box(phi, [&](float v) { return v < dx; }, 1);
    if (liquid.empty()) return st;  // no liquid
    const Index3 lo = liquid.lo, hi{liquid.hi.x - 1, liquid.hi.y - 1, liquid.hi.z - 1};  // cells, inclusive
    Boxes box;
    box.cells = {lo, Index3{hi.x + 1, hi.y + 1, hi.z + 1}};
    for (int c = 0; c < 3; ++c) {
        box.edges[c] = box.cells;
        for (int d = 0; d < 3; ++d)
            if (d != c) box.edges[c].hi[d] = std::min(n[d] + 1, hi[d] + 2);
        // Faces: those whose cells on both sides are in the box (or one, at the domain's sides).
        box.faces[c] = box.cells;
        box.faces[c].lo[c] = lo[c] + (lo[c] > 0);
        box.faces[c].hi[c] = hi[c] + 1 + (hi[c] == n[c] - 1);
    }
    // The stress weights: the liquid's fraction of each sample's control volume (from the mean
    // of the level set over the cells around it) times its viscosity; none inside obstacles and
    // none on the domain's sides (free slip).
    for_range(box.cells, [&](int i, int j, int k) {
        sc.cell_w(i, j, k) = solid_at(i, j, k) ? 0.0f : 2.0f * mu(i, j, k) * liquid_fraction(phi(i, j, k), dx);
    });
    for (int c = 0; c < 3; ++c) {
        const int a = (c + 1) % 3, b = (c + 2) % 3;
        const Index3 ea = unit(a), eb = unit(b);
        for_range(box.edges[c], [&](int i, int j, int k) {
            const Index3 e{i, j, k};
            float w = 0.0f;
            if (e[a] > 0 && e[a] < n[a] && e[b] > 0 && e[b] < n[b]) {
                float ph = 0.0f, m = 0.0f;
                bool solid = false;
                for (int q = 0; q < 4; ++q) {
                    const Index3 cell{i - (q & 1 ? ea.x : 0) - (q & 2 ? eb.x : 0), j - (q & 1 ? ea.y : 0) - (q & 2 ? eb.y : 0),
                                      k - (q & 1 ? ea.z : 0) - (q & 2 ? eb.z : 0)};
                    ph += phi(cell.x, cell.y, cell.z);
                    m += mu(cell.x, cell.y, cell.z);
                    solid = solid || solid_at(cell.x, cell.y, cell.z);
                }
                if (!solid) w = 4.0f * (0.25f * m) * liquid_fraction(0.25f * ph, dx);
            }
            sc.edge_w[c](i, j, k) = w;
        });
    }
    // The faces solved for: open and holding liquid; their mass and the Jacobi preconditioner.
    const double rho = prm.density, ks = prm.dt / (g.dx * g.dx);
    // The mean level set over the face's cells, and its stress weights' share of the diagonal.
    auto face_samples = [&](int a, const Index3& f, float& ph, float& diag_s) {
        float cells = 0.0f;
        ph = diag_s = 0.0f;
        if (f[a] > 0) {
            Index3 below = f;
            below[a] -= 1;
            ph += phi(below.x, below.y, below.z);
            diag_s += sc.cell_w(below.x, below.y, below.z);
            cells += 1;
        }
        if (f[a] < n[a]) {
            ph += phi(f.x, f.y, f.z);
            diag_s += sc.cell_w(f.x, f.y, f.z);
            cells += 1;
        }
        for (int b = 0; b < 3; ++b) {
            if (b == a) continue;
            const Array3<float>& ew = sc.edge_w[3 - a - b];
            Index3 up = f;
            up[b] += 1;
            diag_s += 0.25f * (ew(f.x, f.y, f.z) + ew(up.x, up.y, up.z));
        }
        ph /= cells;
    };
    for (int a = 0; a < 3; ++a) {
        for_range(box.faces[a], [&](int i, int j, int k) {
            const float w = weights[a](i, j, k);
            float ph, diag_s;
            face_samples(a, Index3{i, j, k}, ph, diag_s);
            // An open face next to a stress sample with liquid is solved for even when its own
            // control volume holds none: fixed, it would hold the stress near the surface to its
            // stale velocity (a Dirichlet condition where the surface is free). Its tiny mass
            // keeps the system definite without pulling it toward u*.
            float m = w > 0.0f ? float(rho) * w * liquid_fraction(ph, dx) : 0.0f;
            if (w > 0.0f && diag_s > 0.0f) m = std::max(m, float(kMassFloor * rho));
            sc.mass[a](i, j, k) = m;
            sc.inv_diag[a](i, j, k) = m > 0.0f ? float(1.0 / (double(m) + ks * double(diag_s))) : 0.0f;
        });
    }
    // Σ over the solved faces' boxes of f(a, flat index).
    auto face_sum = [&](auto&& f) {
        double total = 0;
        for (int a = 0; a < 3; ++a) {
            const Array3<float>& m = sc.mass[a];
            total += range_sum(box.faces[a], [&](int i, int j, int k) { return f(a, m.flat(i, j, k)); });
        }
        return total;
    };
    auto for_faces = [&](auto&& f) {
        for (int a = 0; a < 3; ++a) {
            const Array3<float>& m = sc.mass[a];
            for_range(box.faces[a], [&](int i, int j, int k) { f(a, m.flat(i, j, k)); });
        }
    };
    st.unknowns = size_t(face_sum([&](int a, size_t f) { return sc.mass[a][f] > 0.0f ? 1.0 : 0.0; }));
    if (st.unknowns == 0) return st;
    // The bodies' closed faces beside a stress sample (in grid order: the sums over them come
    // out the same for any thread count), each body's generalised mass over dx³ (the faces'
    // equations are per unit volume) with its faces' stress diagonal, for its preconditioner.
    const size_t nb = bodies ? bodies->bodies.size() : 0;
    std::vector<BodyFace> bfaces;
    std::vector<std::array<Vec6, 6>> body_mass(nb), body_pre(nb);
    std::vector<Vec6> xb(nb), rb(nb), pb(nb), qb(nb);
    if (nb > 0) {
        const double inv_dx3 = 1.0 / (g.dx * g.dx * g.dx);
        std::vector<std::array<Vec6, 6>> diag(nb);
        for (size_t b = 0; b < nb; ++b) {
            const ViscousBody& body = bodies->bodies[b];
            for (size_t r = 0; r < 3; ++r)
                for (size_t c = 0; c < 3; ++c) {
                    body_mass[b][r][c] = body.mass_linear.m[r][c] * inv_dx3;
                    body_mass[b][3 + r][3 + c] = body.mass_angular.m[r][c] * inv_dx3;
                }
            diag[b] = body_mass[b];
        }
        for (int a = 0; a < 3; ++a) {
            const Range& r = box.faces[a];
            for (int k = r.lo.z; k < r.hi.z; ++k)
                for (int j = r.lo.y; j < r.hi.y; ++j)
                    for (int i = r.lo.x; i < r.hi.x; ++i) {
                        const Index3 f{i, j, k};
                        if (weights[a](i, j, k) != 0.0f || f[a] == 0 || f[a] == n[a]) continue;
                        float ph, diag_s;
                        face_samples(a, f, ph, diag_s);
                        if (!(diag_s > 0.0f)) continue;
                        const Vec3d p = g.face_center(a, i, j, k);
                        const int o = bodies->owner(p);
                        if (o < 0) continue;
                        Vec3d axis;
                        axis[a] = 1.0;
                        const Vec3d t = cross(p - bodies->bodies[size_t(o)].center, axis);
                        BodyFace bf{a, f, sc.mass[a].flat(i, j, k), uint32_t(o), {axis.x, axis.y, axis.z, t.x, t.y, t.z}};
                        for (size_t rr = 0; rr < 6; ++rr)
                            for (size_t c = 0; c < 6; ++c) diag[size_t(o)][rr][c] += ks * double(diag_s) * bf.j[rr] * bf.j[c];
                        bfaces.push_back(bf);
                    }
        }
        for (size_t b = 0; b < nb; ++b) body_pre[b] = inverse_free(diag[b], bodies->bodies[b].fixed);
        // The closed faces take the body's velocity now (the solid grid holds its velocity at
        // the substep's start; the pressure has changed it since).
        for (const BodyFace& bf : bfaces) {
            const ViscousBody& body = bodies->bodies[bf.body];
            const Vec6 y{body.v.x, body.v.y, body.v.z, body.w.x, body.w.y, body.w.z};
            vel[bf.axis][bf.flat] = float(dot6(bf.j, y));
        }
    }
    const double k_s = prm.dt / g.dx;
    const AxisPlan plans[3] = {AxisPlan(0), AxisPlan(1), AxisPlan(2)};
    // Per body: Σ over its faces of jᵀ Δt (GᵀWG x)_f (from the stresses of x), plus the mass
    // term, with the constrained components zeroed.
    auto body_gather = [&](double mass_factor, const std::vector<Vec6>& xs, std::vector<Vec6>& ys) {
        for (size_t b = 0; b < nb; ++b) {
            for (size_t r = 0; r < 6; ++r) {
                ys[b][r] = 0.0;
                for (size_t c = 0; c < 6; ++c) ys[b][r] += mass_factor * body_mass[b][r][c] * xs[b][c];
            }
        }
        for (const BodyFace& bf : bfaces) {
            const double d = k_s * face_div(plans[bf.axis], bf.axis, bf.at.x, bf.at.y, bf.at.z, n[bf.axis], sc);
            for (size_t r = 0; r < 6; ++r) ys[bf.body][r] += bf.j[r] * d;
        }
        for (size_t b = 0; b < nb; ++b)
            for (size_t r = 0; r < 6; ++r)
                if (bodies->bodies[b].fixed[r]) ys[b][r] = 0.0;
    };
    // The closed faces of the bodies take their rigid motion from the bodies' part of x.
    auto spread = [&](const std::vector<Vec6>& xs, MacArrays<double>& faces) {
        for (const BodyFace& bf : bfaces) faces[bf.axis][bf.flat] = dot6(bf.j, xs[bf.body]);
    };
    auto precondition = [&](size_t b, const Vec6& r) {
        Vec6 z{};
        for (size_t i2 = 0; i2 < 6; ++i2)
            for (size_t c = 0; c < 6; ++c) z[i2] += body_pre[b][i2][c] * r[c];
        return z;
    };
    auto body_dot = [&](const std::vector<Vec6>& x1, const std::vector<Vec6>& x2) {
        double t = 0;
        for (size_t b = 0; b < nb; ++b) t += dot6(x1[b], x2[b]);
        return t;
    };
    auto body_max = [&](const std::vector<Vec6>& v) {
        double m = 0;
        for (const Vec6& y : v)
            for (double c : y) m = std::max(m, std::abs(c));
        return m;
    };
    // b = −Δt GᵀWG u* on the solved faces (r holds it), x = δ = 0: u = u* + δ.
    for_faces([&](int a, size_t f) { sc.p[a][f] = vel[a][f]; });
    stresses(sc.p, g, box, sc);
    gather(sc.p, 0.0, g, prm.dt, box, sc, sc.r);
    for_faces([&](int a, size_t f) {
        sc.r[a][f] = -sc.r[a][f];
        sc.x[a][f] = 0.0;
    });
    if (nb > 0) {
        body_gather(0.0, xb, rb);  // xb is 0: the stresses of u* alone
        for (Vec6& r : rb)
            for (double& c : r) c = -c;
    }
    auto max_abs = [&](const MacArrays<double>& v) {
        double m = 0;
        for (int a = 0; a < 3; ++a) {
            const Range& r = box.faces[a];
            const int ny = r.hi.y - r.lo.y, nz = r.hi.z - r.lo.z;
            m = std::max(m, parallel_reduce_chunks(
                                size_t(ny) * size_t(nz), 8, 0.0,
                                [&](size_t b, size_t e) {
                                    double mx = 0;
                                    for (size_t row = b; row < e; ++row) {
                                        const int j = r.lo.y + int(row % size_t(ny)), k = r.lo.z + int(row / size_t(ny));
                                        for (int i = r.lo.x; i < r.hi.x; ++i) mx = std::max(mx, std::abs(v[a](i, j, k)));
                                    }
                                    return mx;
                                },
                                [](double x, double y) { return std::max(x, y); }));
        }
        return m;
    };
    // The stopping scale: max|b|, or where viscosity is weak beside inertia, ρ·max|u*|, so the
    // velocities come out to the tolerance of the fastest one (a relative reduction of a tiny b
    // is precision nobody sees: water took 4 iterations instead of 1-2).
    const double bmax = std::max(max_abs(sc.r), body_max(rb));
    if (bmax == 0.0) return st;
    const double bnorm = std::max(bmax, prm.density * max_abs(sc.p));
    // p = z = M⁻¹ r
    for_faces([&](int a, size_t f) { sc.p[a][f] = double(sc.inv_diag[a][f]) * sc.r[a][f]; });
    for (size_t b = 0; b < nb; ++b) pb[b] = precondition(b, rb[b]);
    double sigma = face_sum([&](int a, size_t f) { return sc.p[a][f] * sc.r[a][f]; }) + body_dot(pb, rb);
    st.residual = bmax / bnorm;
    if (st.residual <= prm.tolerance) return st;  // u* already solves it to the tolerance
    st.converged = false;
    for (int it = 1; it <= prm.max_iterations; ++it) {
        spread(pb, sc.p);
        stresses(sc.p, g, box, sc);
        gather(sc.p, 1.0, g, prm.dt, box, sc, sc.q);
        body_gather(1.0, pb, qb);
        const double pq = face_sum([&](int a, size_t f) { return sc.p[a][f] * sc.q[a][f]; }) + body_dot(pb, qb);
        const double alpha = sigma / pq;
        for_faces([&](int a, size_t f) {
            sc.x[a][f] += alpha * sc.p[a][f];
            sc.r[a][f] -= alpha * sc.q[a][f];
        });
        for (size_t b = 0; b < nb; ++b)
            for (size_t c = 0; c < 6; ++c) {
                xb[b][c] += alpha * pb[b][c];
                rb[b][c] -= alpha * qb[b][c];
            }
        st.iterations = it;
        st.residual = std::max(max_abs(sc.r), body_max(rb)) / bnorm;
        if (st.residual <= prm.tolerance) {
            st.converged = true;
            break;
        }
        double sigma_new = face_sum([&](int a, size_t f) { return double(sc.inv_diag[a][f]) * sc.r[a][f] * sc.r[a][f]; });
        std::vector<Vec6> zb(nb);
        for (size_t b = 0; b < nb; ++b) {
            zb[b] = precondition(b, rb[b]);
            sigma_new += dot6(zb[b], rb[b]);
        }
        const double beta = sigma_new / sigma;
        for_faces([&](int a, size_t f) { sc.p[a][f] = double(sc.inv_diag[a][f]) * sc.r[a][f] + beta * sc.p[a][f]; });
        for (size_t b = 0; b < nb; ++b)
            for (size_t c = 0; c < 6; ++c) pb[b][c] = zb[b][c] + beta * pb[b][c];
        sigma = sigma_new;
    }
    spread(xb, sc.x);
    for_faces([&](int a, size_t f) { vel[a][f] = float(double(vel[a][f]) + sc.x[a][f]); });
    for (size_t b = 0; b < nb; ++b) {
        ViscousBody& body = bodies->bodies[b];
        body.dv = Vec3d(xb[b][0], xb[b][1], xb[b][2]);
        body.dw = Vec3d(xb[b][3], xb[b][4], xb[b][5]);
    }
    return st;
}

}  // namespace flipsim
