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
