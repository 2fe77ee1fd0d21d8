// A stop requested from another thread ends a 128³ frame within one substep of the request
// (a frame there takes many seconds; a stop seen only between frames kept Ctrl-C waiting).
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <thread>

#include "flipsim/sim/simulation.h"
#include "io/scene_json.h"

using namespace flipsim;

TEST(Stop, ARequestEndsA128CubedFrameWithinOneSubstep) {
    Simulation sim(io::parse_scene(R"({"domain": {"min": [0,0,0], "max": [1,1,1], "resolution": 128},
        "liquids": [{"shape": "box", "min": [0,0,0], "max": [0.2,0.4,1]}],
        "solver": {"fixed_dt": 0.001, "max_substeps": 100}, "output": {"fps": 10, "frames": 1}})", "stop128.json"));
    std::chrono::steady_clock::time_point asked;
    const auto start = std::chrono::steady_clock::now();
    std::thread stopper([&] {
        std::this_thread::sleep_for(std::chrono::seconds(3));
        asked = std::chrono::steady_clock::now();
        sim.request_stop();
    });
    EXPECT_THROW(sim.advance_frame(), StopRequested);
    const auto caught = std::chrono::steady_clock::now();
    stopper.join();
    const double substeps = sim.time() / 0.001;
    ASSERT_GE(substeps, 1.0) << "the request came before the first substep ended; make the wait longer";
    EXPECT_LT(sim.time(), 0.1 - 1e-9);
    // One substep's time at most (the mean over those done, with room for the slowest).
    const double per_substep = std::chrono::duration<double>(asked - start).count() / substeps;
    EXPECT_LT(std::chrono::duration<double>(caught - asked).count(), 2.0 * per_substep);
}
