// Still water stays still wherever its surface lies (issue: the pool that boiled unless its
// surface sat on a cell face). A 32³ tank filled to h = 19 + k/8 cells, default seeding
// (jittered), FLIP and PIC, with and without an obstacle: after 1 s no particle may move faster
// than 1 mm/s.
#include <gtest/gtest.h>

#include <cmath>
#include <tuple>

#include "flipsim/sim/simulation.h"
#include "io/scene_json.h"

using namespace flipsim;

namespace {
Scene tank(double h_cells, double flip_ratio) {
    Scene s = io::parse_scene(R"({"domain": {"resolution": 32},
      "liquids": [{"shape": "box", "min": [0, 0, 0], "max": [1, 0.5, 1]}],
      "solver": {"flip_ratio": 0.95}, "output": {"fps": 30}})", "tank.json");
    s.liquids[0].shape = Shape::box({0, 0, 0}, {1, h_cells / 32.0, 1});
    s.solver.flip_ratio = flip_ratio;
    return s;
}

struct Rest {
    double max_speed = 0;
    double volume_drift = 0;
    size_t lost = 0;
};

Rest run_for(Scene s, double seconds) {
    Simulation sim(s);
    const FrameStats f0 = sim.measure();
    FrameStats f;
    while (sim.time() < seconds - 1e-9) f = sim.advance_frame();
    EXPECT_EQ(f.inside_solids, 0u);
    return {f.max_speed, std::abs(f.liquid_volume / f0.liquid_volume - 1), f0.particles - f.particles};
}

class StillTank : public ::testing::TestWithParam<std::tuple<double, int>> {};
}  // namespace

TEST_P(StillTank, StaysStillAtAnyFillHeight) {
    const auto [flip, k] = GetParam();
    const double h = 19 + k / 8.0;
    Scene s = tank(h, flip);
    ASSERT_EQ(s.solver.jitter, 1.0);  // default seeding
    const Rest r = run_for(s, 1.0);
    std::printf("h = %.3f cells, flip_ratio %.2f: max speed after 1 s %.2e m/s, volume drift %.1e\n", h, flip,
                r.max_speed, r.volume_drift);
    EXPECT_LE(r.max_speed, 1e-3);
    EXPECT_LT(r.volume_drift, 1e-3);
    EXPECT_EQ(r.lost, 0u);
}

INSTANTIATE_TEST_SUITE_P(FlipAndPic, StillTank,
                         ::testing::Combine(::testing::Values(0.95, 0.0), ::testing::Range(0, 8)),
                         [](const auto& test_info) {
                             return std::string(std::get<0>(test_info.param) > 0 ? "Flip" : "Pic") + "_h19_" +
                                    std::to_string(std::get<1>(test_info.param)) + "of8";
                         });

TEST(StillTankVariants, OtherSeedsJittersAndBlendsStayStill) {
    // Not just the default seed and jitter: rest must not hinge on a lucky particle layout.
    struct Case { double h; uint64_t seed; double jitter; double flip; bool apic = false; };
    for (const Case c : {Case{19.3, 7, 1.0, 0.95}, Case{19.55, 3, 0.5, 0.6}, Case{19.8, 11, 0.25, 1.0},
                         Case{19.17, 5, 0.8, 0.0, true}, Case{19.62, 9, 1.0, 0.0, true}}) {
        Scene s = tank(c.h, c.flip);
        if (c.apic) s.solver.transfer = TransferKind::Apic;
        s.solver.seed = c.seed;
        s.solver.jitter = c.jitter;
        const Rest r = run_for(s, 1.0);
        std::printf("h = %.2f, seed %llu, jitter %.2f, %s: max speed %.2e m/s\n", c.h,
                    static_cast<unsigned long long>(c.seed), c.jitter,
                    c.apic ? "APIC" : ("flip_ratio " + std::to_string(c.flip)).c_str(), r.max_speed);
        EXPECT_LE(r.max_speed, 1e-3);
    }
}

TEST(StillTankVariants, SubmergedAndPiercingSpheresStayStillAtMidCellHeights) {
    // Cut cells around a submerged sphere, and a sphere through the surface, whose level set
    // near the solid the particles alone would get wrong.
    for (double cy : {0.3, 0.55})
        for (double flip : {0.95, 0.0, -1.0}) {  // -1: APIC
            Scene s = tank(19.5, std::max(flip, 0.0));
            if (flip < 0) s.solver.transfer = TransferKind::Apic;
            Obstacle o;
            o.shape = Shape::sphere({0.5, cy, 0.5}, 0.15);
            o.pivot = o.shape.center;
            s.obstacles.push_back(o);
            const Rest r = run_for(s, 1.0);
            std::printf("sphere at y = %.2f, h = 19.5 cells, %s: max speed %.2e m/s\n", cy,
                        flip < 0 ? "APIC" : ("flip_ratio " + std::to_string(flip)).c_str(), r.max_speed);
            EXPECT_LE(r.max_speed, 1e-3);
        }
}
