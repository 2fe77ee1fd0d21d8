// Viscosity and surface tension in whole runs: still water stays still, liquids of different viscosities meet and
// each keeps its own, and the runs are bitwise the same at any thread count.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

#include "flipsim/core/parallel.h"
#include "flipsim/sim/simulation.h"
#include "flipsim/stages/surface_tension.h"
#include "io/scene_json.h"

using namespace flipsim;

namespace {
Scene parse(const std::string& text) { return io::parse_scene(text, "viscosity.json", {}); }
}  // namespace

TEST(ViscousRun, StillWaterStaysStillAtMidCellHeights) {
    // Heights inside a cell (not on a face), two viscosities, two seeds.
    for (const double h : {0.37, 0.515})
        for (const double mu : {1.0, 50.0})
            for (const int seed : {1, 2}) {
                char text[512];
                std::snprintf(text, sizeof text, R"({"name": "still", "domain": {"resolution": 20},
                  "solver": {"seed": %d},
                  "liquids": [{"shape": "box", "min": [0, 0, 0], "max": [1, %g, 1], "viscosity": %g}],
                  "output": {"fps": 30}})", seed, h, mu);
                Simulation sim(parse(text));
                ASSERT_TRUE(sim.viscous());
                FrameStats f;
                for (int k = 0; k < 30; ++k) f = sim.advance_frame();
                EXPECT_LE(f.max_speed, 1e-5) << "h " << h << ", mu " << mu << ", seed " << seed;
                EXPECT_GT(f.viscosity_iterations, 0);
            }
}

TEST(ViscousRun, LiquidsOfDifferentViscositiesEachKeepTheirOwn) {
    // A paste on the left (ν = 2 m²/s: at this metre scale honey flows almost as water), water
    // on the right, released together: each cell takes its particles' viscosity, and the water
    // runs off far faster than the paste.
    const Scene s = parse(R"({"name": "two", "domain": {"resolution": 24}, "solver": {"transfer": "apic"},
      "liquids": [{"shape": "box", "min": [0, 0, 0.3], "max": [0.3, 0.5, 0.7], "viscosity": 2000},
                  {"shape": "box", "min": [0.7, 0, 0.3], "max": [1, 0.5, 0.7]}],
      "output": {"fps": 30}})");
    Simulation sim(s);
    EXPECT_TRUE(sim.particles().has(kAttrSource));  // the particles carry which liquid they are
    for (int k = 0; k < 6; ++k) sim.advance_frame();
    const Array3<float>& mu = sim.cell_viscosity();
    EXPECT_FLOAT_EQ(mu(2, 2, 12), 2000.0f);
    EXPECT_FLOAT_EQ(mu(21, 2, 12), 0.0f);
    const Particles& p = sim.particles();
    double honey = 0, water = 0;
    size_t nh = 0, nw = 0;
    for (size_t i = 0; i < p.size(); ++i) {
        const double v = length(p.velocity(i));
        if (p.source[i] == 0) honey += v, ++nh;
        else water += v, ++nw;
    }
    honey /= double(nh);
    water /= double(nw);
    EXPECT_GT(water, 5 * honey) << "mean speeds: water " << water << " m/s, paste " << honey << " m/s";
}

TEST(ViscousRun, BitwiseTheSameAtAnyThreadCount) {
    const Scene s = parse(R"({"name": "drop", "domain": {"resolution": 20}, "solver": {"transfer": "apic"},
      "liquids": [{"shape": "box", "min": [0, 0, 0], "max": [1, 0.2, 1]},
                  {"shape": "sphere", "center": [0.45, 0.6, 0.5], "radius": 0.18, "viscosity": 8}],
      "output": {"fps": 30}})");
    std::vector<Particles> ref;
    for (const int threads : {1, 2, 3}) {
        ThreadLimit limit(threads);
        Simulation sim(s);
        for (int k = 0; k < 8; ++k) {
            const FrameStats f = sim.advance_frame();
            EXPECT_GT(f.viscosity_iterations, 0);
            if (threads == 1) {
                ref.push_back(sim.particles());
                continue;
            }
            const Particles& a = sim.particles();
            const Particles& b = ref[size_t(k)];
            ASSERT_EQ(a.size(), b.size());
            for (int c = 0; c < a.channel_count(); ++c)
                ASSERT_EQ(std::memcmp(a.channel(c).data(), b.channel(c).data(), a.size() * sizeof(float)), 0)
                    << threads << " threads, frame " << k + 1;
        }
    }
}

TEST(SurfaceTensionRun, AFlatPoolStaysFlatAndStill) {
    // Heights inside a cell; with and without viscosity.
    for (const double h : {0.37, 0.515})
        for (const double mu : {0.0, 1.0}) {
            char text[512];
            std::snprintf(text, sizeof text, R"({"name": "still", "domain": {"resolution": 20},
              "solver": {"surface_tension": 0.0728},
              "liquids": [{"shape": "box", "min": [0, 0, 0], "max": [1, %g, 1], "viscosity": %g}],
              "output": {"fps": 30}})", h, mu);
            Simulation sim(parse(text));
            FrameStats f;
            for (int k = 0; k < 30; ++k) f = sim.advance_frame();
            EXPECT_LE(f.max_speed, 1e-5) << "h " << h << ", mu " << mu;
            // Flat: every particle's height within the band it started in.
            const Particles& p = sim.particles();
            float top = 0;
            for (size_t i = 0; i < p.size(); ++i) top = std::max(top, p.y[i]);
            EXPECT_LE(top, h + 1e-4) << "h " << h;
        }
}

TEST(SurfaceTensionRun, TheSubstepKeepsToTheCapillaryLimitAndRunsAreTheSameAtAnyThreadCount) {
    const Scene s = parse(R"({"name": "drop", "domain": {"min": [0, 0, 0], "max": [0.04, 0.04, 0.04], "resolution": 24},
      "gravity": [0, 0, 0], "solver": {"surface_tension": 0.0728},
      "liquids": [{"shape": "ellipsoid", "center": [0.02, 0.021, 0.0195], "radii": [0.009, 0.012, 0.0095]}],
      "output": {"fps": 100}})");
    std::vector<Particles> ref;
    for (const int threads : {1, 2, 3}) {
        ThreadLimit limit(threads);
        Simulation sim(s);
        for (int k = 0; k < 3; ++k) {
            const FrameStats f = sim.advance_frame();
            // √(ρ dx³ / (4πσ)) at dx = 1/600 m is 2.25 ms; half of it, so 9 substeps a 10 ms frame.
            EXPECT_GE(f.substeps, int(std::ceil(0.01 / (kCapillarySafety * capillary_dt(1000, 0.04 / 24, 0.0728)) - 1e-9)));
            EXPECT_GE(f.substeps, 9);
            if (threads == 1) {
                ref.push_back(sim.particles());
                continue;
            }
            const Particles& a = sim.particles();
            const Particles& b = ref[size_t(k)];
            ASSERT_EQ(a.size(), b.size());
            for (int c = 0; c < a.channel_count(); ++c)
                ASSERT_EQ(std::memcmp(a.channel(c).data(), b.channel(c).data(), a.size() * sizeof(float)), 0)
                    << threads << " threads, frame " << k + 1;
        }
    }
}
