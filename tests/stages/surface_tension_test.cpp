// Surface tension's parts against cases solved by hand: the curvature of a sphere and a
// cylinder, a flat surface's zero curvature to the walls, and the projection of a drop at rest:
// the Laplace pressure inside and (nearly) no velocity.
#include <gtest/gtest.h>

#include <cmath>

#include "flipsim/stages/project.h"
#include "flipsim/stages/surface_tension.h"
#include "../test_util.h"

namespace flipsim {
namespace {

TEST(SurfaceTension, CurvatureOfASphereAndACylinderAtTheirSurface) {
    std::vector<double> sphere_error, cylinder_error;
    for (const double cells : {6.0, 8.0, 16.0}) {
        const GridSpec g = test::grid(48, 48, 48, 1.0 / 48);
        const Vec3d c(0.51, 0.49, 0.503);
        const double R = cells * g.dx;
        Array3<float> kappa, tmp;
        surface_curvature(test::cell_field(g, [&](const Vec3d& p) { return length(p - c) - R; }), g, kappa, tmp);
        double worst = 0;
        for (int k = 0; k < 48; ++k)
            for (int j = 0; j < 48; ++j)
                for (int i = 0; i < 48; ++i) {
                    const double r = length(g.cell_center(i, j, k) - c);
                    if (std::abs(r - R) > 0.5 * g.dx) continue;
                    // The interface's curvature, which the jump reads (κ is smoothed along the
                    // cells within a cell of it, so each holds the surface's, not its own level set's).
                    worst = std::max(worst, std::abs(kappa(i, j, k) * R / 2.0 - 1.0));
                }
        EXPECT_LT(worst, cells >= 8 ? 0.04 : 0.08) << "sphere of " << cells << " cells";
        sphere_error.push_back(worst);
        surface_curvature(test::cell_field(g, [&](const Vec3d& p) { return std::hypot(p.x - c.x, p.y - c.y) - R; }), g, kappa, tmp);
        worst = 0;
        for (int k = 0; k < 48; ++k)
            for (int j = 0; j < 48; ++j)
                for (int i = 0; i < 48; ++i) {
                    const Vec3d p = g.cell_center(i, j, k);
                    const double r = std::hypot(p.x - c.x, p.y - c.y);
                    if (std::abs(r - R) > 0.5 * g.dx) continue;
                    worst = std::max(worst, std::abs(kappa(i, j, k) * R - 1.0));
                }
        EXPECT_LT(worst, cells >= 8 ? 0.04 : 0.08) << "cylinder of " << cells << " cells";
        cylinder_error.push_back(worst);
    }
    // And it converges, about at first order (the smoothing along the surface): at 16 cells
    // under 0.6 of the error at 8.
    EXPECT_LT(sphere_error[2], 0.6 * sphere_error[1]);
    EXPECT_LT(cylinder_error[2], 0.6 * cylinder_error[1]);
}

TEST(SurfaceTension, AFlatPoolHasNoCurvatureToItsWalls) {
    const GridSpec g = test::grid(12, 16, 10, 0.1);
    Array3<float> kappa, tmp;
    surface_curvature(test::cell_field(g, [](const Vec3d& p) { return p.y - 0.737; }), g, kappa, tmp);
    for (size_t i = 0; i < kappa.count(); ++i) ASSERT_NEAR(kappa[i], 0.0f, 1e-3f);
}

TEST(SurfaceTension, ADropAtRestHoldsTheLaplacePressure) {
    for (const double cells : {8.0, 16.0}) {
        const int n = int(2 * cells) + 8;
        const GridSpec g = test::grid(n, n, n, 1.0 / n);
        const Vec3d c = Vec3d(0.5, 0.5, 0.5) + Vec3d(0.31, 0.17, 0.23) * g.dx;
        const double R = cells * g.dx, sigma = 0.07, rho = 1000, dt = 1e-3;
        const Array3<float> phi = test::cell_field(g, [&](const Vec3d& p) { return length(p - c) - R; });
        CellLabels labels(g.n, uint8_t(kAir));
        for (size_t i = 0; i < phi.count(); ++i)
            if (phi[i] < -0.01 * g.dx) labels[i] = kFluid;
        Array3<float> kappa, tmp;
        surface_curvature(phi, g, kappa, tmp);
        ProjectParams prm;
        prm.dt = dt;
        prm.density = rho;
        prm.tolerance = 1e-10;
        prm.warm_start = false;
        prm.poisson.curvature = &kappa;
        prm.poisson.jump_per_curvature = sigma * dt / (rho * g.dx);
        ProjectScratch sc;
        MacVelocity vel(g, 0.0f);
        const FaceWeights w = domain_face_weights(g);
        ASSERT_TRUE(project(labels, phi, w, g, prm, sc, vel).converged);
        const Array3<float> p = pressure_field(sc, g, prm);
        double sum = 0;
        size_t count = 0;
        for (size_t i = 0; i < p.count(); ++i)
            if (phi[i] < -2 * g.dx) {
                sum += p[i];
                ++count;
            }
        const double expected = 2 * sigma / R;
        EXPECT_NEAR(sum / double(count) / expected, 1.0, 0.03) << cells << " cells";
        // What one substep's jump leaves in the velocity (the parasitic impulse), against the
        // speed the jump alone would give a cell in dt, σκ dt / (ρ dx).
        double umax = 0;
        for (int a = 0; a < 3; ++a)
            for (size_t f = 0; f < vel[a].count(); ++f) umax = std::max(umax, double(std::abs(vel[a][f])));
        EXPECT_LT(umax, 0.05 * expected * dt / (rho * g.dx)) << cells << " cells";
    }
}

}  // namespace
}  // namespace flipsim
