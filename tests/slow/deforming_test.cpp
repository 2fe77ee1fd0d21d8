// Deforming obstacles (geometry/mesh_sequence.h): a submerged ball mesh that grows frame by
// frame raises the tank's level by the volume it gains over the tank's area; a missing frame, a
// changed topology or a motion on it is an error naming the file or key.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <tuple>

#include "flipsim/core/error.h"
#include "flipsim/sim/simulation.h"
#include "io/scene_json.h"
#include "../test_util.h"

using namespace flipsim;

namespace {
constexpr double kPi = 3.14159265358979323846;

std::string tank(double depth, int frames, bool correction = false) {
    return R"({"domain": {"min": [0,0,0], "max": [0.4,0.5,0.4], "resolution": 32},
        "liquids": [{"shape": "box", "min": [0,0,0], "max": [0.4,)" + std::to_string(depth) + R"(,0.4]}],
        "obstacles": [{"shape": "mesh", "path": "meshes/ball_{frame:04d}.obj"}],
        "solver": {"volume_correction": )" + std::string(correction ? "true" : "false") + R"(},
        "output": {"fps": 30, "frames": )" + std::to_string(frames) + "}}";
}

// The tracked surface's level away from the ball.
double level(const Simulation& sim) { return test::mean_surface_height(sim.surface_phi(), sim.grid(), 0.2, 0.2, 0.12); }
}  // namespace

TEST(Deforming, AGrowingBallRaisesTheLevelByTheVolumeItGains) {
    // Grows from r0 to r1 over 1 s, then holds; two depths, two sizes, with the volume
    // correction (the default) and without. With it, the level came out 4.5 % low until the
    // tracked surface held its own volume (surface.h hold_tracked_volume): the advection's
    // smoothing took what the correction, which holds the particles' volume, never saw.
    for (const auto& [depth, r1, correction] : {std::tuple{0.3, 0.08, true}, std::tuple{0.27, 0.07, true}, std::tuple{0.3, 0.08, false},
                                                std::tuple{0.27, 0.07, false}}) {
        const std::string d = test::temp_dir("deforming_" + std::to_string(int(r1 * 100)));
        double v0 = 0, v1 = 0;
        for (int k = 0; k <= 45; ++k) {
            char name[64];
            std::snprintf(name, sizeof name, "/meshes/ball_%04d.obj", k);
            const double v = test::write_ball_obj(d + name, 0.05 + (r1 - 0.05) * std::min(k, 30) / 30.0, {0.2, 0.15, 0.2});
            if (k == 0) v0 = v;
            v1 = v;
        }
        test::write_text(d + "/s.json", tank(depth, 45, correction));
        Simulation sim(io::load_scene_file(d + "/s.json"));
        const double l0 = level(sim);
        for (int f = 0; f < 45; ++f) sim.advance_frame();
        const double rise = level(sim) - l0, expected = (v1 - v0) / (0.4 * 0.4);
        std::printf("depth %.2f m, r1 %.2f m, volume correction %d: rise %.3f mm against %.3f (%+.2f %%)\n", depth, r1, int(correction), rise * 1e3,
                    expected * 1e3, 100 * (rise / expected - 1));
        EXPECT_NEAR(rise, expected, 0.03 * expected) << "depth " << depth << ", r1 " << r1 << ", correction " << correction;
        EXPECT_LT(sim.measure().max_speed, 0.05);  // settled once it stops growing
    }
}

TEST(Deforming, AMissingFrameOrAnotherTopologyIsAnErrorNamingTheFile) {
    const std::string d = test::temp_dir("deforming_bad");
    for (int k = 0; k <= 3; ++k) {
        char name[64];
        std::snprintf(name, sizeof name, "/meshes/ball_%04d.obj", k);
        test::write_ball_obj(d + name, 0.05, {0.2, 0.15, 0.2});
    }
    auto error_of = [&](const std::string& text) {
        test::write_text(d + "/s.json", text);
        try {
            io::load_scene_file(d + "/s.json");
        } catch (const InputError& e) {
            return std::string(e.what());
        }
        return std::string("(no error)");
    };
    EXPECT_NE(error_of(tank(0.3, 5)).find(d + "/meshes/ball_0004.obj: missing: frame 4"), std::string::npos) << error_of(tank(0.3, 5));
    test::write_ball_obj(d + "/meshes/ball_0002.obj", 0.05, {0.2, 0.15, 0.2}, 12, 32);
    EXPECT_NE(error_of(tank(0.3, 3)).find(d + "/meshes/ball_0002.obj: has "), std::string::npos) << error_of(tank(0.3, 3));
    test::write_ball_obj(d + "/meshes/ball_0002.obj", 0.05, {0.2, 0.15, 0.2});
    std::string moving = tank(0.3, 3);
    moving.replace(moving.find(R"(.obj"})"), 6, R"(.obj", "motion": {"type": "constant", "velocity": [0.1, 0, 0]}})");
    EXPECT_NE(error_of(moving).find("/obstacles/0/motion"), std::string::npos) << error_of(moving);
    std::string bad = tank(0.3, 3);
    bad.replace(bad.find("{frame:04d}"), 11, "{frame:4}");
    EXPECT_NE(error_of(bad).find("/obstacles/0/path"), std::string::npos) << error_of(bad);
    EXPECT_EQ(error_of(tank(0.3, 3)), "(no error)");
}
