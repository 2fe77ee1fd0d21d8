#include "flipsim/stages/color_diffusion.h"

#include <algorithm>
#include <cmath>

#include "flipsim/core/parallel.h"

namespace flipsim {

namespace {
// Deterministic dot product (fixed chunks, combined in order).
double dot_product(const std::vector<double>& a, const std::vector<double>& b) {
    return parallel_sum(a.size(), [&](size_t i) { return a[i] * b[i]; });
}
}  // namespace

int diffuse_colors(const GridSpec& g, double diffusion, double dt, const ParticleBins& bins, Particles& p,
                   ColorDiffusionScratch& s) {
    if (!(diffusion > 0) || !(dt > 0) || !p.has(kAttrColor) || p.empty()) return 0;
    const size_t cells = g.cell_count();
    const Index3 n = g.n;
    const double alpha = diffusion * dt / (g.dx * g.dx);
    // Each wet cell's wet neighbours (the 6 faces): the Laplacian's couplings.
    s.wet.resize(cells);
    s.neighbours.resize(cells);
    parallel_for_each(cells, [&](size_t c) { s.wet[c] = bins.count(c) > 0; }, 16384);
    auto for_each_wet_neighbour = [&](int i, int j, int k, auto&& f) {
        const Index3 nb[6] = {{i - 1, j, k}, {i + 1, j, k}, {i, j - 1, k}, {i, j + 1, k}, {i, j, k - 1}, {i, j, k + 1}};
        for (const Index3& q : nb)
            if (q.x >= 0 && q.y >= 0 && q.z >= 0 && q.x < n.x && q.y < n.y && q.z < n.z) {
                const size_t o = g.cell_index(q.x, q.y, q.z);
                if (s.wet[o]) f(o);
            }
    };
    parallel_rows(n.y, n.z, [&](int j, int k) {
        for (int i = 0; i < n.x; ++i) {
            uint8_t count = 0;
            for_each_wet_neighbour(i, j, k, [&](size_t) { ++count; });
            s.neighbours[g.cell_index(i, j, k)] = count;
        }
    });
    // A = I + α L, L the graph Laplacian over wet neighbours (symmetric positive definite),
    // applied without storing it.
    auto apply = [&](const std::vector<double>& x, std::vector<double>& y) {
        parallel_rows(n.y, n.z, [&](int j, int k) {
            for (int i = 0; i < n.x; ++i) {
                const size_t c = g.cell_index(i, j, k);
                if (!s.wet[c]) { y[c] = 0; continue; }
                double sum = 0;
                for_each_wet_neighbour(i, j, k, [&](size_t o) { sum += x[o]; });
                y[c] = (1 + alpha * s.neighbours[c]) * x[c] - alpha * sum;
            }
        });
    };
    // The Jacobi preconditioner: A's diagonal, 1 + α (wet neighbours).
    auto precondition = [&](const std::vector<double>& r, std::vector<double>& z) {
        parallel_for_each(cells, [&](size_t c) { z[c] = s.wet[c] ? r[c] / (1 + alpha * s.neighbours[c]) : 0.0; }, 16384);
    };
    int most = 0;
    for (std::vector<double>* v : {&s.c, &s.rhs, &s.r, &s.z, &s.q, &s.d}) v->assign(cells, 0.0);
    for (int ch = 0; ch < 3; ++ch) {
        std::vector<float>& col = p.color[ch];
        // The cell averages: the right-hand side and the first guess.
        parallel_for_each(cells, [&](size_t c) {
            const uint32_t b = bins.begin(c), e = bins.end(c);
            double sum = 0;
            for (uint32_t q = b; q < e; ++q) sum += col[q];
            s.rhs[c] = e > b ? sum / double(e - b) : 0.0;
            s.c[c] = s.rhs[c];
        }, 4096);
        // Preconditioned CG from the cell averages.
        apply(s.c, s.q);
        parallel_for_each(cells, [&](size_t c) { s.r[c] = s.rhs[c] - s.q[c]; }, 16384);
        const double norm0 = std::sqrt(dot_product(s.rhs, s.rhs));
        precondition(s.r, s.z);
        s.d = s.z;
        double rz = dot_product(s.r, s.z);
        int it = 0;
        for (; it < 500 && norm0 > 0 && std::sqrt(dot_product(s.r, s.r)) > 1e-6 * norm0; ++it) {
            apply(s.d, s.q);
            const double dq = dot_product(s.d, s.q);
            if (!(dq > 0)) break;
            const double a = rz / dq;
            parallel_for_each(cells, [&](size_t c) {
                s.c[c] += a * s.d[c];
                s.r[c] -= a * s.q[c];
            }, 16384);
            precondition(s.r, s.z);
            const double rz_next = dot_product(s.r, s.z);
            const double beta = rz_next / rz;
            rz = rz_next;
            parallel_for_each(cells, [&](size_t c) { s.d[c] = s.z[c] + beta * s.d[c]; }, 16384);
        }
        most = std::max(most, it);
        // Each particle takes its cell's change.
        parallel_for_each(cells, [&](size_t c) {
            const float change = float(s.c[c] - s.rhs[c]);
            if (change == 0.0f) return;
            for (uint32_t q = bins.begin(c); q < bins.end(c); ++q) col[q] = std::clamp(col[q] + change, 0.0f, 1.0f);
        }, 4096);
    }
    return most;
}

}  // namespace flipsim
