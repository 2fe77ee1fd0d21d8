// Advection order: in a rigid rotation (linear, so trilinear sampling is exact) the only error
// is the time integrator's; its observed order must match the scheme.
#include <gtest/gtest.h>

#include <cmath>

#include "flipsim/grid/sample.h"
#include "flipsim/stages/advect.h"
#include "../test_util.h"

using namespace flipsim;

namespace {
double rotation_error(AdvectionScheme s, int steps) {
    const GridSpec g = test::grid(16, 16, 4, 1.0 / 16);
    const Vec3d c(0.5, 0.5, 0.125);
    const double omega = 2.0;
    const MacVelocity vel = test::fill_faces(g, [&](Vec3d p) { return Vec3d(-omega * (p.y - c.y), omega * (p.x - c.x), 0); });
    const double T = 1.0, dt = T / steps;
    Vec3d x(0.75, 0.5, 0.125);
    for (int i = 0; i < steps; ++i)
        x = advect_point(x, dt, s, [&](const Vec3d& q) { return sample_velocity(vel, g, q); });
    const Vec3d exact(c.x + 0.25 * std::cos(omega * T), c.y + 0.25 * std::sin(omega * T), c.z);
    return length(x - exact);
}
double observed_order(AdvectionScheme s, int n) {
    return std::log2(rotation_error(s, n) / rotation_error(s, 2 * n));
}
}  // namespace

TEST(Advect, EulerIsFirstOrder) { EXPECT_NEAR(observed_order(AdvectionScheme::Euler, 64), 1.0, 0.15); }
TEST(Advect, Rk2IsSecondOrder) { EXPECT_NEAR(observed_order(AdvectionScheme::RK2, 16), 2.0, 0.15); }
TEST(Advect, Rk3IsThirdOrder) { EXPECT_NEAR(observed_order(AdvectionScheme::RK3, 16), 3.0, 0.2); }
TEST(Advect, Rk4IsFourthOrder) { EXPECT_NEAR(observed_order(AdvectionScheme::RK4, 8), 4.0, 0.2); }
TEST(Advect, HigherOrderIsMoreAccurate) {
    EXPECT_LT(rotation_error(AdvectionScheme::RK4, 16), rotation_error(AdvectionScheme::RK2, 16));
    EXPECT_LT(rotation_error(AdvectionScheme::RK2, 16), rotation_error(AdvectionScheme::Euler, 16));
}
