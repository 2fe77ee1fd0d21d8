// The tracked surface (stages/surface.h): exact start beside walls, semi-Lagrangian advection,
// the particle constraint, the pressure labels and the faces left to ballistic particles.
#include <gtest/gtest.h>

#include <cmath>

#include "flipsim/stages/level_set.h"
#include "flipsim/stages/surface.h"
#include "../test_util.h"

using namespace flipsim;

TEST(Surface, SourceBoxBesideTheWallsIsItsTopFaceOnly) {
    const GridSpec g = test::grid(16, 16, 16, 1.0 / 16);
    Array3<float> phi;
    source_surface_phi({{Shape::box({0, 0, 0}, {1, 0.3, 1}), {}}}, g, phi);
    for (int k : {0, 7, 15})
        for (int i : {0, 8, 15})
            for (int j = 0; j < 16; ++j) {
                const double y = (j + 0.5) / 16;
                const double expect = std::clamp(y - 0.3, -kFar / 16, kFar / 16);
                ASSERT_NEAR(phi(i, j, k), expect, 1e-6) << i << " " << j << " " << k;
            }
}

TEST(Surface, AdvectionMovesAPlaneExactlyAndKeepsRestFixed) {
    const GridSpec g = test::grid(16, 16, 16, 1.0 / 16);
    Array3<float> phi(g.n), out;
    for (int k = 0; k < 16; ++k)
        for (int j = 0; j < 16; ++j)
            for (int i = 0; i < 16; ++i) phi(i, j, k) = float(((j + 0.5) / 16 - 0.47) * 0.8 + ((i + 0.5) / 16 - 0.5) * 0.6);
    // Uniform velocity: the plane φ = n·x - c moves by u·dt, linear so trilinear is exact.
    const Vec3d u(0.3, -0.2, 0.1);
    const MacVelocity vel = test::fill_faces(g, [&](const Vec3d&) { return u; });
    const double dt = 0.05;
    advect_surface_phi(phi, vel, dt, g, out);
    const double shift = (0.6 * u.x + 0.8 * u.y) * dt;
    for (int k = 0; k < 16; ++k)
        for (int j = 3; j < 13; ++j)
            for (int i = 3; i < 13; ++i) {
                if (std::abs(phi(i, j, k)) >= (kFar - 1) / 16) continue;
                ASSERT_NEAR(out(i, j, k), phi(i, j, k) - shift, 1e-6);
            }
    // No velocity: not a bit changes, whatever the field.
    const MacVelocity still(g);
    advect_surface_phi(phi, still, dt, g, out);
    for (size_t c = 0; c < phi.count(); ++c) ASSERT_EQ(out[c], phi[c]);
}

TEST(Surface, ParticlesCorrectTheSurfaceOnlyBeyondTheTolerance) {
    const GridSpec g = test::grid(4, 1, 1, 1.0);
    Array3<float> pphi(g.n), phi(g.n);
    // Cells: within τ, beyond τ, deep liquid (off band), deep air (off band).
    pphi(0, 0, 0) = 0.2f;   phi(0, 0, 0) = -0.1f;
    pphi(1, 0, 0) = 0.2f;   phi(1, 0, 0) = -0.4f;
    pphi(2, 0, 0) = -3.0f;  phi(2, 0, 0) = 0.3f;
    pphi(3, 0, 0) = 3.0f;   phi(3, 0, 0) = 2.0f;
    EXPECT_EQ(constrain_surface_to_particles(pphi, 0.5, 0.07, g, phi), 2u);
    EXPECT_FLOAT_EQ(phi(0, 0, 0), -0.1f);  // kept: the particles cannot resolve that finely
    EXPECT_FLOAT_EQ(phi(1, 0, 0), 0.2f);   // taken from the particles
    EXPECT_FLOAT_EQ(phi(2, 0, 0), -0.07f); // full neighbourhood: liquid
    EXPECT_FLOAT_EQ(phi(3, 0, 0), 2.0f);   // air, and says so
    // Near an obstacle the tolerance is a cell wider.
    Array3<float> solid(g.n, 10.0f);
    solid(1, 0, 0) = 0.5f;
    phi(1, 0, 0) = -1.2f;
    constrain_surface_to_particles(pphi, 0.5, 0.07, g, phi, &solid, 3.0);
    EXPECT_FLOAT_EQ(phi(1, 0, 0), -1.2f);
    phi(1, 0, 0) = -1.4f;
    constrain_surface_to_particles(pphi, 0.5, 0.07, g, phi, &solid, 3.0);
    EXPECT_FLOAT_EQ(phi(1, 0, 0), 0.2f);
}

TEST(Surface, PressureLabelsSnapNearCentresAndKeepFullCells) {
    const GridSpec g = test::grid(5, 1, 1, 1.0);
    CellLabels occ(g.n, kFluid), out;
    occ(4, 0, 0) = kSolid;
    Array3<float> phi(g.n), fill(g.n, 0.5f);
    phi(0, 0, 0) = -0.5f;   // liquid
    phi(1, 0, 0) = -0.005f; // within the snap of the centre: air
    phi(2, 0, 0) = 0.2f;    // air
    phi(3, 0, 0) = 0.2f;    // air by φ, but a full cell's worth of particles
    fill(3, 0, 0) = 1.0f;
    phi(4, 0, 0) = -1.0f;
    pressure_labels(occ, phi, 0.01, &fill, out);
    EXPECT_EQ(out(0, 0, 0), kFluid);
    EXPECT_EQ(out(1, 0, 0), kAir);
    EXPECT_EQ(out(2, 0, 0), kAir);
    EXPECT_EQ(out(3, 0, 0), kFluid);
    EXPECT_EQ(out(4, 0, 0), kSolid);
}

TEST(Surface, OnlyDropletsAwayFromTheLiquidMoveBallistically) {
    const GridSpec g = test::grid(8, 1, 1, 1.0);
    CellLabels occ(g.n, kAir), pressure(g.n, kAir);
    for (int i : {0, 1, 2}) occ(i, 0, 0) = kFluid;  // a pool: 0, 1 resolved, 2 the layer above
    pressure(0, 0, 0) = pressure(1, 0, 0) = kFluid;
    occ(6, 0, 0) = kFluid;                          // a droplet
    FaceWeights w = domain_face_weights(g);
    FaceFlags valid(g);
    Array3<uint8_t> near, tmp;
    mark_ballistic_faces(occ, pressure, w, g, valid, near, tmp);
    for (int i = 1; i <= 4; ++i) EXPECT_EQ(valid.u(i, 0, 0), 0) << i;  // extrapolated from the pool
    EXPECT_EQ(valid.u(6, 0, 0), 1);
    EXPECT_EQ(valid.u(7, 0, 0), 1);
}

TEST(Surface, HoldingTheVolumeMovesTheSurfaceAlongItsNormalOnly) {
    const GridSpec g = test::grid(16, 16, 16, 1.0 / 16);
    // A tilted plane and a ball, each given a target 0.23 dx of surface away from what it holds.
    const auto plane = [](const Vec3d& x, double c) { return 0.6 * x.x + 0.8 * x.y - c; };
    const auto ball = [](const Vec3d& x, double r) { return length(x - Vec3d(0.5, 0.45, 0.5)) - r; };
    for (int shape = 0; shape < 2; ++shape) {
        const double c0 = shape == 0 ? 0.53 : 0.3, dc = 0.23 / 16;
        auto field = [&](double c) {
            Array3<float> phi(g.n);
            for (int k = 0; k < 16; ++k)
                for (int j = 0; j < 16; ++j)
                    for (int i = 0; i < 16; ++i) {
                        const Vec3d x = g.cell_center(i, j, k);
                        phi(i, j, k) = float(std::clamp(shape == 0 ? plane(x, c) : ball(x, c), -kFar / 16, kFar / 16));
                    }
            return phi;
        };
        Array3<float> phi = field(c0);
        const double target = tracked_volume(field(c0 + dc), g);
        ASSERT_GT(std::abs(target - tracked_volume(phi, g)), 1e-4);
        double moved = 0;
        for (int it = 0; it < 3; ++it) moved += hold_tracked_volume(phi, target, g);
        EXPECT_NEAR(tracked_volume(phi, g) / target, 1.0, 1e-5) << shape;
        // The surface moved by the shift, and the cells off the band kept ±kFar·dx exactly.
        EXPECT_NEAR(moved, dc, (shape == 0 ? 0.005 : 0.05) * dc) << shape;
        const Array3<float> start = field(c0);
        for (size_t c = 0; c < phi.count(); ++c) {
            if (std::abs(start[c]) >= float(kFar / 16)) ASSERT_EQ(phi[c], start[c]);
            else ASSERT_LT(std::abs(phi[c]), float(kFar / 16));
        }
    }
    // At its volume, not a bit changes.
    Array3<float> phi(g.n);
    for (size_t c = 0; c < phi.count(); ++c) phi[c] = float(std::clamp(plane(g.cell_center(int(c % 16), int(c / 16 % 16), int(c / 256)), 0.41), -kFar / 16, kFar / 16));
    const Array3<float> before = phi;
    EXPECT_EQ(hold_tracked_volume(phi, tracked_volume(phi, g), g), 0.0);
    for (size_t c = 0; c < phi.count(); ++c) ASSERT_EQ(phi[c], before[c]);
}

TEST(Surface, HoldingTheVolumeOfASurfaceOnACellFaceMovesItAtMostAQuarterCell) {
    // A pool whose surface lies on a cell face: its cells' estimates are exactly 0 and 1, so
    // only the side the surface moves to counts; and a target far off moves it ¼ dx at most.
    const double dx = 1.0 / 16;
    const GridSpec g = test::grid(16, 16, 16, dx);
    Array3<float> phi(g.n);
    for (size_t c = 0; c < phi.count(); ++c) phi[c] = float(std::clamp((int(c / 16 % 16) + 0.5) * dx - 0.5, -kFar * dx, kFar * dx));
    const double v0 = tracked_volume(phi, g), area = 1.0;
    EXPECT_NEAR(v0, 0.5, 1e-6);
    Array3<float> up = phi;
    EXPECT_NEAR(hold_tracked_volume(up, v0 + 0.1 * dx * area, g), 0.1 * dx, 1e-6);
    EXPECT_NEAR(tracked_volume(up, g), v0 + 0.1 * dx * area, 1e-6);
    Array3<float> down = phi;
    EXPECT_NEAR(hold_tracked_volume(down, v0 - 0.1 * dx * area, g), -0.1 * dx, 1e-6);
    EXPECT_NEAR(tracked_volume(down, g), v0 - 0.1 * dx * area, 1e-6);
    Array3<float> far = phi;
    EXPECT_NEAR(hold_tracked_volume(far, v0 + 2 * dx * area, g), 0.25 * dx, 1e-9);
}
