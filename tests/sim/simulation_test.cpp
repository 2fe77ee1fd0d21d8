// Whole-simulation behaviour: still water stays still, the dam break keeps its volume, runs are
// bitwise reproducible, and hostile inputs neither crash nor lose particles.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>
#include <thread>
#include <utility>

#include "flipsim/core/error.h"
#include "flipsim/core/parallel.h"
#include "flipsim/sim/diagnostics.h"
#include "flipsim/sim/simulation.h"
#include "io/scene_json.h"

using namespace flipsim;

namespace {
bool all_inside(const Particles& p, const GridSpec& g) {
    const Vec3d lo = g.origin, hi = g.max_corner();
    for (size_t i = 0; i < p.size(); ++i)
        if (!(p.x[i] > lo.x && p.x[i] < hi.x && p.y[i] > lo.y && p.y[i] < hi.y && p.z[i] > lo.z && p.z[i] < hi.z))
            return false;
    return true;
}
Scene scene_file(const std::string& name) {
    return io::load_scene_file(std::string(FLIPSIM_SOURCE_DIR) + "/scenes/" + name);
}
}  // namespace

TEST(Simulation, StillTankStaysStill) {
    Scene s = scene_file("still_tank.json");
    ASSERT_EQ(s.solver.jitter, 1.0);  // jittered particles, as every scene seeds them
    Simulation sim(s);
    const size_t n = sim.particles().size();
    FrameStats f;
    while (sim.time() < 1.0 - 1e-9) f = sim.advance_frame();
    EXPECT_LT(f.max_speed, 1e-3);
    EXPECT_EQ(sim.particles().size(), n);
    EXPECT_TRUE(all_inside(sim.particles(), sim.grid()));
    EXPECT_LT(f.max_divergence, 1e-3);
}

TEST(Simulation, DamBreakKeepsItsVolumeFor1s) {
    Scene s = scene_file("dam_break.json");
    s.resolution = {32, 32, 32};
    Simulation sim(s);
    const FrameStats f0 = sim.measure();
    size_t n = f0.particles;
    double worst = 0, max_div = 0;
    while (sim.time() < 1.0 - 1e-9) {
        const FrameStats f = sim.advance_frame();
        worst = std::max(worst, std::abs(f.liquid_volume / f0.liquid_volume - 1));
        max_div = std::max(max_div, f.max_divergence);
        // No particle is lost: the count changes only by what density control says it did.
        n = n + f.reseeded - f.thinned;
        ASSERT_EQ(f.particles, n);
        ASSERT_TRUE(all_inside(sim.particles(), sim.grid())) << "frame " << f.frame;
        ASSERT_TRUE(f.pressure_converged);
    }
    EXPECT_EQ(count_non_finite(sim.particles()), 0u);
    EXPECT_LT(worst, 0.03);
    std::printf("dam break 32^3, 1 s: worst volume drift %.2f%%, max divergence %.2e 1/s\n", 100 * worst, max_div);
    EXPECT_LT(max_div, 1e-2);
    EXPECT_NEAR(sim.time(), 1.0, 1e-12);
}

TEST(Simulation, SameSceneGivesTheSameBitsForAnyThreadCount) {
    Scene s = io::default_scene();
    s.resolution = {16, 16, 16};
    std::vector<Particles> results;
    for (int threads : {1, 2, 4, 2}) {
        ThreadLimit limit(threads);
        Simulation sim(s);
        for (int k = 0; k < 5; ++k) sim.advance_frame();
        results.push_back(sim.particles());
    }
    for (size_t r = 1; r < results.size(); ++r)
        for (int c = 0; c < Particles::kChannels; ++c)
            EXPECT_EQ(results[r].channel(c), results[0].channel(c)) << "run " << r << " channel " << c;
}

TEST(Simulation, FramesLandExactlyAndRespectMaxSubsteps) {
    Scene s = io::default_scene();
    s.resolution = {16, 16, 16};
    s.solver.max_substeps = 2;
    s.output.fps = 24;
    Simulation sim(s);
    for (int k = 1; k <= 6; ++k) {
        const FrameStats f = sim.advance_frame();
        EXPECT_LE(f.substeps, 2);
        EXPECT_EQ(sim.time(), double(k) / 24.0);
    }
    s.solver.fixed_dt = 0.01;
    s.solver.max_substeps = 64;
    Simulation fixed(s);
    EXPECT_EQ(fixed.advance_frame().substeps, 5);  // 1/24 s = 4 x 0.01 + a shorter last one
}

TEST(Simulation, NoLiquidAtAllIsFine) {
    Scene s;
    s.resolution = {8, 8, 8};
    Simulation sim(s);
    const FrameStats f = sim.advance_frame();
    EXPECT_EQ(f.particles, 0u);
    EXPECT_EQ(f.liquid_volume, 0.0);
}

TEST(Simulation, FastJetAndHugeStepNeitherCrashNorLoseParticles) {
    for (const TransferKind t : {TransferKind::Flip, TransferKind::Apic}) {  // APIC: its gradients clamped too
        Scene s;
        s.resolution = {16, 16, 16};
        s.liquids.push_back({Shape::sphere({0.3, 0.5, 0.5}, 0.15), {80.0, 30.0, -20.0}, {0, 0, 400.0}});
        s.solver.transfer = t;
        s.solver.max_substeps = 1;  // far too few for the jet: its particles are clamped
        s.solver.runaway = RunawayPolicy::Clamp;
        Simulation sim(s);
        const size_t n = sim.particles().size();
        for (int k = 0; k < 4; ++k) {
            const FrameStats f = sim.advance_frame();
            EXPECT_EQ(f.particles, n) << to_string(t);
            EXPECT_TRUE(std::isfinite(f.kinetic_energy));
            if (k == 0) {
                EXPECT_EQ(f.runaway, n) << "every particle of the jet is too fast at first";
            }
        }
        EXPECT_EQ(count_non_finite(sim.particles()), 0u);
        EXPECT_TRUE(all_inside(sim.particles(), sim.grid()));
    }
}

TEST(Simulation, ParticleOnAWallStaysInside) {
    Scene s;
    s.resolution = {8, 8, 8};
    Simulation sim(s);
    sim.particles().push_back({0.0, 0.5, 1.0}, {-3, 0, 5});
    sim.advance_frame();
    EXPECT_EQ(sim.particles().size(), 1u);
    EXPECT_TRUE(all_inside(sim.particles(), sim.grid()));
}

namespace {
// The next frame (frame 1 of a new simulation) stops in its first substep, at `stage`, with a
// message that contains `text`.
void expect_guard_in_first_substep(Simulation& sim, const std::string& stage, const std::string& text) {
    try {
        sim.advance_frame();
        FAIL() << "no guard fired";
    } catch (const GuardError& e) {
        EXPECT_EQ(e.frame, 1);
        EXPECT_EQ(e.substep, 1);
        EXPECT_EQ(e.stage, stage);
        EXPECT_NE(std::string(e.what()).find(text), std::string::npos) << e.what();
    }
}
}  // namespace

TEST(Simulation, GuardsStopARunThatGoesWrongAndSayWhere) {
    // Too fast for max_substeps: the CFL guard, in the first substep of frame 1.
    Scene s;
    s.resolution = {16, 16, 16};
    s.liquids.push_back({Shape::sphere({0.3, 0.5, 0.5}, 0.15), {80.0, 30.0, -20.0}});
    s.solver.max_substeps = 2;
    {
        Simulation sim(s);
        expect_guard_in_first_substep(sim, "cfl", "max_substeps (2)");
    }
    // Removed instead: the jet's particles go, the frame is counted.
    s.solver.runaway = RunawayPolicy::Remove;
    {
        Simulation sim(s);
        const size_t n = sim.particles().size();
        const FrameStats f = sim.advance_frame();
        EXPECT_EQ(f.runaway, n);
        EXPECT_EQ(f.particles, 0u);
    }
    // A pressure solve that cannot converge in one iteration, and a NaN velocity.
    Scene p = io::default_scene();
    p.resolution = {16, 16, 16};
    p.solver.pressure_max_iterations = 1;
    {
        Simulation sim(p);
        EXPECT_THROW(
            {
                try {
                    sim.advance_frame();
                } catch (const GuardError& e) {
                    EXPECT_EQ(e.stage, "pressure");
                    EXPECT_NE(std::string(e.what()).find("did not converge"), std::string::npos) << e.what();
                    throw;
                }
            },
            GuardError);
    }
    p.solver.pressure_max_iterations = 2000;
    {
        Simulation sim(p);
        sim.particles().vx[10] = std::numeric_limits<float>::quiet_NaN();
        EXPECT_THROW(sim.advance_frame(), GuardError);
    }
    // A particle far past a wall, farther than any particle can move in a substep (as a flow
    // that blew up within one would carry it): the escape guard, before the push-out.
    auto throw_one_out = [](Simulation& sim) {
        sim.particles().x[3] = float(sim.grid().max_corner().x + 5 * sim.grid().dx);
        return sim.particles().size();
    };
    {
        Simulation sim(p);
        throw_one_out(sim);
        expect_guard_in_first_substep(sim, "advect", "1 particles were carried up to 5 cells past a closed side of the domain");
    }
    // Clamped, it is put back on the wall; removed, it is gone. Either is counted.
    for (RunawayPolicy policy : {RunawayPolicy::Clamp, RunawayPolicy::Remove}) {
        p.solver.runaway = policy;
        Simulation sim(p);
        const size_t n = throw_one_out(sim);
        const FrameStats f = sim.advance_frame();
        EXPECT_EQ(f.runaway, 1u);
        EXPECT_EQ(f.particles, policy == RunawayPolicy::Clamp ? n : n - 1);
        float xmax = 0;
        for (float x : sim.particles().x) xmax = std::max(xmax, x);
        EXPECT_LE(xmax, float(sim.grid().max_corner().x));
    }
}

TEST(Simulation, ARotatingBallKeepsItsAngularMomentumWithApic) {
    // No gravity: the ball spins at half a turn per second (scenes/rotating_sphere.json); only the
    // transfers and the projection change L. APIC keeps it; FLIP's loss is reported.
    double lo[3] = {1, 1, 1}, hi[3] = {1, 1, 1};
    const TransferKind kinds[3] = {TransferKind::Apic, TransferKind::Flip, TransferKind::Pic};
    for (int t = 0; t < 3; ++t) {
        Scene s = scene_file("rotating_sphere.json");
        s.solver.transfer = kinds[t];
        Simulation sim(s);
        const Vec3d c(0.5, 0.5, 0.5);
        const double L0 = angular_momentum(sim.particles(), sim.grid(), c, sim.particle_mass()).z;
        ASSERT_GT(L0, 0);
        while (sim.time() < 0.5 - 1e-9) {
            sim.advance_frame();
            const Vec3d L = angular_momentum(sim.particles(), sim.grid(), c, sim.particle_mass());
            lo[t] = std::min(lo[t], L.z / L0);
            hi[t] = std::max(hi[t], L.z / L0);
            ASSERT_TRUE(all_inside(sim.particles(), sim.grid()));
        }
    }
    std::printf("rotating ball 32^3, 0.5 s: L(t)/L(0) in [%.4f, %.4f] APIC, [%.4f, %.4f] FLIP 0.95, [%.4f, %.4f] PIC\n",
                lo[0], hi[0], lo[1], hi[1], lo[2], hi[2]);
    EXPECT_GE(lo[0], 0.98);  // the issue's bound; docs/validation.md holds it to 1 %
    EXPECT_LE(hi[0], 1.02);  // kept, not made
    EXPECT_LT(lo[2], 0.9);   // PIC's averaging loses it
    EXPECT_LT(lo[2], lo[1]);
}

// Editing the particles between frames: the solver recomputes what it kept of the old ones.
TEST(Simulation, ParticlesEditedBetweenFramesAreTakenAsTheyAre) {
    Scene s = io::parse_scene(R"({"domain": {"min": [0,0,0], "max": [1,1,1], "resolution": 24},
        "liquids": [{"shape": "box", "min": [0,0,0], "max": [0.4,0.6,1]}],
        "output": {"fps": 30, "frames": 10, "particle_attributes": ["id", "age"]}})", "edit.json");
    Simulation sim(s);
    sim.advance_frame();
    // Half of them gone (every other one), through the reference particles() hands out.
    Particles& p = sim.particles();
    std::vector<uint8_t> keep(p.size());
    for (size_t i = 0; i < keep.size(); ++i) keep[i] = i % 2;
    p.compact(keep);
    const size_t half = p.size();
    for (int f = 0; f < 3; ++f) sim.advance_frame();
    EXPECT_TRUE(all_inside(sim.particles(), sim.grid()));
    EXPECT_GE(sim.particles().size(), half);  // (the density control reseeds what is too thin)
    // The same through set_particles (what the Python module's does): every other one.
    {
        const Particles& now = std::as_const(sim).particles();
        Particles every_other;
        for (size_t i = 0; i < now.size(); i += 2) every_other.push_back(now.position(i), now.velocity(i));
        sim.set_particles(every_other);
        for (int f = 0; f < 3; ++f) sim.advance_frame();
        EXPECT_TRUE(all_inside(sim.particles(), sim.grid()));
    }

    // set_particles: new ones get the scene's attributes and fresh ids; bad ones are refused.
    Particles q;
    q.push_back({0.5, 0.5, 0.5}, {1, 0, 0});
    q.push_back({0.52, 0.5, 0.5}, {1, 0, 0});
    sim.set_particles(q);
    ASSERT_EQ(sim.particles().size(), 2u);
    EXPECT_TRUE(sim.particles().has(kAttrId));
    EXPECT_NE(sim.particles().id[0], sim.particles().id[1]);
    sim.advance_frame();
    q.x[1] = std::numeric_limits<float>::quiet_NaN();
    EXPECT_THROW(sim.set_particles(q), InputError);
    q.x[1] = 1.5f;  // outside the domain
    EXPECT_THROW(sim.set_particles(q), InputError);
    sim.particles().vx.pop_back();  // channels of different lengths
    EXPECT_THROW(sim.advance_frame(), InputError);
}

// request_stop() from another thread ends the frame within a substep of the request.
TEST(Simulation, AStopRequestedFromAnotherThreadEndsTheFrameWithinASubstep) {
    Scene s = io::parse_scene(R"({"domain": {"min": [0,0,0], "max": [1,1,1], "resolution": 32},
        "liquids": [{"shape": "box", "min": [0,0,0], "max": [0.4,0.6,1]}],
        "solver": {"fixed_dt": 0.0005, "max_substeps": 200}, "output": {"fps": 10, "frames": 1}})", "stop.json");
    Simulation sim(s);
    std::atomic<bool> requested{false};
    std::chrono::steady_clock::time_point asked;
    const auto start = std::chrono::steady_clock::now();
    std::thread stopper([&] {
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
        asked = std::chrono::steady_clock::now();
        sim.request_stop();
        requested = true;
    });
    EXPECT_THROW(sim.advance_frame(), StopRequested);
    const auto caught = std::chrono::steady_clock::now();
    stopper.join();
    ASSERT_TRUE(requested);
    // The frame is 200 substeps; it stopped partway, one substep at most after the request.
    const double substeps = sim.time() / 0.0005;
    EXPECT_LT(sim.time(), 0.1);
    EXPECT_EQ(sim.frame(), 0);
    const double per_substep = std::chrono::duration<double>(asked - start).count() / std::max(1.0, substeps - 1);
    EXPECT_LT(std::chrono::duration<double>(caught - asked).count(), 2.0 * per_substep + 0.05);
    // Asked again, it keeps stopping until cleared; then it finishes the frame.
    EXPECT_THROW(sim.advance_frame(), StopRequested);
    sim.clear_stop();
    sim.advance_frame();
    EXPECT_EQ(sim.frame(), 1);
    EXPECT_NEAR(sim.time(), 0.1, 1e-12);
}

// The volume correction builds its Poisson system in the pressure's (DensityScratch::
// shared_system) at each frame's end; pressure() must still give the frame's last projection:
// the same as a run without the correction, whose frame 1 takes the same substeps.
TEST(Simulation, ThePressureIsTheLastProjectionsAfterTheVolumeCorrectionBorrowedItsSystem) {
    Scene s = io::default_scene();
    s.resolution = {20, 20, 20};
    Scene off = s;
    off.solver.volume_correction = false;
    Simulation a(s), b(off);
    a.advance_frame();
    b.advance_frame();
    ASSERT_GT(a.last_dt(), 0.0);
    const Array3<float> pa = a.pressure(), pb = b.pressure();
    ASSERT_EQ(pa.count(), pb.count());
    double largest = 0;
    for (size_t c = 0; c < pa.count(); ++c) largest = std::max(largest, double(std::abs(pb[c])));
    EXPECT_GT(largest, 100.0);  // Pa: a column 0.8 m high presses about 7.8 kPa at its foot
    EXPECT_TRUE(std::memcmp(pa.data(), pb.data(), pa.count() * sizeof(float)) == 0);
    EXPECT_EQ(a.pressure_cells(), b.pressure_cells());
    EXPECT_FALSE(a.pressure_cells().empty());
}
