#include "flipsim/pressure/mic0_pcg.h"

#include <algorithm>
#include <cmath>

#include "flipsim/core/heap.h"
#include "flipsim/core/parallel.h"

namespace flipsim {

namespace {
constexpr double kTau = 0.97, kSigma = 0.25;

void apply_mic0(const PoissonSystem& A, const std::vector<double>& precon,
                std::span<const double> r, std::span<double> z, std::vector<double>& q) {
    const size_t m = A.size();
    resize_tight(q, m);
    // Forward: L q = r, where L's strictly lower part is A's lower part times precon.
    for (size_t u = 0; u < m; ++u) {
        double t = r[u];
        for (int a = 0; a < 3; ++a) {
            const int32_t v = A.nbr_minus[a][u];
            if (v >= 0) t -= A.plus[a][size_t(v)] * precon[size_t(v)] * q[size_t(v)];
        }
        q[u] = t * precon[u];
    }
    // Backward: Lᵀ z = q.
    for (size_t u = m; u-- > 0;) {
        double t = q[u];
        for (int a = 0; a < 3; ++a) {
            const int32_t v = A.nbr_plus[a][u];
            if (v >= 0) t -= A.plus[a][u] * precon[u] * z[size_t(v)];
        }
        z[u] = t * precon[u];
    }
}
}  // namespace

void mic0_factor(const PoissonSystem& A, std::vector<double>& precon) {
    const size_t m = A.size();
    precon.assign(m, 0.0);
    for (size_t u = 0; u < m; ++u) {
        double e = A.diag[u];
        for (int a = 0; a < 3; ++a) {
            const int32_t v = A.nbr_minus[a][u];
            if (v < 0) continue;
            const double av = A.plus[a][size_t(v)] * precon[size_t(v)];
            e -= av * av;
            double other = 0.0;
            for (int b = 0; b < 3; ++b)
                if (b != a) other += A.plus[b][size_t(v)];
            e -= kTau * A.plus[a][size_t(v)] * other * precon[size_t(v)] * precon[size_t(v)];
        }
        if (e < kSigma * A.diag[u]) e = A.diag[u];
        precon[u] = 1.0 / std::sqrt(e);
    }
}

double max_abs(std::span<const double> v) {
    return parallel_max(v.size(), [&](size_t i) { return std::abs(v[i]); });
}

double dot(std::span<const double> a, std::span<const double> b) {
    return parallel_sum(a.size(), [&](size_t i) { return a[i] * b[i]; });
}

SolveResult solve_mic0_pcg(const PoissonSystem& A, std::span<const double> b, std::span<double> x,
                           double tol, int max_it, PcgScratch& sc, bool use_guess) {
    if (A.size() > 0) mic0_factor(A, sc.precon);
    return solve_pcg(A, b, x, tol, max_it, sc, [&](std::span<const double> r, std::span<double> z) {
        apply_mic0(A, sc.precon, r, z, sc.q);
        return dot(z, r);
    }, use_guess);
}

SolveResult solve_pcg(const PoissonSystem& A, std::span<const double> b, std::span<double> x,
                      double tol, int max_it, PcgScratch& sc, const Preconditioner& precondition,
                      bool use_guess) {
    const size_t m = A.size();
    SolveResult res;
    const double bnorm = max_abs(b);
    if (m == 0 || bnorm == 0.0) {
        std::fill(x.begin(), x.end(), 0.0);
        return res;
    }
    resize_tight(sc.z, m);
    resize_tight(sc.s, m);
    resize_tight(sc.r, m);
    if (use_guess) {
        apply_poisson(A, x, sc.z);
        parallel_for_each(m, [&](size_t i) { sc.r[i] = b[i] - sc.z[i]; });
        res.residual = max_abs(sc.r) / bnorm;
        if (res.residual <= tol) return res;
    } else {
        std::fill(x.begin(), x.end(), 0.0);
        std::copy(b.begin(), b.end(), sc.r.begin());
    }
    double sigma = precondition(sc.r, sc.z);
    sc.s = sc.z;
    if (!use_guess) res.residual = 1.0;
    // Fused passes (the vectors are large and the loops memory-bound): z = A s with s·z, and
    // the x, r updates with max|r|. Both reductions use dot()'s fixed chunks, so the result is
    // the same as separate passes.
    constexpr size_t kGrain = 8192;
    BodyLoads loads;  // rigid bodies: K Jᵀs, needed by every chunk of A s
    const BodyLoads* with_bodies = A.bodies.empty() ? nullptr : &loads;
    for (int it = 1; it <= max_it; ++it) {
        if (with_bodies) body_loads(A, sc.s, loads);
        const double sz = parallel_reduce_chunks(
            m, kGrain, 0.0,
            [&](size_t b0, size_t e0) {
                apply_poisson_range(A, sc.s, sc.z, b0, e0, with_bodies);
                double acc = 0.0;
                for (size_t i = b0; i < e0; ++i) acc += sc.z[i] * sc.s[i];
                return acc;
            },
            [](double a, double b2) { return a + b2; });
        const double alpha = sigma / sz;
        const double rmax = parallel_reduce_chunks(
            m, kGrain, 0.0,
            [&](size_t b0, size_t e0) {
                double mx = 0.0;
                for (size_t i = b0; i < e0; ++i) {
                    x[i] += alpha * sc.s[i];
                    sc.r[i] -= alpha * sc.z[i];
                    mx = std::max(mx, std::abs(sc.r[i]));
                }
                return mx;
            },
            [](double a, double b2) { return a > b2 ? a : b2; });
        res.iterations = it;
        res.residual = rmax / bnorm;
        if (res.residual <= tol) return res;
        const double sigma_new = precondition(sc.r, sc.z);
        const double beta = sigma_new / sigma;
        parallel_for_each(m, [&](size_t i) { sc.s[i] = sc.z[i] + beta * sc.s[i]; });
        sigma = sigma_new;
    }
    res.converged = false;
    return res;
}

}  // namespace flipsim
