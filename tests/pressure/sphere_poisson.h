// The ghost-fluid convergence problem, shared by the pressure tests and the validation report:
// a manufactured solution on a ball of radius R, p = cos(k r) with k = π / (2R), so p = 0 on
// the sphere; f = -∇²p = k² cos(kr) + 2k sin(kr) / r. Returns the max-norm error of the
// discrete solution on an n³ unit grid with closed walls.
#pragma once
#include <algorithm>
#include <cmath>
#include <vector>

#include "flipsim/pressure/mic0_pcg.h"
#include "flipsim/pressure/poisson.h"
#include "flipsim/stages/boundary.h"

namespace flipsim::test {

inline double sphere_poisson_error(int n, bool ghost_fluid) {
    const Vec3d c(0.5, 0.5, 0.5);
    const double R = 0.37, k = 3.14159265358979323846 / (2 * R);
    GridSpec g;
    g.n = {n, n, n};
    g.dx = 1.0 / n;
    CellLabels labels;
    labels.resize(g.n, kAir);
    Array3<float> phi;
    phi.resize(g.n, 0.0f);
    for (int kk = 0; kk < n; ++kk)
        for (int j = 0; j < n; ++j)
            for (int i = 0; i < n; ++i) {
                phi(i, j, kk) = float(length(g.cell_center(i, j, kk) - c) - R);
                labels(i, j, kk) = phi(i, j, kk) < 0 ? kFluid : kAir;
            }
    const FaceWeights weights = domain_face_weights(g);
    PoissonOptions opt;
    opt.ghost_fluid = ghost_fluid;
    opt.theta_min = 1e-3;
    PoissonSystem A;
    build_poisson(labels, phi, weights, opt, A);
    std::vector<double> b(A.size()), x(A.size());
    auto centre = [&](size_t cell) {
        return g.cell_center(int(cell % size_t(n)), int((cell / size_t(n)) % size_t(n)), int(cell / (size_t(n) * size_t(n))));
    };
    for (size_t u = 0; u < A.size(); ++u) {
        const double r = length(centre(A.cell_of_unknown[u]) - c);
        const double f = r < 1e-12 ? 3 * k * k : k * k * std::cos(k * r) + 2 * k * std::sin(k * r) / r;
        b[u] = f * g.dx * g.dx;  // A is -dx²∇²
    }
    PcgScratch s;
    if (!solve_mic0_pcg(A, b, x, 1e-12, 10000, s).converged) return INFINITY;
    double err = 0;
    for (size_t u = 0; u < A.size(); ++u)
        err = std::max(err, std::abs(x[u] - std::cos(k * length(centre(A.cell_of_unknown[u]) - c))));
    return err;
}

}  // namespace flipsim::test
