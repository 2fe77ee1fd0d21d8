// Long runs with liquid that comes and goes (ctest label "slow"; .ci/run runs them, in release
// only): the flux of a source into an empty tank, the bookkeeping of the shipped scenes, a
// river that settles, and force fields that leave resting liquid at rest.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "flipsim/sim/simulation.h"
#include "io/scene_json.h"

using namespace flipsim;

namespace {
constexpr double kPi = 3.14159265358979323846;
std::string scene_path(const std::string& name) { return std::string(FLIPSIM_SOURCE_DIR) + "/scenes/" + name; }
}  // namespace

// A cylinder pointing down, radius r, its liquid leaving at speed v, into an empty tank: the
// liquid outside the nozzle at time t is π r² v t (the nozzle's own content, π r² h, is liquid
// too and is taken off). Two resolutions and two seeds, so no lucky layout carries it.
TEST(SlowSources, FluxOfACylinderIntoAnEmptyTankIsPiR2VT) {
    const double r = 0.08, v = 2.0, h = 0.1;
    for (const auto& [cells, seed] : {std::pair{16, 1}, std::pair{24, 2}}) {
        char json[900];
        std::snprintf(json, sizeof json, R"({"name": "flux", "domain": {"min": [0, 0, 0], "max": [0.5, 1, 0.5], "resolution": [%d, %d, %d]},
          "solver": {"seed": %d},
          "sources": [{"shape": "cylinder", "center": [0.25, 0.85, 0.25], "radius": %g, "height": %g, "axis": "y", "velocity": [0, %g, 0]}],
          "output": {"fps": 30}})", cells, 2 * cells, cells, seed, r, h, -v);
        Simulation sim(io::parse_scene(json, "flux.json", {}));
        sim.measure();
        for (int second = 1; second <= 3; ++second) {
            FrameStats f;
            while (sim.time() < second - 1e-9) f = sim.advance_frame();
            const double expected = kPi * r * r * v * f.time;
            const double out = f.liquid_volume - kPi * r * r * h;
            std::printf("flux: %d cells across, seed %d, t = %.0f s: %.5f m³ out of the nozzle, π r² v t = %.5f (%+.2f %%)\n", cells,
                        seed, f.time, out, expected, 100 * (out / expected - 1));
            EXPECT_NEAR(out / expected, 1.0, 0.03) << cells << " cells, t = " << f.time;
        }
    }
}

// V(t) = V₀ + Σ emitted − Σ drained + Σ inflow − Σ outflow, every frame, from stats.csv's own
// columns: the volume correction holds that target, so a leak in the bookkeeping would show.
// The scenes at their own resolutions and two seeds. (V is the level set's estimate, which is
// a few per cent off on liquid only a few cells thin: a stream falling into an empty tank
// read +2 %, and the sheet it spread into -4.6 %; the faucet pours into 10 cm of water.)
TEST(SlowSources, ShippedScenesKeepTheirBooks) {
    struct Case {
        const char* scene;
        int frames;
    };
    for (const Case& c : {Case{"faucet.json", 150}, Case{"river.json", 90}, Case{"fountain.json", 120}})
        for (const int seed : {1, 2}) {
            SCOPED_TRACE(std::string(c.scene) + " seed " + std::to_string(seed));
            Scene s = io::load_scene_file(scene_path(c.scene));
            s.solver.seed = uint64_t(seed);
            Simulation sim(s);
            const FrameStats f0 = sim.measure();
            double books = f0.liquid_volume, worst = 0, moved = 0;
            for (int k = 1; k <= c.frames; ++k) {
                const FrameStats f = sim.advance_frame();
                const double pv = f.particle_volume;
                books += (double(f.emitted) - double(f.drained) + double(f.inflow) - double(f.removed)) * pv;
                moved += (std::abs(double(f.emitted)) + double(f.drained) + std::abs(double(f.inflow)) + double(f.removed)) * pv;
                worst = std::max(worst, std::abs(f.liquid_volume / books - 1));
            }
            std::printf("%s, seed %d: worst |V / (V0 + emitted - drained + inflow - outflow) - 1| = %.3f %% over %d frames "
                        "(%.3g m³ in and out)\n",
                        c.scene, seed, 100 * worst, c.frames, moved);
            EXPECT_GT(moved, 0.02) << "liquid must come and go";
            EXPECT_LE(worst, 0.01);
        }
}

// The river (inflow side, pier, open side) settles and then holds its volume: within ±2 % of
// its mean over the last 2 s of 6 s.
TEST(SlowSources, RiverHoldsItsVolumeOnceSettled) {
    Simulation sim(io::load_scene_file(scene_path("river.json")));
    std::vector<double> late;
    while (sim.time() < 6.0 - 1e-9) {
        const FrameStats f = sim.advance_frame();
        if (f.time >= 4.0 - 1e-9) late.push_back(f.liquid_volume);
    }
    double mean = 0;
    for (double v : late) mean += v / double(late.size());
    double lo = 1e9, hi = -1e9;
    for (double v : late) lo = std::min(lo, v / mean - 1), hi = std::max(hi, v / mean - 1);
    std::printf("river, last 2 s of 6: volume within %+.2f %% .. %+.2f %% of its mean %.4f m³\n", 100 * lo, 100 * hi, mean);
    EXPECT_GE(lo, -0.02);
    EXPECT_LE(hi, 0.02);
}

// A still tank under a drag field toward zero wind stays still (drag only ever slows).
TEST(SlowSources, StillTankUnderDragStaysStill) {
    Scene s = io::load_scene_file(scene_path("still_tank.json"));
    s.resolution = {24, 24, 24};
    ForceField drag;
    drag.kind = ForceKind::Drag;
    drag.rate = 3;
    s.forces.push_back(drag);
    Simulation sim(s);
    double worst = 0;
    for (int k = 0; k < 30; ++k) worst = std::max(worst, sim.advance_frame().max_speed);
    std::printf("still tank under drag, 1 s: max speed %.3g m/s\n", worst);
    EXPECT_LE(worst, 1e-5);
}

// Without gravity, a point field of strength g toward the centre of a ball of liquid holds it
// as a resting drop on the centre: it neither drifts nor flows.
TEST(SlowSources, PointFieldInsteadOfGravityHoldsAPoolOnItsCentre) {
    Scene s = io::parse_scene(R"({"name": "planet", "gravity": [0, 0, 0], "domain": {"resolution": 32},
      "liquids": [{"shape": "sphere", "center": [0.5, 0.5, 0.5], "radius": 0.25}],
      "forces": [{"type": "point", "center": [0.5, 0.5, 0.5], "strength": 9.81}],
      "output": {"fps": 30}})", "planet.json", {});
    Simulation sim(s);
    const double v0 = sim.measure().liquid_volume;
    FrameStats f;
    double worst = 0;
    for (int k = 0; k < 30; ++k) {
        f = sim.advance_frame();
        worst = std::max(worst, f.max_speed);
    }
    Vec3d c{};
    const Particles& p = sim.particles();
    for (size_t i = 0; i < p.size(); ++i) c += p.position(i) * (1.0 / double(p.size()));
    std::printf("point field, 1 s: max speed %.3g m/s, centre of the liquid (%.4f, %.4f, %.4f), volume %+.2f %%\n", worst, c.x, c.y,
                c.z, 100 * (f.liquid_volume / v0 - 1));
    EXPECT_LE(length(c - Vec3d(0.5, 0.5, 0.5)), 0.25 * sim.grid().dx);
    EXPECT_LE(worst, 0.05);  // a sphere's level set is not flat: its curvature noise, not a flow
    EXPECT_NEAR(f.liquid_volume / v0, 1.0, 0.01);
}
