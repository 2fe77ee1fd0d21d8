// A floating ball at its Archimedes draft stays put, and a body shares its momentum with a free
// ball of liquid at finer grids (1-2 s runs, label "slow").
#include <gtest/gtest.h>

#include <cmath>

#include "flipsim/sim/simulation.h"
#include "io/scene_json.h"
#include "../sim/body_momentum_case.h"

using namespace flipsim;

namespace {
// A tank 0.4 m across (32 cells) filled to `level`, with one obstacle.
std::string tank(double level, const std::string& obstacle, const std::string& extra = "") {
    return R"({"domain": {"min": [0,0,0], "max": [0.4,0.4,0.4], "resolution": 32},)" + extra +
           R"("liquids": [{"shape": "box", "min": [0,0,0], "max": [0.4,)" + std::to_string(level) + R"(,0.4]}],
              "obstacles": [)" + obstacle + R"(],
              "output": {"fps": 30, "frames": 60}})";
}
}  // namespace

TEST(RigidBody, AFloatingBallAtItsDraftStaysPut) {
    // Half-density balls whose centres start at the water line (the liquid is not seeded
    // inside them, so the level stays), at two heights off the cell faces and two seeds.
    for (const double level : {0.2, 0.2085})
        for (const int seed : {1, 2}) {
            const std::string ball = R"({"shape": "sphere", "center": [0.2,)" + std::to_string(level) +
                                     R"(,0.2], "radius": 0.05, "motion": {"type": "rigid", "density": 500}})";
            Simulation sim(io::parse_scene(tank(level, ball, R"("solver": {"seed": )" + std::to_string(seed) + "},"), "still.json"));
            const Vec3d x0 = sim.bodies()[0].state.x;
            for (int f = 0; f < 45; ++f) sim.advance_frame();
            const Vec3d x45 = sim.bodies()[0].state.x;
            for (int f = 45; f < 60; ++f) sim.advance_frame();  // 2 s
            const RigidBodyState& s = sim.bodies()[0].state;
            // It settles within a tenth of its radius of the exact draft (at 4 cells a radius the
            // discrete one is about 1-3 mm deeper) and then stays: its drift over the last half
            // second below 1 mm/s, and its speed at 2 s too.
            EXPECT_LT(length(s.x - x0), 0.1 * 0.05) << "level " << level << " seed " << seed;
            EXPECT_LT(length(s.x - x45) / 0.5, 1e-3) << "level " << level << " seed " << seed;
            EXPECT_LT(length(s.v), 1e-3) << "level " << level << " seed " << seed;
            std::printf("level %.4f m, seed %d: settled %.2f mm from its start, drift over the last 0.5 s %.3f mm/s, speed at 2 s %.3f mm/s\n",
                        level, seed, 1e3 * length(s.x - x0), 1e3 * length(s.x - x45) / 0.5, 1e3 * length(s.v));
        }
}

TEST(RigidBody, ABodyAndAFreeBallOfLiquidShareTheirMomentumAtFinerGrids) {
    // The body 4 and 4.8 cells in radius (before the ledger the loss did not converge: 1.95 %
    // over the second at 40³).
    for (const int resolution : {40, 48})
        for (const char* v : {"[0.04, 0, 0]", "[0.04, 0.01, 0]"}) test::expect_body_momentum_held(resolution, v);
}
