// Grid operators on analytic fields (docs/architecture.md §6): exact answers, no tolerance games.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include "flipsim/core/float_box.h"

#include "flipsim/grid/operators.h"
#include "flipsim/grid/sample.h"
#include "flipsim/particles/seeding.h"
#include "flipsim/pressure/poisson.h"
#include "flipsim/stages/boundary.h"
#include "../test_util.h"

using namespace flipsim;

TEST(Grid, DivergenceOfLinearFieldIsThree) {
    const GridSpec g = test::grid(8, 5, 6, 0.1, {0.3, -0.2, 1.0});
    const MacVelocity vel = test::fill_faces(g, [](Vec3d p) { return p; });
    for (int k = 0; k < g.n.z; ++k)
        for (int j = 0; j < g.n.y; ++j)
            for (int i = 0; i < g.n.x; ++i) EXPECT_NEAR(divergence(vel, g, i, j, k), 3.0, 1e-4);
}

TEST(Grid, TrilinearSamplingReproducesLinearFields) {
    const GridSpec g = test::grid(7, 6, 5, 0.25, {1, 2, 3});
    auto f = [](Vec3d p) { return Vec3d(2 * p.x - p.y + 0.5 * p.z + 1, -p.x + 3 * p.z, 0.25 * p.y - 2); };
    const MacVelocity vel = test::fill_faces(g, f);
    for (int s = 0; s < 200; ++s) {
        // Points well inside the sample lattices of all three components.
        const Vec3d p = g.origin + Vec3d(0.6 + 5.8 * hash_uniform(7, s, 0), 0.6 + 4.8 * hash_uniform(7, s, 1),
                                         0.6 + 3.8 * hash_uniform(7, s, 2)) * g.dx;
        const Vec3d got = sample_velocity(vel, g, p), want = f(p);
        for (int a = 0; a < 3; ++a) EXPECT_NEAR(got[a], want[a], 2e-5) << "axis " << a;
    }
}

TEST(Grid, FaceAndCellPositionsFollowTheMacLayout) {
    const GridSpec g = test::grid(4, 4, 4, 0.5, {1, 0, 0});
    EXPECT_EQ(g.face_center(0, 2, 1, 3), Vec3d(2.0, 0.75, 1.75));
    EXPECT_EQ(g.face_center(1, 2, 1, 3), Vec3d(2.25, 0.5, 1.75));
    EXPECT_EQ(g.cell_center(0, 0, 0), Vec3d(1.25, 0.25, 0.25));
    EXPECT_EQ(g.face_size(2), (Index3{4, 4, 5}));
}

TEST(Grid, MatrixFreeLaplacianMatchesHandStencil) {
    // 4x4x4 grid, FLUID in the lower 4x2x4 cells, AIR above; θ = 1 (no ghost fluid) so the
    // stencil is the textbook one: diag = open faces (+1 per AIR neighbour), -1 per FLUID one.
    const GridSpec g = test::grid(4, 4, 4, 1.0);
    CellLabels labels(g.n, kAir);
    for (int k = 0; k < 4; ++k)
        for (int j = 0; j < 2; ++j)
            for (int i = 0; i < 4; ++i) labels(i, j, k) = kFluid;
    Array3<float> phi(g.n, 1.0f);
    PoissonOptions opt;
    opt.ghost_fluid = false;
    PoissonSystem A;
    build_poisson(labels, phi, domain_face_weights(g), opt, A);
    ASSERT_EQ(A.size(), 32u);
    std::vector<double> x(A.size()), y(A.size());
    for (size_t u = 0; u < x.size(); ++u) x[u] = hash_uniform(3, u, 0) - 0.5;
    apply_poisson(A, x, y);
    auto X = [&](int i, int j, int k) -> double {
        if (i < 0 || i > 3 || k < 0 || k > 3 || j < 0 || j > 1) return 0.0;
        return x[size_t(A.unknown_of_cell[g.cell_index(i, j, k)])];
    };
    for (int k = 0; k < 4; ++k)
        for (int j = 0; j < 2; ++j)
            for (int i = 0; i < 4; ++i) {
                // Walls (domain sides) are closed: no term. The face to the AIR cell above (j=1)
                // counts in the diagonal only.
                double diag = 0, off = 0;
                const int nb[6][3] = {{i - 1, j, k}, {i + 1, j, k}, {i, j - 1, k}, {i, j + 1, k}, {i, j, k - 1}, {i, j, k + 1}};
                for (const auto& c : nb) {
                    if (c[0] < 0 || c[0] > 3 || c[1] < 0 || c[2] < 0 || c[2] > 3) continue;  // wall
                    diag += 1;
                    off += X(c[0], c[1], c[2]);
                }
                const double want = diag * X(i, j, k) - off;
                EXPECT_NEAR(y[size_t(A.unknown_of_cell[g.cell_index(i, j, k)])], want, 1e-12);
            }
}

// The guards' float box (core/float_box.h) must give the double comparison's answer for every
// float, also for the floats next to a bound that float cannot represent, NaN and ±Inf.
TEST(FloatBox, GivesTheDoubleComparisonForEveryFloatNearTheBounds) {
    std::mt19937_64 rng(7);
    std::uniform_real_distribution<double> U(-3.0, 3.0);
    const float inf = std::numeric_limits<float>::infinity();
    for (int t = 0; t < 2000; ++t) {
        // Bounds: random doubles (almost never floats), and every 4th an exact float.
        Vec3d lo(U(rng), U(rng), U(rng)), hi = lo + Vec3d(std::abs(U(rng)), std::abs(U(rng)), std::abs(U(rng)));
        if (t % 4 == 0)
            for (int a = 0; a < 3; ++a) { lo[a] = double(float(lo[a])); hi[a] = double(float(hi[a])); }
        const FloatBox box(lo, hi);
        auto check = [&](float x, float y, float z) {
            const bool want = double(x) >= lo.x && double(x) <= hi.x && double(y) >= lo.y && double(y) <= hi.y &&
                              double(z) >= lo.z && double(z) <= hi.z;
            ASSERT_EQ(box.contains(x, y, z) == 1u, want) << x << " " << y << " " << z;
        };
        const float mid[3] = {float(0.5 * (lo.x + hi.x)), float(0.5 * (lo.y + hi.y)), float(0.5 * (lo.z + hi.z))};
        for (int a = 0; a < 3; ++a)
            for (double bound : {lo[a], hi[a]}) {
                float f = float(bound);
                for (int s = 0; s < 3; ++s) f = std::nextafter(f, -inf);
                for (int s = 0; s < 7; ++s, f = std::nextafter(f, inf)) {  // the floats around the bound
                    float p[3] = {mid[0], mid[1], mid[2]};
                    p[a] = f;
                    check(p[0], p[1], p[2]);
                }
            }
        check(std::numeric_limits<float>::quiet_NaN(), mid[1], mid[2]);
        check(mid[0], inf, mid[2]);
        check(mid[0], mid[1], -inf);
    }
    EXPECT_EQ(finite_bit(1.0f), 1u);
    EXPECT_EQ(finite_bit(std::numeric_limits<float>::max()), 1u);
    EXPECT_EQ(finite_bit(inf), 0u);
    EXPECT_EQ(finite_bit(-inf), 0u);
    EXPECT_EQ(finite_bit(std::numeric_limits<float>::quiet_NaN()), 0u);
}
