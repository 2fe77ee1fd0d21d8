// The memory estimate (`flipsim run --dry-run`) against the peak RSS of a real run: it must not
// promise less than the run takes, nor exaggerate grossly.
#include <gtest/gtest.h>

#include <sys/resource.h>

#include "flipsim/core/sanitizers.h"
#include "flipsim/sim/memory_estimate.h"
#include "flipsim/sim/simulation.h"
#include "io/scene_json.h"

using namespace flipsim;

TEST(Memory, EstimateBoundsThePeakOfARealRun) {
#if FLIPSIM_ASAN || FLIPSIM_TSAN
    GTEST_SKIP() << "a sanitizer's shadow memory is not the run's";
#endif
    Scene s = io::parse_scene(R"({"domain": {"resolution": 48},
      "liquids": [{"shape": "box", "min": [0, 0, 0], "max": [0.4, 0.8, 1]}],
      "obstacles": [{"shape": "sphere", "center": [0.7, 0.2, 0.5], "radius": 0.15}],
      "output": {"particles": false, "surface": {"enabled": false}, "vdb": false}})", "memory.json");
    const MemoryEstimate e = estimate_memory(s);
    Simulation sim(s);
    EXPECT_EQ(e.particles, sim.particles().size());  // counted exactly, not stored
    for (int f = 0; f < 3; ++f) sim.advance_frame();
    rusage r{};
    getrusage(RUSAGE_SELF, &r);
    const double measured = double(r.ru_maxrss) * 1024.0;
    std::printf("48^3 dam break with a sphere: estimated %.1f MiB, measured peak RSS %.1f MiB\n",
                e.peak_bytes / 1048576.0, measured / 1048576.0);
    // This process runs the simulation alone: without the copies of each frame's state that
    // `flipsim run` keeps (Cli.MemoryEstimateBoundsTheRunCommandsPeak checks those) and without
    // the program's libraries that it links (OpenVDB, Embree).
    const double simulation_alone = e.peak_bytes - 1.15 * e.snapshot_bytes - e.fixed_bytes;
    EXPECT_GE(simulation_alone + 8.0 * 1048576.0, 0.95 * measured);
    EXPECT_LE(simulation_alone + 8.0 * 1048576.0, 1.6 * measured);
}
