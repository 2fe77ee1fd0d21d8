// Long runs (ctest label "slow"; .ci/run runs them): the liquid volume holds over 10 s.
#include <gtest/gtest.h>

#include <cmath>

#include "flipsim/sim/simulation.h"
#include "io/scene_json.h"

using namespace flipsim;

// (fps, seed): the particle upkeep runs at fixed simulated times (solver.upkeep_rate), so the
// volume must hold however often frames are written; seeds vary with the frame rate, so the
// bound does not hinge on one lucky particle layout.
class SlowVolume : public ::testing::TestWithParam<std::pair<double, int>> {};

TEST_P(SlowVolume, DamBreak32HoldsItsVolumeWithinOnePercentFor10s) {
    Scene s = io::load_scene_file(std::string(FLIPSIM_SOURCE_DIR) + "/scenes/dam_break.json");
    s.resolution = {32, 32, 32};
    s.output.fps = GetParam().first;
    s.solver.seed = uint64_t(GetParam().second);
    Simulation sim(s);
    const FrameStats f0 = sim.measure();
    double worst = 0, worst_t = 0, density_ms = 0, total_ms = 0;
    while (sim.time() < 10.0 - 1e-9) {
        const FrameStats f = sim.advance_frame();
        const double drift = std::abs(f.liquid_volume / f0.liquid_volume - 1);
        if (drift > worst) { worst = drift; worst_t = f.time; }
        density_ms += f.ms[Stage::Density];
        total_ms += 1e3 * f.wall_seconds;
        ASSERT_TRUE(std::isfinite(f.kinetic_energy));
    }
    std::printf("dam break 32^3, %g fps, seed %d, 10 s: worst volume drift %.2f%% (at t = %.2f s); volume mechanism %.1f%% of the run\n",
                GetParam().first, GetParam().second, 100 * worst, worst_t, 100 * density_ms / total_ms);
    EXPECT_LE(worst, 0.01);
}

INSTANTIATE_TEST_SUITE_P(FrameRatesAndSeeds, SlowVolume,
                         ::testing::Values(std::pair{30.0, 1}, std::pair{30.0, 2}, std::pair{10.0, 3}, std::pair{24.0, 4},
                                           std::pair{60.0, 5}),
                         [](const auto& info) {
                             return std::to_string(int(info.param.first)) + "fps_seed" + std::to_string(info.param.second);
                         });

// The tracked surface (which the pressure reads) keeps its volume too: a sloshing tank's mean
// level after 3 s. Before surface.h hold_tracked_volume it fell 0.27-0.38 dx (the advection's
// smoothing; the particles' volume correction held theirs, and τ = ½ dx let the two part).
TEST(SlowVolume, ASloshingTanksTrackedLevelHoldsItsHeight) {
    for (const double depth : {0.3, 0.2931, 0.2547}) {
        const Scene s = io::parse_scene(R"({"domain": {"min": [0,0,0], "max": [0.4,0.5,0.4], "resolution": 32},
            "liquids": [{"shape": "box", "min": [0,0,0], "max": [0.4,)" + std::to_string(depth) + R"(,0.4], "velocity": [0.4, 0, 0.2]}],
            "output": {"fps": 30}})", "slosh.json", {});
        Simulation sim(s);
        const GridSpec& g = sim.grid();
        // The mean height of the tracked surface's first crossing, over every column.
        auto level = [&] {
            double sum = 0;
            int n = 0;
            const Array3<float>& phi = sim.surface_phi();
            for (int k = 0; k < g.n.z; ++k)
                for (int i = 0; i < g.n.x; ++i)
                    for (int j = 0; j + 1 < g.n.y; ++j)
                        if (phi(i, j, k) < 0 && phi(i, j + 1, k) >= 0) {
                            sum += g.cell_center(i, j, k).y + g.dx * phi(i, j, k) / (phi(i, j, k) - phi(i, j + 1, k));
                            ++n;
                            break;
                        }
            return sum / n;
        };
        const double l0 = level();
        EXPECT_NEAR(l0, depth, 1e-6);
        double worst = 0;
        for (int f = 1; f <= 90; ++f) {
            sim.advance_frame();
            if (f % 15 == 0) worst = std::max(worst, std::abs(level() - l0));
        }
        EXPECT_LT(worst, 0.08 * g.dx) << "depth " << depth;
        std::printf("sloshing tank, depth %.4f m: worst |level − start| %.3f dx\n", depth, worst / g.dx);
    }
}
