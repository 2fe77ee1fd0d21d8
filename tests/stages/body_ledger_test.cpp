// The bodies' ledger (stages/body_ledger.h): what it takes away before G2P is exactly the
// momentum G2P hands the particles through its faces, and the push-out reports the impulses it
// gives the particles off each obstacle.
#include <gtest/gtest.h>

#include <random>

#include "io/scene_json.h"
#include "flipsim/particles/binning.h"
#include "flipsim/particles/seeding.h"
#include "flipsim/stages/body_ledger.h"
#include "flipsim/stages/g2p.h"
#include "flipsim/stages/p2g.h"
#include "flipsim/stages/push_out.h"
#include "../test_util.h"

using namespace flipsim;

TEST(BodyLedger, WhatItTakesBeforeG2PIsWhatG2PHandsTheParticles) {
    const Scene scene = io::parse_scene(R"({"domain": {"min": [0,0,0], "max": [0.4,0.4,0.4], "resolution": 20},
        "liquids": [{"shape": "sphere", "center": [0.2,0.21,0.19], "radius": 0.15}],
        "obstacles": [{"shape": "sphere", "center": [0.19,0.2,0.2], "radius": 0.05, "motion": {"type": "rigid", "density": 500}}]})",
                                        "ledger.json");
    const GridSpec g = scene.grid();
    const SolidStep solids(scene.obstacles, 0.0, 0.01);
    for (const double flip : {0.0, 0.95})
        for (const unsigned seed : {1u, 7u}) {
            SCOPED_TRACE("flip ratio " + std::to_string(flip) + ", seed " + std::to_string(seed));
            SeedParams sp;
            sp.seed = seed;
            sp.jitter = 0.5 + 0.1 * seed;
            Particles p = seed_liquids(scene.liquids, g, sp, &solids);
            ASSERT_GT(p.size(), 10000u);
            std::mt19937 rng(seed);
            std::uniform_real_distribution<float> u(-1.0f, 1.0f);
            for (size_t i = 0; i < p.size(); ++i) {
                p.vx[i] = u(rng);
                p.vy[i] = u(rng);
                p.vz[i] = u(rng);
            }
            if (flip == 0.0) {
                p.set_affine(true);
                for (auto& c : p.affine)
                    for (float& x : c) x = 3.0f * u(rng);
            }
            ParticleBins bins;
            BinScratch scratch;
            bin_particles(p, g, bins, scratch);
            MacVelocity p2g;
            FaceFlags valid;
            MacArrays<float> weights;
            particles_to_grid(p, bins, g, p2g, valid, &weights);
            BodyLedger L;
            open_body_ledger(solids, {0}, g, p2g, weights, 1.0, L);
            ASSERT_GT(L.faces.size(), 1000u);
            // The grid changes on the ledger's faces only (elsewhere G2P hands nothing on): a
            // new velocity and a saved one that is not P2G's (as the boundary stages make it).
            MacVelocity vel = p2g, saved = p2g;
            for (const BodyLedger::Face& f : L.faces) {
                vel[f.axis][f.index] += u(rng);
                saved[f.axis][f.index] += 0.5f * u(rng);
            }
            const Vec3d before = test::momentum(p, 1.0);
            charge_transfer(vel, saved, flip, L);
            grid_to_particles(vel, saved, flip, g, p);
            const Vec3d handed = test::momentum(p, 1.0) - before;
            const Vec3d taken = L.owed[0];
            // Against a change of some hundreds: float velocities, double sums.
            EXPECT_GT(length(handed), 10.0);
            EXPECT_LT(length(handed + taken), 1e-4 * length(handed));
        }
}

TEST(BodyLedger, ThePushOutReportsTheImpulseItGaveEachObstacle) {
    const Scene scene = io::parse_scene(R"({"domain": {"min": [0,0,0], "max": [1,1,1], "resolution": 10},
        "obstacles": [{"shape": "sphere", "center": [0.3,0.5,0.5], "radius": 0.1, "motion": {"type": "rigid", "density": 500}},
                      {"shape": "box", "min": [0.6,0.4,0.4], "max": [0.8,0.6,0.6]}]})",
                                        "push.json");
    const GridSpec g = scene.grid();
    const SolidStep solids(scene.obstacles, 0.0, 0.01);
    Particles p;
    // Just inside the sphere, moving into it along −x; just inside the box, moving along +x and
    // sideways; one in the open.
    p.push_back({0.399, 0.5, 0.5}, {-2.0, 0.5, 0.0});
    p.push_back({0.601, 0.5, 0.5}, {3.0, 1.0, 0.0});
    p.push_back({0.5, 0.2, 0.5}, {1.0, 1.0, 1.0});
    std::vector<Vec3d> J;
    push_out_of_solids(g, 1e-3 * g.dx, p, {}, &solids, nullptr, &J);
    ASSERT_EQ(J.size(), 2u);
    // The sphere took the particle's −2 m/s into it (its tangential 0.5 m/s stays), the box its
    // 3 m/s; the one in the open nothing.
    EXPECT_NEAR(J[0].x, 2.0, 1e-3);
    EXPECT_NEAR(J[0].y, 0.0, 1e-3);
    EXPECT_NEAR(J[1].x, -3.0, 1e-3);
    EXPECT_NEAR(J[1].y, 0.0, 1e-3);
    EXPECT_NEAR(p.vy[0], 0.5f, 1e-6);
    EXPECT_NEAR(p.vx[2], 1.0f, 1e-6);
}
