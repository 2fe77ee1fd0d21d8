// A state taken at a frame's end and restored into a new Simulation of the same scene goes on
// bit for bit as the uninterrupted run: the particles, the frame statistics, for FLIP, APIC and PIC,
// with static and moving obstacles, at 1 and 2 threads, from several frames.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>

#include "flipsim/core/error.h"
#include "flipsim/core/parallel.h"
#include "flipsim/sim/simulation.h"
#include "io/checkpoint.h"
#include "io/scene_json.h"
#include "../test_util.h"

using namespace flipsim;

namespace {

bool same_bits(const Particles& a, const Particles& b) {
    if (a.size() != b.size() || a.affine_enabled() != b.affine_enabled()) return false;
    for (int c = 0; c < a.channel_count(); ++c)
        if (std::memcmp(a.channel(c).data(), b.channel(c).data(), a.size() * sizeof(float)) != 0) return false;
    return true;
}

Scene small(const std::string& extra) {
    return io::parse_scene(R"({"name": "ck", "domain": {"resolution": 16},
      "liquids": [{"shape": "box", "min": [0, 0, 0], "max": [0.45, 0.7, 1]}],
      "output": {"fps": 30})" + extra + "}", "ck.json", {});
}

}  // namespace

TEST(Checkpoint, RestoredStateContinuesBitForBit) {
    const std::vector<std::pair<std::string, std::string>> cases = {
        {"flip", ""},
        {"apic", R"(, "solver": {"transfer": "apic"})"},
        {"pic with a static sphere", R"(, "solver": {"transfer": "pic"},
          "obstacles": [{"shape": "sphere", "center": [0.7, 0.2, 0.5], "radius": 0.15}])"},
        {"moving paddle", R"(, "obstacles": [{"shape": "box", "min": [0.55, 0, 0.3], "max": [0.62, 0.5, 0.7],
          "motion": {"type": "constant", "velocity": [-0.4, 0, 0]}}])"},
        {"surface tension", R"(, "solver": {"surface_tension": 0.5})"},
        {"two viscosities meeting", R"(, "solver": {"transfer": "apic"},
          "sources": [{"shape": "sphere", "center": [0.75, 0.6, 0.5], "radius": 0.1, "velocity": [0, -1, 0], "viscosity": 5, "end": 0.1}])"},
    };
    for (const auto& [name, extra] : cases) {
        const Scene scene = small(extra);
        for (int threads : {1, 2}) {
            ThreadLimit limit(threads);
            Simulation whole(scene);
            std::vector<Particles> frames;
            std::vector<FrameStats> rows;
            for (int k = 1; k <= 7; ++k) {
                rows.push_back(whole.advance_frame());
                frames.push_back(whole.particles());
            }
            for (int stop : {1, 3, 5}) {
                Simulation first(scene);
                for (int k = 1; k <= stop; ++k) first.advance_frame();
                SimulationState st = first.state();
                // As a resume builds it (no particles seeded), and once as a seeded one.
                Simulation resumed(scene, stop == 3 ? SimulationStart::Seeded : SimulationStart::ForRestore);
                if (stop != 3) {
                    EXPECT_EQ(std::as_const(resumed).particles().size(), 0u);
                    EXPECT_THROW(resumed.advance_frame(), std::logic_error);
                }
                resumed.restore(std::move(st));
                EXPECT_EQ(resumed.frame(), stop);
                for (int k = stop + 1; k <= 7; ++k) {
                    const FrameStats f = resumed.advance_frame();
                    const FrameStats& g = rows[size_t(k - 1)];
                    ASSERT_TRUE(same_bits(resumed.particles(), frames[size_t(k - 1)]))
                        << name << ", " << threads << " threads, stopped at " << stop << ", frame " << k;
                    EXPECT_EQ(f.substeps, g.substeps);
                    EXPECT_EQ(f.pressure_iterations, g.pressure_iterations);
                    EXPECT_EQ(f.liquid_volume, g.liquid_volume);
                    EXPECT_EQ(f.kinetic_energy, g.kinetic_energy);
                }
            }
        }
    }
}

TEST(Checkpoint, AStateThatDoesNotFitTheSceneIsRefused) {
    const Scene scene = small("");
    Simulation sim(scene);
    sim.advance_frame();
    auto refused = [&](auto&& spoil) {
        SimulationState st = sim.state();
        spoil(st);
        Simulation other(scene);
        try {
            other.restore(std::move(st));
        } catch (const InputError& e) {
            return std::string(e.what());
        }
        return std::string("restored");
    };
    EXPECT_EQ(refused([](SimulationState&) {}), "restored");
    EXPECT_NE(refused([](SimulationState& st) { st.particles.x[0] = -1.0f; }).find("particle 0 is outside the domain"),
              std::string::npos);
    EXPECT_NE(refused([](SimulationState& st) { st.particles.vy[5] = std::numeric_limits<float>::infinity(); })
                  .find("particle 5 is outside the domain or not finite"),
              std::string::npos);
    EXPECT_NE(refused([](SimulationState& st) { st.particles.vz.pop_back(); }).find("differ in length"), std::string::npos);
    EXPECT_NE(refused([&](SimulationState& st) {
                  st.pressure_history_n = sim.grid().n;
                  st.pressure_last.assign(100, 0.0f);
              }).find("pressure history is of another grid"),
              std::string::npos);
    EXPECT_NE(refused([](SimulationState& st) { st.time = std::nan(""); }).find("frame or time"), std::string::npos);
}

TEST(Checkpoint, AStreamedFileHasTheEncodedBytesAndReadsBack) {
    Simulation sim(small(R"(, "solver": {"transfer": "apic"})"));
    sim.advance_frame();
    io::Checkpoint c{sim.state(), "key", std::string(3 << 20, 'x'), "", io::kCheckpointVersion};  // past the 1 MiB buffer
    const std::string dir = test::temp_dir("checkpoint_stream");
    io::write_checkpoint_file(dir + "/c.ckpt", c);
    const std::string bytes = test::read_text(dir + "/c.ckpt");
    EXPECT_TRUE(bytes == io::encode_checkpoint(c));
    const io::Checkpoint back = io::read_checkpoint(dir + "/c.ckpt");
    EXPECT_TRUE(same_bits(back.state.particles, c.state.particles));
    EXPECT_EQ(back.stats_csv, c.stats_csv);
}

// `flipsim run` copies each frame's state into the last frame's buffers (runner/run.cpp
// refresh): the copy must be the fresh state's bytes, band and attributes included, and keep
// the memory it had where it is large enough.
TEST(Checkpoint, AStateCopiedIntoTheLastFramesBuffersIsTheFreshState) {
    for (const std::string extra : {std::string(R"(, "solver": {"transfer": "apic"})"),
                                    std::string(R"(, "solver": {"narrow_band": {"enabled": true}})")}) {
        Scene scene = small(extra);
        scene.output.particle_attributes = kAttrAge | kAttrId | kAttrColor;
        Simulation sim(scene);
        sim.advance_frame();
        SimulationState kept = sim.state();
        kept.particles.x.reserve(2 * kept.particles.size());  // room for the next frame's count
        const float* x = kept.particles.x.data();
        const float* phi = kept.surface.data();
        for (int k = 0; k < 3; ++k) sim.advance_frame();
        sim.copy_state(kept);
        const SimulationState fresh = sim.state();
        ASSERT_EQ(fresh.frame, 4);
        const auto bytes = [](const SimulationState& s) { return io::encode_checkpoint({s, "key", "", "", io::kCheckpointVersion}); };
        EXPECT_TRUE(bytes(kept) == bytes(fresh)) << extra;
        EXPECT_EQ(kept.particles.x.data(), x) << extra;
        EXPECT_EQ(kept.surface.data(), phi) << extra;
    }
}

// Version 6 carries the tracked surface's volume target and whether it is still the sources'
// own; a version 5 file has neither, and its resume measures the target afresh.
TEST(Checkpoint, TheTrackedSurfacesTargetAndSeedingFlagRoundTrip) {
    const Scene scene = small("");
    Simulation fresh(scene);  // not yet constrained: the sources' own surface
    const SimulationState s0 = fresh.state();
    EXPECT_TRUE(s0.surface_seeded);
    const io::Checkpoint c0 = io::decode_checkpoint(io::encode_checkpoint({s0, "key", "", "", io::kCheckpointVersion}), "c0");
    EXPECT_TRUE(c0.state.surface_seeded);
    Simulation sim(scene);
    sim.advance_frame();
    const SimulationState s = sim.state();
    ASSERT_GT(s.tracked_target, 0.0);
    EXPECT_FALSE(s.surface_seeded);
    const io::Checkpoint now = io::decode_checkpoint(io::encode_checkpoint({s, "key", "", "", io::kCheckpointVersion}), "now");
    EXPECT_EQ(now.state.tracked_target, s.tracked_target);
    const io::Checkpoint old = io::decode_checkpoint(io::encode_checkpoint({s, "key", "", "", 5}), "old");
    EXPECT_EQ(old.state.tracked_target, -1.0);
    EXPECT_FALSE(old.state.surface_seeded);
    // A state taken before the first constraint resumes as the run it came from.
    Simulation whole(scene), resumed(scene);
    resumed.restore(c0.state);
    for (int k = 0; k < 3; ++k) {
        whole.advance_frame();
        resumed.advance_frame();
    }
    EXPECT_TRUE(same_bits(whole.particles(), resumed.particles()));
    EXPECT_EQ(whole.tracked_target(), resumed.tracked_target());
}
