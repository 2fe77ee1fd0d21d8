// APIC transfers (Jiang et al. 2015) on the MAC grid: an affine velocity field survives G2P and
// P2G exactly, and the transfers conserve angular momentum, which PIC's do not.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include "flipsim/particles/binning.h"
#include "flipsim/particles/seeding.h"
#include "flipsim/sim/diagnostics.h"
#include "flipsim/simd/simd.h"
#include "flipsim/stages/g2p.h"
#include "flipsim/stages/p2g.h"
#include "../test_util.h"

using namespace flipsim;

namespace {
struct SimdSwitch {
    bool was = simd_enabled();
    ~SimdSwitch() { set_simd_enabled(was); }
};

/// u_a(x) = g_a + G_a · x.
struct Affine {
    double g[3], G[3][3];
    double at(int a, const Vec3d& x) const { return g[a] + G[a][0] * x.x + G[a][1] * x.y + G[a][2] * x.z; }
};

void round_trip(Particles& p, const GridSpec& g, MacVelocity& vel, FaceFlags& valid) {
    ParticleBins bins;
    BinScratch scratch;
    bin_particles(p, g, bins, scratch);
    particles_to_grid(p, bins, g, vel, valid);
    // dt = 0: G2P only (the positions stay), through the same pass a substep uses.
    grid_to_particles_and_advect(vel, vel, 0.0, 0.0, AdvectionScheme::Euler, g, p);
}
}  // namespace

TEST(Apic, AnAffineVelocityFieldSurvivesG2PAndP2GExactly) {
    SimdSwitch keep;
    for (const unsigned seed : {1u, 2u, 3u})
        for (const bool vectorized : {true, false}) {
            set_simd_enabled(vectorized);
            SCOPED_TRACE("seed " + std::to_string(seed) + (simd_enabled() ? ", vectorized" : ", scalar"));
            std::mt19937 rng(seed);
            std::uniform_real_distribution<double> u(-2.0, 2.0);
            const GridSpec g = test::grid(20, 18, 16, 0.05, {-0.2, 0.1, 0.3});
            Affine f;
            for (int a = 0; a < 3; ++a) {
                f.g[a] = u(rng);
                for (int d = 0; d < 3; ++d) f.G[a][d] = 3 * u(rng);  // 1/s
            }
            MacVelocity vel = test::fill_faces(g, [&](const Vec3d& x) { return Vec3d(f.at(0, x), f.at(1, x), f.at(2, x)); });
            // A jittered blob with a free edge, and a varied jitter and count per seed, away from
            // the domain sides (where the stencils clamp).
            SeedParams sp;
            sp.seed = seed;
            sp.particles_per_cell = seed == 2 ? 5 : 8;
            sp.jitter = 0.3 * seed;
            const Vec3d c = g.origin + Vec3d(10, 9, 8) * g.dx;
            Particles p = seed_liquids({{Shape::sphere(c, 6.3 * g.dx), {0, 0, 0}}}, g, sp);
            ASSERT_GT(p.size(), 4000u);
            p.set_affine(true);
            grid_to_particles_and_advect(vel, vel, 0.0, 0.0, AdvectionScheme::Euler, g, p);
            double dv = 0, dC = 0;
            for (size_t i = 0; i < p.size(); ++i)
                for (int a = 0; a < 3; ++a) {
                    dv = std::max(dv, std::abs(p.velocity(i)[a] - f.at(a, p.position(i))));
                    for (int d = 0; d < 3; ++d) dC = std::max(dC, std::abs(p.affine[3 * a + d][i] - f.G[a][d]));
                }
            EXPECT_LT(dv, 2e-6);  // float round-off of values up to ~6 m/s
            EXPECT_LT(dC, 2e-4);  // differences of floats over dx
            // P2G: every face a particle reaches gets the field's value there, up to the
            // outermost faces of the blob, where plain PIC averages are biased to the inside.
            FaceFlags valid;
            ParticleBins bins;
            BinScratch scratch;
            bin_particles(p, g, bins, scratch);
            MacVelocity back;
            particles_to_grid(p, bins, g, back, valid);
            double du = 0;
            size_t faces = 0;
            for (int a = 0; a < 3; ++a) {
                const Index3 n = back[a].size();
                for (int k = 0; k < n.z; ++k)
                    for (int j = 0; j < n.y; ++j)
                        for (int i = 0; i < n.x; ++i) {
                            if (!valid[a](i, j, k)) continue;
                            ++faces;
                            du = std::max(du, std::abs(back[a](i, j, k) - f.at(a, g.face_center(a, i, j, k))));
                        }
            }
            EXPECT_GT(faces, 3000u);
            EXPECT_LT(du, 1e-5);
            // The same particles without their affine part: PIC misses by the gradient's size.
            p.set_affine(false);
            particles_to_grid(p, bins, g, back, valid);
            double pic = 0;
            for (int a = 0; a < 3; ++a) {
                const Index3 n = back[a].size();
                for (int k = 0; k < n.z; ++k)
                    for (int j = 0; j < n.y; ++j)
                        for (int i = 0; i < n.x; ++i)
                            if (valid[a](i, j, k))
                                pic = std::max(pic, std::abs(back[a](i, j, k) - f.at(a, g.face_center(a, i, j, k))));
            }
            EXPECT_GT(pic, 1e3 * du);
        }
}

TEST(Apic, TransfersConserveAngularMomentumOver100RoundTrips) {
    SimdSwitch keep;
    const GridSpec g = test::grid(24, 24, 24, 1.0 / 24);
    const Vec3d c(0.5, 0.5, 0.5), w(1.0, -2.0, 3.0);
    for (const bool vectorized : {true, false}) {
        set_simd_enabled(vectorized);
        SCOPED_TRACE(simd_enabled() ? "vectorized" : "scalar");
        SeedParams sp;
        sp.seed = 7;
        // A rotating ball with random velocities on top: no field the transfers reproduce as is.
        Particles start = seed_liquids({{Shape::sphere(c, 0.3), {0, 0, 0}}}, g, sp);
        std::mt19937 rng(11);
        std::uniform_real_distribution<double> noise(-0.5, 0.5);
        for (size_t i = 0; i < start.size(); ++i) {
            const Vec3d v = cross(w, start.position(i) - c) + Vec3d(noise(rng), noise(rng), noise(rng));
            start.vx[i] = float(v.x);
            start.vy[i] = float(v.y);
            start.vz[i] = float(v.z);
        }
        MacVelocity vel;
        FaceFlags valid;
        double drift[2];
        for (const bool apic : {true, false}) {
            Particles p = start;
            p.set_affine(apic);
            const Vec3d L0 = angular_momentum(p, g, c, 1.0);
            double worst = 0;
            for (int trip = 0; trip < 100; ++trip) {
                round_trip(p, g, vel, valid);
                worst = std::max(worst, length(angular_momentum(p, g, c, 1.0) - L0) / length(L0));
            }
            drift[apic] = worst;
        }
        std::printf("angular momentum over 100 round trips (%s): APIC %.2e, PIC %.2e relative\n",
                    simd_enabled() ? "vectorized" : "scalar", drift[1], drift[0]);
        EXPECT_LT(drift[1], 1e-6);
        EXPECT_GT(drift[0], 0.05);  // PIC's averaging loses the rotation's momentum
    }
}

TEST(Apic, TheGuardsSeeANonFiniteAffineVelocity) {
    // A NaN in C would reach the grid at the next P2G; the particle guards name it there and then.
    Particles p;
    p.set_affine(true);
    for (int i = 0; i < 10; ++i) p.push_back({0.1 * i, 0.2, 0.3}, {1, 0, 0});
    EXPECT_EQ(count_non_finite(p), 0u);
    p.affine[5][7] = std::numeric_limits<float>::quiet_NaN();
    EXPECT_EQ(count_non_finite(p), 1u);
    EXPECT_FALSE(particle_is_finite(p, 7));
    EXPECT_TRUE(particle_is_finite(p, 6));
}
