// The memory estimate (`flipsim run --dry-run`) against the peak RSS of a real run: it must not
// promise less than the run takes, nor exaggerate grossly.
#include <gtest/gtest.h>

#include <sys/resource.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include "flipsim/core/heap.h"
#include "flipsim/core/sanitizers.h"
#include "flipsim/sim/memory_estimate.h"
#include "flipsim/sim/simulation.h"
#include "io/scene_json.h"
#include "../test_util.h"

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
    // the program's libraries that it links (OpenVDB, Embree), and without its preview (the
    // scene has no surface output; the estimate counts the preview there).
    const double simulation_alone = e.peak_bytes - kHeapSlack * e.snapshot_bytes - kHeapSlack * e.surface_bytes - e.fixed_bytes;
    EXPECT_GE(simulation_alone + 8.0 * 1048576.0, 0.95 * measured);
    EXPECT_LE(simulation_alone + 8.0 * 1048576.0, 1.6 * measured);
}

TEST(Memory, ADeformingMeshCountsEveryFramesDistanceGrid) {
    namespace fs = std::filesystem;
    const fs::path dir = fs::temp_directory_path() / "flipsim_memory_deforming";
    for (int k = 0; k <= 20; ++k) {
        char name[64];
        std::snprintf(name, sizeof name, "meshes/ball_%04d.obj", k);
        test::write_ball_obj((dir / name).string(), 0.05 + 0.002 * k, {0.2, 0.15, 0.2});
    }
    auto scene = [&](const std::string& path) {
        std::ofstream((dir / "s.json").string()) << R"({"domain": {"min": [0,0,0], "max": [0.4,0.4,0.4], "resolution": 32},
            "liquids": [{"shape": "box", "min": [0,0,0], "max": [0.4,0.3,0.4]}],
            "obstacles": [{"shape": "mesh", "path": ")" + path + R"("}], "output": {"fps": 30, "frames": 20}})";
        return io::load_scene_file((dir / "s.json").string());
    };
    const Scene still = scene("meshes/ball_0000.obj"), deforming = scene("meshes/ball_{frame:04d}.obj");
    const MemoryEstimate a = estimate_memory(still), b = estimate_memory(deforming);
    const SdfGrid& first = *still.obstacles[0].shape.mesh;
    EXPECT_EQ(a.mesh_bytes, 4.0 * double(first.phi.size()));
    // Every frame's grid (each as large as that frame alone makes it) and vertices.
    double frames = 0;
    for (int k = 0; k <= 20; ++k) {
        char name[64];
        std::snprintf(name, sizeof name, "meshes/ball_%04d.obj", k);
        const Scene one = scene(name);
        frames += estimate_memory(one).mesh_bytes + 24.0 * double(deforming.obstacles[0].shape.sequence->vertices[0].size());
    }
    EXPECT_NEAR(b.mesh_bytes, frames, 1e-6 * frames);
    EXPECT_GE(b.peak_bytes - a.peak_bytes, b.mesh_bytes - a.mesh_bytes);  // and the moving solid's own grid
}

// A small drop high in a large domain: the pressure's multigrid levels hold the drop's box (its
// unknowns' bounding box, a cell around it, its corner on a coarsest cell), not the domain's
// air. Three drop sizes and two domain sizes: the stored cells follow the drop, not the domain.
TEST(Memory, TheMultigridHoldsTheDropsBoxNotTheDomain) {
    for (int n : {64, 96}) {
        for (double radius : {0.05, 0.08, 0.12}) {
            SCOPED_TRACE("domain " + std::to_string(n) + "³, drop radius " + std::to_string(radius));
            Scene s = io::parse_scene(R"({"domain": {"resolution": )" + std::to_string(n) + R"(},
              "liquids": [{"shape": "sphere", "center": [0.43, 0.62, 0.37], "radius": )" + std::to_string(radius) + R"(}],
              "output": {"particles": false, "surface": {"enabled": false}, "vdb": false}})", "drop.json");
            Simulation sim(s);
            sim.substep(0.002);
            const MultigridPreconditioner& mg = sim.projection().multigrid;
            ASSERT_GT(mg.levels(), 2u);
            // Per axis at most the drop's cells, a cell each side, and the corner's rounding
            // down to a coarsest cell (2^(levels - 1) fine cells); the coarser levels add an
            // eighth each.
            const double align = double(1 << (mg.levels() - 1));
            const double side = 2 * radius * n + 2 + 2 + align;
            const double bound = side * side * side * 8.0 / 7.0;
            const double domain = double(n) * n * n * 8.0 / 7.0;
            EXPECT_LE(double(mg.stored_cells()), bound);
            EXPECT_LE(double(mg.stored_cells()), 0.2 * domain);
            std::printf("%d³, radius %.2f: %zu multigrid cells stored (the domain's levels: %.0f)\n", n, radius,
                        mg.stored_cells(), domain);
        }
    }
}

// The solid grid stores what the scene's solids need: walls alone need the face fractions only
// (no solid velocities, open fractions or distances: 21 B a cell), an inflow side adds the
// faces' velocities, an obstacle all of it; and a run without them gives the same velocities
// at the walls as one with a far-away obstacle (zero normal velocity at every closed face).
TEST(Memory, TheSolidGridHoldsOnlyWhatTheSolidsNeed) {
    auto make = [](const std::string& extra) {
        return io::parse_scene(R"({"domain": {"resolution": 24)" + extra + R"(,
          "liquids": [{"shape": "box", "min": [0, 0, 0], "max": [0.4, 0.5, 1]}],
          "output": {"particles": false, "surface": {"enabled": false}, "vdb": false}})", "solids.json");
    };
    Simulation walls(make("}"));
    walls.substep(0.004);
    const SolidGrid& w = walls.solid_grid();
    EXPECT_FALSE(w.has_obstacles);
    EXPECT_FALSE(w.has_solid_velocity);
    EXPECT_EQ(w.velocity.u.count() + w.velocity.v.count() + w.velocity.w.count(), 0u);
    EXPECT_EQ(w.open.count() + w.center_phi.count() + w.node_phi.count(), 0u);
    EXPECT_EQ(w.weights.u.size(), walls.grid().face_size(0));
    // Closed walls: zero normal velocity on every wall face.
    const MacVelocity& v = walls.velocity();
    for (int k = 0; k < 24; ++k)
        for (int j = 0; j < 24; ++j) {
            EXPECT_EQ(v.u(0, j, k), 0.0f);
            EXPECT_EQ(v.u(24, j, k), 0.0f);
        }

    Simulation inflow(make(R"(, "sides": {"x_min": {"type": "inflow", "velocity": [0.5, 0, 0], "level": 0.3}, "x_max": "open"}})"));
    inflow.substep(0.004);
    const SolidGrid& i = inflow.solid_grid();
    EXPECT_TRUE(i.has_solid_velocity);
    EXPECT_EQ(i.velocity.u.size(), inflow.grid().face_size(0));
    EXPECT_EQ(i.open.count() + i.center_phi.count(), 0u);
    EXPECT_EQ(i.velocity.u(0, 2, 5), 0.5f);  // below the inflow's level

    Scene with_ball = make("}");
    with_ball.obstacles = io::parse_scene(R"({"obstacles": [{"shape": "sphere", "center": [0.7, 0.3, 0.5], "radius": 0.1}]})",
                                          "ball.json").obstacles;
    Simulation ball(with_ball);
    ball.substep(0.004);
    const SolidGrid& b = ball.solid_grid();
    EXPECT_TRUE(b.has_obstacles);
    EXPECT_EQ(b.open.size(), ball.grid().n);
    EXPECT_EQ(b.center_phi.size(), ball.grid().n);
    EXPECT_EQ(b.velocity.v.size(), ball.grid().face_size(1));
}

// With one malloc arena (core/heap.h, as the CLI runs) the background writer's buffers reuse
// the simulation's freed memory, and the estimate counts one copy of a frame's state instead of
// two. (Changes this test process's malloc settings: ctest runs each test in its own.)
TEST(Memory, OneHeapArenaCountsOneStateCopy) {
#if FLIPSIM_ASAN || FLIPSIM_TSAN
    GTEST_SKIP() << "a sanitizer's allocator is not glibc's";
#endif
    if (std::getenv("MALLOC_ARENA_MAX")) GTEST_SKIP() << "MALLOC_ARENA_MAX is set: the user's choice stands";
    const Scene s = io::parse_scene(R"({"domain": {"resolution": 32},
      "liquids": [{"shape": "box", "min": [0, 0, 0], "max": [0.4, 0.8, 1]}]})", "arena.json");
    ASSERT_FALSE(one_heap_arena());
    const MemoryEstimate two = estimate_memory(s);
    ASSERT_TRUE(use_one_heap_arena());
    EXPECT_TRUE(one_heap_arena());
    const MemoryEstimate one = estimate_memory(s);
    const double state = 24.0 * double(two.particles) + 12.0 * double(two.cells);
    EXPECT_DOUBLE_EQ(two.snapshot_bytes - one.snapshot_bytes, state);
    EXPECT_LT(one.peak_bytes, two.peak_bytes);
}

// The frame's copy keeps its velocities where a later part of the frame's job reads them: the
// preview of particles coloured by speed (no surface), and a VDB particle cache (its file
// holds the velocities in half precision where asked, and is read back for the surface).
TEST(Memory, TheCopyKeepsItsVelocitiesWhereTheWriterReadsThem) {
    const char* base = R"({"domain": {"resolution": 32},
      "liquids": [{"shape": "box", "min": [0, 0, 0], "max": [0.4, 0.8, 1]}], "output": %s})";
    auto estimate = [&](const char* output) {
        char text[512];
        std::snprintf(text, sizeof text, base, output);
        return estimate_memory(io::parse_scene(text, "copy.json"));
    };
    const MemoryEstimate ply = estimate("{}");
    const MemoryEstimate drawn = estimate(R"({"surface": {"enabled": false}})");
    const MemoryEstimate points = estimate(R"({"particle_format": "vdb"})");
    const MemoryEstimate no_vdb = estimate(R"({"vdb": false})");  // the vertex velocities are the particles'
    const double velocities = 12.0 * double(ply.particles);
    EXPECT_DOUBLE_EQ(drawn.snapshot_bytes - ply.snapshot_bytes, velocities);
    EXPECT_DOUBLE_EQ(points.snapshot_bytes - ply.snapshot_bytes, velocities);
    EXPECT_DOUBLE_EQ(no_vdb.snapshot_bytes - ply.snapshot_bytes, velocities);
    // Particles alone: the room the velocities leave has nothing to serve, so it stays with the
    // copy (it was shown as surface output, which there is none of).
    const MemoryEstimate alone = estimate(R"({"surface": {"enabled": false}, "vdb": false, "preview": {"enabled": false}})");
    EXPECT_EQ(alone.surface_bytes, 0.0);
    EXPECT_DOUBLE_EQ(alone.snapshot_bytes - ply.snapshot_bytes, velocities);
}

// Arrays that grow with the particles or the pressure's unknowns grow by a sixteenth, not to
// twice their size (std::vector's growth): a source adding a few percent, or density control
// filling a few cells, had left a second copy's worth of every particle channel unused (a GiB
// at 256³). A faucet pours into a tank, so both counts grow every substep; read after each.
TEST(Memory, GrowingArraysKeepASixteenthSpareNotDouble) {
    std::vector<float> v(1000);
    resize_tight(v, 1001);
    EXPECT_EQ(v.size(), 1001u);
    EXPECT_EQ(v.capacity(), 1001u + 1001u / 16);
    resize_tight(v, 1010, 2.0f);
    EXPECT_EQ(v.capacity(), 1001u + 1001u / 16);  // room left: no reallocation
    EXPECT_EQ(v[1009], 2.0f);

    const Scene s = io::parse_scene(R"({"domain": {"min": [0, 0, 0], "max": [0.5, 1, 0.5], "resolution": [16, 32, 16]},
      "liquids": [{"shape": "box", "min": [0, 0, 0], "max": [0.5, 0.15, 0.5]}],
      "sources": [{"shape": "cylinder", "center": [0.2, 0.6, 0.25], "radius": 0.08, "height": 0.1, "axis": "y",
                   "velocity": [0, -1.5, 0]}],
      "output": {"particles": false, "surface": {"enabled": false}, "vdb": false}})", "faucet.json");
    Simulation sim(s);
    const size_t start = sim.particles().size();
    size_t unknowns_first = 0, most_particles = 0, most_unknowns = 0;
    // Capacities against the most seen so far (a count that falls keeps its buffer).
    auto check = [&](const std::string& when) {
        const Particles& p = sim.particles();
        most_particles = std::max(most_particles, p.size());
        const double bound = double(most_particles) * 17.0 / 16.0 + 16.0;
        for (const std::vector<float>* c : {&p.x, &p.y, &p.z, &p.vx, &p.vy, &p.vz})
            ASSERT_LE(double(c->capacity()), bound) << when << ", " << p.size() << " particles";
        const PoissonSystem& A = sim.projection().system;
        most_unknowns = std::max(most_unknowns, A.size());
        const double per_unknown = double(most_unknowns) * 17.0 / 16.0 + 16.0;
        ASSERT_LE(double(A.diag.capacity()), per_unknown) << when;
        ASSERT_LE(double(A.cell_of_unknown.capacity()), per_unknown) << when;
        ASSERT_LE(double(A.theta[1][0].capacity()), per_unknown) << when;
        ASSERT_LE(double(sim.projection().pressure.capacity()), per_unknown) << when;
    };
    for (int step = 0; step < 40; ++step) {
        sim.substep(0.004);
        if (step == 0) unknowns_first = sim.projection().system.size();
        check("substep " + std::to_string(step));
    }
    // And a whole frame: its upkeep (the volume correction in the pressure's system, density
    // control adding particles, the binning's scratch freed and allocated again).
    sim.advance_frame();
    check("after a frame");
    EXPECT_GT(sim.particles().size(), start + start / 20);  // the case grew by more than 5 %
    EXPECT_GT(sim.projection().system.size(), unknowns_first);
}
