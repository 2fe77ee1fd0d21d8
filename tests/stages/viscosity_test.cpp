// The viscosity stage against cases solved by hand: a Taylor–Green cell (an eigenfunction of the
// discrete operator, so one backward-Euler step divides it by exactly 1 + Δt ν λ_h), rigid
// motions of a free ball (no strain: kept exactly), and determinism across thread counts.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "flipsim/core/parallel.h"
#include "flipsim/stages/viscosity.h"
#include "../test_util.h"

namespace flipsim {
namespace {

constexpr double kPi = std::numbers::pi;

/// The Taylor–Green cell in the plane of axes a and b = a + 1 (mod 3).
MacVelocity taylor_green(const GridSpec& g, double L, double A, int a) {
    const int b = (a + 1) % 3;
    return test::fill_faces(g, [&](const Vec3d& p) {
        Vec3d v;
        v[a] = A * std::sin(kPi * p[a] / L) * std::cos(kPi * p[b] / L);
        v[b] = -A * std::cos(kPi * p[a] / L) * std::sin(kPi * p[b] / L);
        return v;
    });
}

TEST(Viscosity, TaylorGreenCellDecaysByTheDiscreteEigenvalueInOneStep) {
    for (const int plane : {0, 1, 2})
    for (const int n : {16, 24}) {
        for (const double mu : {10.0, 300.0}) {
            const double L = 1.0, rho = 1000, dt = 0.05;
            Index3 cells{n, n, n};
            cells[(plane + 2) % 3] = 4;  // thin across the plane
            const GridSpec g = test::grid(cells.x, cells.y, cells.z, L / n);
            const Array3<float> phi = test::cell_field(g, [](const Vec3d&) { return -10.0; });  // full
            const Array3<float> mus(g.n, float(mu));
            const FaceWeights w = domain_face_weights(g);
            MacVelocity vel = taylor_green(g, L, 1.0, plane);
            const MacVelocity before = vel;
            ViscosityParams prm;
            prm.dt = dt;
            prm.density = rho;
            prm.tolerance = 1e-10;
            ViscosityScratch sc;
            const ViscosityStats st = apply_viscosity(phi, mus, w, nullptr, g, prm, sc, vel);
            ASSERT_TRUE(st.converged);
            // λ_h: the 5-point Laplacian's eigenvalue of sin(πx/L) along x and y.
            const double h = g.dx;
            const double lambda = 2.0 * (2.0 - 2.0 * std::cos(kPi * h / L)) / (h * h);
            const double factor = 1.0 / (1.0 + dt * mu / rho * lambda);
            double worst = 0, peak = 0;
            for (int a = 0; a < 3; ++a)
                for (size_t f = 0; f < vel[a].count(); ++f) {
                    worst = std::max(worst, std::abs(double(vel[a][f]) - factor * before[a][f]));
                    peak = std::max(peak, std::abs(double(before[a][f])));
                }
            EXPECT_LT(worst / peak, 2e-6) << "plane " << plane << ", " << n << " cells, mu " << mu << ", factor " << factor;
            EXPECT_LT(factor, 0.995);  // it did decay
        }
    }
}

TEST(Viscosity, RigidMotionsOfAFreeBallAreKept) {
    // A ball of liquid, off the grid's lattice, spinning about a tilted axis and translating:
    // D = 0, so no viscosity may change it (the traction-free surface).
    const GridSpec g = test::grid(24, 24, 24, 1.0 / 24);
    const Vec3d c(0.51, 0.47, 0.53);
    const Array3<float> phi = test::cell_field(g, [&](const Vec3d& p) { return length(p - c) - 0.27; });
    const Vec3d omega(1.0, 2.0, -0.5), v0(0.3, -0.2, 0.1);
    auto rigid = [&](const Vec3d& p) { return v0 + cross(omega, p - c); };
    for (const double mu : {0.1, 100.0}) {
        MacVelocity vel = test::fill_faces(g, rigid);
        const MacVelocity before = vel;
        const Array3<float> mus(g.n, float(mu));
        FaceWeights w(g, 1.0f);  // the ball is away from the walls: every face open
        ViscosityParams prm;
        prm.dt = 0.02;
        prm.tolerance = 1e-9;
        ViscosityScratch sc;
        const ViscosityStats st = apply_viscosity(phi, mus, w, nullptr, g, prm, sc, vel);
        ASSERT_TRUE(st.converged);
        EXPECT_GT(st.unknowns, 3000u);
        double worst = 0;
        for (int a = 0; a < 3; ++a)
            for (size_t f = 0; f < vel[a].count(); ++f) worst = std::max(worst, std::abs(double(vel[a][f]) - before[a][f]));
        EXPECT_LT(worst, 2e-6) << "mu " << mu;
    }
}

TEST(Viscosity, ZeroViscosityChangesNothingAndTheResultIsTheSameAtAnyThreadCount) {
    const GridSpec g = test::grid(20, 18, 22, 0.05);
    const Vec3d c(0.5, 0.4, 0.55);
    const Array3<float> phi = test::cell_field(g, [&](const Vec3d& p) { return std::min(length(p - c) - 0.3, p.y - 0.2); });
    auto swirl = [&](const Vec3d& p) { return Vec3d(std::sin(7 * p.y) + p.z, std::cos(5 * p.x * p.z), p.x * p.y - 0.3); };
    const FaceWeights w = domain_face_weights(g);
    {
        MacVelocity vel = test::fill_faces(g, swirl);
        const MacVelocity before = vel;
        ViscosityParams prm;
        prm.dt = 0.01;
        ViscosityScratch sc;
        apply_viscosity(phi, Array3<float>(g.n, 0.0f), w, nullptr, g, prm, sc, vel);
        for (int a = 0; a < 3; ++a)
            for (size_t f = 0; f < vel[a].count(); ++f) ASSERT_EQ(vel[a][f], before[a][f]);
    }
    MacVelocity ref;
    int ref_iterations = 0;
    for (const int threads : {1, 2, 4}) {
        ThreadLimit limit(threads);
        MacVelocity vel = test::fill_faces(g, swirl);
        ViscosityParams prm;
        prm.dt = 0.01;
        ViscosityScratch sc;
        const ViscosityStats st = apply_viscosity(phi, Array3<float>(g.n, 3.0f), w, nullptr, g, prm, sc, vel);
        ASSERT_TRUE(st.converged);
        if (threads == 1) {
            ref = vel;
            ref_iterations = st.iterations;
            EXPECT_GT(st.iterations, 2);
            continue;
        }
        EXPECT_EQ(st.iterations, ref_iterations);
        for (int a = 0; a < 3; ++a)
            for (size_t f = 0; f < vel[a].count(); ++f) ASSERT_EQ(vel[a][f], ref[a][f]) << threads << " threads";
    }
}

}  // namespace
}  // namespace flipsim
