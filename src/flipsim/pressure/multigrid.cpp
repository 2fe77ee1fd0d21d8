#include "flipsim/pressure/multigrid.h"

#include <algorithm>

#include "flipsim/core/parallel.h"

namespace flipsim {

namespace {
/// (A x)_c on one level, for an unknown cell c at (i, j, k).
inline float apply_row(const MultigridLevel& L, bool fine, const std::vector<float>& x, size_t c, int i, int j, int k) {
    const Index3 n = L.n;
    const size_t st[3] = {1, size_t(n.x), size_t(n.x) * size_t(n.y)};
    const int idx[3] = {i, j, k};
    float ax = L.diag[c] * x[c];
    for (int a = 0; a < 3; ++a) {
        if (idx[a] + 1 < n[a]) {
            const size_t nb = c + st[a];
            ax += (fine ? L.plus[a][c] : (L.unknown[nb] ? L.coarse_off : 0.0f)) * x[nb];
        }
        if (idx[a] > 0) {
            const size_t nb = c - st[a];
            ax += (fine ? L.plus[a][nb] : (L.unknown[nb] ? L.coarse_off : 0.0f)) * x[nb];
        }
    }
    return ax;
}

/// r = b - A x on one level.
void residual(const MultigridLevel& L, bool fine, const std::vector<float>& x, std::vector<float>& r) {
    const Index3 n = L.n;
    parallel_rows(n.y, n.z, [&](int j, int k) {
        const size_t row = size_t(j) + size_t(n.y) * size_t(k);
        for (int i = L.row_begin[row]; i < L.row_end[row]; ++i) {
            const size_t c = flat_index(n, i, j, k);
            r[c] = L.unknown[c] ? L.b[c] - apply_row(L, fine, x, c, i, j, k) : 0.0f;
        }
    });
}

/// One damped Jacobi sweep from x into out (a gather: independent of the thread count).
void jacobi_sweep(const MultigridLevel& L, bool fine, float w, const std::vector<float>& x, std::vector<float>& out) {
    const Index3 n = L.n;
    parallel_rows(n.y, n.z, [&](int j, int k) {
        const size_t row = size_t(j) + size_t(n.y) * size_t(k);
        for (int i = L.row_begin[row]; i < L.row_end[row]; ++i) {
            const size_t c = flat_index(n, i, j, k);
            out[c] = L.unknown[c] ? x[c] + w * (L.b[c] - apply_row(L, fine, x, c, i, j, k)) / L.diag[c] : 0.0f;
        }
    });
}
/// One Gauss-Seidel half sweep over the cells of one colour ((i + j + k) % 2), in place: each
/// reads only the other colour, so the result does not depend on the order or thread count.
void color_sweep(MultigridLevel& L, bool fine, int color) {
    const Index3 n = L.n;
    parallel_rows(n.y, n.z, [&](int j, int k) {
        const size_t row = size_t(j) + size_t(n.y) * size_t(k);
        int i0 = L.row_begin[row];
        if (((i0 + j + k) & 1) != color) ++i0;
        for (int i = i0; i < L.row_end[row]; i += 2) {
            const size_t c = flat_index(n, i, j, k);
            if (L.unknown[c]) L.x[c] += (L.b[c] - apply_row(L, fine, L.x, c, i, j, k)) / L.diag[c];
        }
    });
}
}  // namespace

bool multigrid_applicable(const PoissonSystem& A) {
    for (int32_t r : A.neumann_region)
        if (r >= 0) return false;
    return true;
}

namespace {
template <class T> void fill_parallel(std::vector<T>& v, size_t n, T value) {
    v.resize(n);
    parallel_for_each(n, [&](size_t c) { v[c] = value; }, 16384);
}
}  // namespace

void MultigridPreconditioner::build(const PoissonSystem& A, const MultigridParams& p) {
    // Runs once per solve, so every pass is parallel and the levels' storage is reused.
    params_ = p;
    // Level sizes: halve until an axis would drop below coarsest_size.
    std::vector<Index3> sizes{A.n};
    while (true) {
        const Index3 nf = sizes.back();
        if (std::min({nf.x, nf.y, nf.z}) / 2 < p.coarsest_size && sizes.size() > 1) break;
        if (std::min({nf.x, nf.y, nf.z}) < 2 * p.coarsest_size) break;
        sizes.push_back({(nf.x + 1) / 2, (nf.y + 1) / 2, (nf.z + 1) / 2});
    }
    levels_.resize(sizes.size());
    // Level 0: the fine operator on the full grid.
    {
        MultigridLevel& L0 = levels_[0];
        L0.n = A.n;
        const size_t cells = A.n.count();
        fill_parallel(L0.unknown, cells, uint8_t(0));
        fill_parallel(L0.diag, cells, 1.0f);
        for (int a = 0; a < 3; ++a) fill_parallel(L0.plus[a], cells, 0.0f);
        parallel_for_each(A.size(), [&](size_t u) {
            const size_t c = A.cell_of_unknown[u];
            L0.unknown[c] = 1;
            L0.diag[c] = float(A.diag[u]);
            for (int a = 0; a < 3; ++a) L0.plus[a][c] = float(A.plus[a][u]);
        }, 8192);
    }
    // Coarser levels (labels as in McAdams et al. 2010): a coarse cell with any AIR (Dirichlet)
    // child is Dirichlet; else it is an unknown if any child is. Each coarse cell gathers its
    // children.
    float scale = 1.0f;
    for (size_t l = 1; l < levels_.size(); ++l) {
        const MultigridLevel& F = levels_[l - 1];
        MultigridLevel& C = levels_[l];
        const Index3 nf = F.n;
        C.n = sizes[l];
        const size_t cc = C.n.count();
        C.unknown.resize(cc);
        C.diag.resize(cc);
        for (int a = 0; a < 3; ++a) C.plus[a].clear();
        scale *= 0.25f;
        C.coarse_off = -scale;
        parallel_rows(C.n.y, C.n.z, [&](int J, int K) {
            for (int I = 0; I < C.n.x; ++I) {
                bool any_unknown = false, any_dirichlet = false;
                for (int dk = 0; dk < 2; ++dk)
                    for (int dj = 0; dj < 2; ++dj)
                        for (int di = 0; di < 2; ++di) {
                            const int i = 2 * I + di, j = 2 * J + dj, k = 2 * K + dk;
                            if (i >= nf.x || j >= nf.y || k >= nf.z) continue;
                            (F.unknown[flat_index(nf, i, j, k)] ? any_unknown : any_dirichlet) = true;
                        }
                const size_t c = flat_index(C.n, I, J, K);
                C.unknown[c] = any_unknown && !any_dirichlet;
                // Diagonal: every in-domain neighbour counts (unknown: coupled; not: p = 0, as AIR).
                const int faces = (I > 0) + (I + 1 < C.n.x) + (J > 0) + (J + 1 < C.n.y) + (K > 0) + (K + 1 < C.n.z);
                C.diag[c] = C.unknown[c] ? scale * float(faces) : 1.0f;
            }
        });
    }
    for (auto& L : levels_) {
        const size_t c = L.n.count();
        const size_t rows = size_t(L.n.y) * size_t(L.n.z);
        L.row_begin.resize(rows);
        L.row_end.resize(rows);
        parallel_for_each(rows, [&](size_t row) {
            const size_t base = row * size_t(L.n.x);
            int b = 0, e = L.n.x;
            while (b < e && !L.unknown[base + size_t(b)]) ++b;
            while (e > b && !L.unknown[base + size_t(e - 1)]) --e;
            L.row_begin[row] = b;
            L.row_end[row] = e;
        }, 256);
        fill_parallel(L.x, c, 0.0f);
        fill_parallel(L.x2, c, 0.0f);
        fill_parallel(L.b, c, 0.0f);
        fill_parallel(L.r, c, 0.0f);
    }
}

void MultigridPreconditioner::vcycle(size_t l) {
    MultigridLevel& L = levels_[l];
    const bool fine = l == 0;
    const float w = float(params_.jacobi_omega);
    // Sweeps from x = 0: the first needs no residual (x = ω b / A_ii).
    auto jacobi = [&](int sweeps, bool from_zero) {
        int s = 0;
        if (from_zero && sweeps == 0) std::fill(L.x.begin(), L.x.end(), 0.0f);
        if (from_zero && sweeps > 0) {
            parallel_rows(L.n.y, L.n.z, [&](int j, int k) {
                const size_t row = size_t(j) + size_t(L.n.y) * size_t(k);
                for (int i = L.row_begin[row]; i < L.row_end[row]; ++i) {
                    const size_t c = flat_index(L.n, i, j, k);
                    L.x[c] = L.unknown[c] ? w * L.b[c] / L.diag[c] : 0.0f;
                }
            });
            s = 1;
        }
        for (; s < sweeps; ++s) {
            jacobi_sweep(L, fine, w, L.x, L.x2);
            L.x.swap(L.x2);
        }
    };
    if (l + 1 == levels_.size()) {
        jacobi(params_.coarsest_sweeps, true);
        return;
    }
    // Pre-smoothing: red-black Gauss-Seidel, red then black; post-smoothing mirrors it (black
    // then red), so the V-cycle stays symmetric.
    auto pre = [&] {
        if (params_.red_black) {
            std::fill(L.x.begin(), L.x.end(), 0.0f);
            for (int s = 0; s < params_.smoothing_sweeps; ++s) { color_sweep(L, fine, 0); color_sweep(L, fine, 1); }
        } else {
            jacobi(params_.smoothing_sweeps, true);
        }
    };
    auto post = [&] {
        if (params_.red_black) {
            for (int s = 0; s < params_.smoothing_sweeps; ++s) { color_sweep(L, fine, 1); color_sweep(L, fine, 0); }
        } else {
            jacobi(params_.smoothing_sweeps, false);
        }
    };
    pre();
    residual(L, fine, L.x, L.r);
    // Restrict: coarse I gathers fine 2I-1 (¼), 2I (¾), 2I+1 (¾), 2I+2 (¼) per axis, over 8.
    MultigridLevel& C = levels_[l + 1];
    const Index3 nf = L.n;
    parallel_rows(C.n.y, C.n.z, [&](int J, int K) {
        const size_t row = size_t(J) + size_t(C.n.y) * size_t(K);
        for (int I = C.row_begin[row]; I < C.row_end[row]; ++I) {
            const size_t cc = flat_index(C.n, I, J, K);
            if (!C.unknown[cc]) { C.b[cc] = 0; continue; }
            static constexpr float wt[4] = {0.25f, 0.75f, 0.75f, 0.25f};
            float s = 0;
            for (int dk = 0; dk < 4; ++dk) {
                const int k = 2 * K - 1 + dk;
                if (k < 0 || k >= nf.z) continue;
                for (int dj = 0; dj < 4; ++dj) {
                    const int j = 2 * J - 1 + dj;
                    if (j < 0 || j >= nf.y) continue;
                    for (int di = 0; di < 4; ++di) {
                        const int i = 2 * I - 1 + di;
                        if (i < 0 || i >= nf.x) continue;
                        s += wt[di] * wt[dj] * wt[dk] * L.r[flat_index(nf, i, j, k)];
                    }
                }
            }
            C.b[cc] = s * 0.125f;
        }
    });
    vcycle(l + 1);
    // Prolong (trilinear) and add.
    parallel_rows(nf.y, nf.z, [&](int j, int k) {
        const size_t row = size_t(j) + size_t(nf.y) * size_t(k);
        for (int i = L.row_begin[row]; i < L.row_end[row]; ++i) {
            const size_t c = flat_index(nf, i, j, k);
            if (!L.unknown[c]) continue;
            const int idx[3] = {i, j, k};
            int lo[3];
            float wlo[3];
            for (int a = 0; a < 3; ++a) {
                // Fine centre in coarse index space: idx/2 - 1/4.
                lo[a] = (idx[a] % 2 == 0) ? idx[a] / 2 - 1 : idx[a] / 2;
                wlo[a] = (idx[a] % 2 == 0) ? 0.25f : 0.75f;
            }
            float s = 0;
            for (int dk = 0; dk < 2; ++dk) {
                const int K = lo[2] + dk;
                if (K < 0 || K >= C.n.z) continue;
                const float wk = dk ? 1 - wlo[2] : wlo[2];
                for (int dj = 0; dj < 2; ++dj) {
                    const int J = lo[1] + dj;
                    if (J < 0 || J >= C.n.y) continue;
                    const float wj = dj ? 1 - wlo[1] : wlo[1];
                    for (int di = 0; di < 2; ++di) {
                        const int I = lo[0] + di;
                        if (I < 0 || I >= C.n.x) continue;
                        const float wi = di ? 1 - wlo[0] : wlo[0];
                        s += wi * wj * wk * C.x[flat_index(C.n, I, J, K)];
                    }
                }
            }
            L.x[c] += s;
        }
    });
    post();
}

void MultigridPreconditioner::apply(const PoissonSystem& A, std::span<const double> r, std::span<double> z) {
    MultigridLevel& L0 = levels_[0];
    std::fill(L0.b.begin(), L0.b.end(), 0.0f);
    parallel_for_each(A.size(), [&](size_t u) { L0.b[A.cell_of_unknown[u]] = float(r[u]); }, 8192);
    vcycle(0);
    parallel_for_each(A.size(), [&](size_t u) { z[u] = L0.x[A.cell_of_unknown[u]]; }, 8192);
}

SolveResult solve_mgpcg(const PoissonSystem& A, std::span<const double> b, std::span<double> x,
                        double tol, int max_it, PcgScratch& sc, MultigridPreconditioner& mg) {
    if (A.size() == 0) return solve_pcg(A, b, x, tol, max_it, sc, nullptr);
    mg.build(A);
    return solve_pcg(A, b, x, tol, max_it, sc, [&](std::span<const double> r, std::span<double> z) {
        mg.apply(A, r, z);
    });
}

}  // namespace flipsim
