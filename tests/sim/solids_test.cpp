// Obstacles end to end: resting liquid beside curved and sloped walls stays at rest (and the
// staircase does not), no particle ever ends inside an obstacle (thin walls, fast movers),
// moving solids push the liquid, open sides let it out, mesh liquids fill their volume.
#include <gtest/gtest.h>

#include <cmath>

#include "flipsim/core/parallel.h"
#include "flipsim/geometry/mesh.h"
#include "flipsim/sim/diagnostics.h"
#include "flipsim/sim/simulation.h"
#include "io/scene_json.h"
#include "../test_util.h"

using namespace flipsim;

namespace {
Scene scene(const std::string& json) { return io::parse_scene(json, "test.json"); }

/// Max particle speed after `seconds` of simulation.
double speed_after(Scene s, double seconds) {
    Simulation sim(s);
    FrameStats f;
    while (sim.time() < seconds - 1e-9) f = sim.advance_frame();
    EXPECT_EQ(f.inside_solids, 0u);
    return f.max_speed;
}

/// Advances one frame by hand, checking after every substep that no particle is inside an
/// obstacle; returns the number of substeps.
int frame_checking_leaks(Simulation& sim, size_t& worst_inside) {
    const double fps = sim.scene().output.fps;
    const double t_end = (std::floor(sim.time() * fps + 1e-6) + 1) / fps;
    int n = 0;
    while (sim.time() < t_end - 1e-12) {
        const double dt = std::min(sim.cfl_dt(), t_end - sim.time());
        sim.substep(dt);
        ++n;
        worst_inside = std::max(worst_inside, count_inside_solids(sim.particles(), sim.solids()));
    }
    return n;
}

double momentum_x(const Particles& p) {
    double m = 0;
    for (size_t i = 0; i < p.size(); ++i) m += p.vx[i];
    return m;
}

// Water up to y = 0.5 (cells align with the surface at 16³): a 30° slope crossing the
// waterline, and a sphere that pierces it.
const char* kSlope = R"({"domain": {"resolution": 16},
  "liquids": [{"shape": "box", "min": [0, 0, 0], "max": [1, 0.5, 1]}],
  "obstacles": [{"shape": "plane", "point": [0, 0.1, 0], "normal": [-0.5, 0.8660254, 0]}],
  "output": {"fps": 30}})";
const char* kSphere = R"({"domain": {"resolution": 16},
  "liquids": [{"shape": "box", "min": [0, 0, 0], "max": [1, 0.75, 1]}],
  "obstacles": [{"shape": "sphere", "center": [0.5, 0.7, 0.5], "radius": 0.22}],
  "output": {"fps": 30}})";
}  // namespace

TEST(Solids, StillWaterBesideASlopeAndASphereStaysStill) {
    // Hydrostatic rest does not depend on the walls' shape once the surface is flat, so cut
    // cells and the staircase both stay still; the surface on a face (as written) and at two
    // heights inside a cell (where the tracked surface, not the particles, must keep it flat).
    for (const char* text : {kSlope, kSphere})
        for (double lift : {0.0, 0.3, 0.55}) {
            Scene s = scene(text);
            s.liquids[0].shape.max.y += lift / 16;
            s.liquids[0].shape.center = (s.liquids[0].shape.min + s.liquids[0].shape.max) * 0.5;
            const double cut = speed_after(s, 1.0);
            s.solver.cut_cells = false;
            const double stair = speed_after(s, 1.0);
            std::printf("%s, surface %.2f cells above a face: max speed after 1 s: cut cells %.2e m/s, staircase %.2e m/s\n",
                        text == kSlope ? "30-degree slope" : "sphere", lift, cut, stair);
            EXPECT_LT(cut, 1e-3);
            EXPECT_LT(stair, 1e-3);
        }
}

TEST(Solids, NoParticleEverInsideAThinWallInADamBreak) {
    // A wall 1.2 cells thick in the path of a dam break.
    Scene s = scene(R"({"domain": {"resolution": 24},
      "liquids": [{"shape": "box", "min": [0, 0, 0], "max": [0.4, 0.9, 1]}],
      "obstacles": [{"shape": "box", "min": [0.6, 0, 0], "max": [0.65, 0.5, 1]}],
      "output": {"fps": 30}})");
    s.solver.volume_correction = false;  // its frame-end step is covered below
    for (const TransferKind t : {TransferKind::Flip, TransferKind::Apic}) {
        s.solver.transfer = t;
        Simulation sim(s);
        size_t worst = 0;
        while (sim.time() < 0.8 - 1e-9) frame_checking_leaks(sim, worst);
        EXPECT_EQ(worst, 0u) << to_string(t);
    }
    s.solver.transfer = TransferKind::Flip;
    // With the frame-end volume correction, as users run it.
    s.solver.volume_correction = true;
    Simulation full(s);
    while (full.time() < 0.8 - 1e-9) ASSERT_EQ(full.advance_frame().inside_solids, 0u);
}

TEST(Solids, FastPaddleLeaksNothingAndPushesTheLiquid) {
    // A paddle 2 cells thick sweeping at 3 m/s (1.2 cells per 1/60 s frame) through a long shallow tank.
    Scene s = scene(R"({"domain": {"min": [0, 0, 0], "max": [2, 0.5, 0.25], "resolution": [48, 12, 6]},
      "liquids": [{"shape": "box", "min": [0, 0, 0], "max": [2, 0.25, 0.25]}],
      "obstacles": [{"shape": "box", "min": [0.1, 0.0, 0.0], "max": [0.183, 0.4, 0.25],
                     "motion": {"type": "keyframes", "keys": [{"time": 0, "translate": [0, 0, 0]},
                                                             {"time": 0.2, "translate": [0.6, 0, 0]}]}}],
      "output": {"fps": 60}})");
    Simulation sim(s);
    size_t worst = 0;
    std::vector<double> px{momentum_x(sim.particles())};
    while (sim.time() < 0.2 - 1e-9) {
        frame_checking_leaks(sim, worst);
        px.push_back(momentum_x(sim.particles()));
    }
    EXPECT_EQ(worst, 0u);
    // The liquid's x-momentum grows while the paddle moves.
    for (size_t i = 1; i < px.size(); ++i) EXPECT_GT(px[i], px[i - 1]) << "frame " << i;
    EXPECT_GT(px.back() / double(sim.particles().size()), 0.3);  // mean vx in m/s
    EXPECT_EQ(count_non_finite(sim.particles()), 0u);
}

TEST(Solids, MovingObstacleProjectionIsDivergenceFree) {
    Scene s = scene(R"({"domain": {"resolution": 16},
      "liquids": [{"shape": "box", "min": [0, 0, 0], "max": [1, 0.5, 1]}],
      "obstacles": [{"shape": "sphere", "center": [0.3, 0.25, 0.5], "radius": 0.15,
                     "motion": {"type": "constant", "velocity": [1, 0, 0], "angular_velocity": [0, 0, 90]}}]})");
    Simulation sim(s);
    for (int k = 0; k < 5; ++k) {
        const SubstepStats st = sim.substep(1.0 / 120);
        EXPECT_LT(st.max_divergence, 1e-2) << "substep " << k;  // 1/s, with the solid's flux
        EXPECT_TRUE(st.pressure.converged);
    }
}

TEST(Solids, OpenSideLetsTheLiquidOut) {
    Scene s = scene(R"({"domain": {"resolution": 16, "sides": {"x_max": "open"}},
      "liquids": [{"shape": "box", "min": [0.5, 0, 0], "max": [1, 0.5, 1]}]})");
    Simulation sim(s);
    const size_t n0 = sim.particles().size();
    size_t removed = 0, reseeded = 0, thinned = 0;
    while (sim.time() < 0.5 - 1e-9) {
        const FrameStats f = sim.advance_frame();
        removed += f.removed;
        reseeded += f.reseeded;
        thinned += f.thinned;
    }
    EXPECT_GT(removed, n0 / 10);
    EXPECT_EQ(sim.particles().size() + removed + thinned, n0 + reseeded);
    for (size_t i = 0; i < sim.particles().size(); ++i) ASSERT_LT(sim.particles().x[i], 1.0f);
}

TEST(Solids, MeshLiquidFillsItsVolume) {
    const std::string d = test::temp_dir("mesh_liquid");
    const TriangleMesh m = test::icosphere({0, 0, 0}, 1.0, 3);
    std::string obj;
    for (const Vec3d& v : m.vertices) obj += "v " + std::to_string(v.x) + " " + std::to_string(v.y) + " " + std::to_string(v.z) + "\n";
    for (const auto& t : m.triangles) obj += "f " + std::to_string(t[0] + 1) + " " + std::to_string(t[1] + 1) + " " + std::to_string(t[2] + 1) + "\n";
    test::write_text(d + "/ball.obj", obj);
    const std::string scene_path = d + "/scene.json";
    test::write_text(scene_path, R"({"domain": {"resolution": 32},
      "liquids": [{"shape": "mesh", "path": "ball.obj", "scale": 0.25, "translate": [0.5, 0.5, 0.5]}]})");
    const Scene s = io::load_scene_file(scene_path);
    ASSERT_EQ(s.liquids.size(), 1u);
    EXPECT_TRUE(s.warnings.empty());
    Simulation sim(s);
    const double dx = sim.grid().dx;
    const double expect = 4.0 / 3.0 * 3.14159265358979 * std::pow(0.25, 3) / (dx * dx * dx) * 8;
    EXPECT_NEAR(double(sim.particles().size()) / expect, 1.0, 0.03);
    // The resolved scene names the mesh by its absolute path, so it reloads from anywhere.
    const Scene again = io::parse_scene(io::scene_to_json(s), "resolved.json");
    Simulation sim2(again);
    EXPECT_EQ(sim2.particles().size(), sim.particles().size());
}

TEST(Solids, MultigridAndMic0AgreeWithCutCellsAndAMovingSolid) {
    Scene s = scene(R"({"domain": {"resolution": 24},
      "liquids": [{"shape": "box", "min": [0, 0, 0], "max": [0.6, 0.7, 1]}],
      "obstacles": [{"shape": "sphere", "center": [0.4, 0.3, 0.5], "radius": 0.17,
                     "motion": {"type": "constant", "velocity": [0.5, 0.2, 0]}}]})");
    std::vector<Array3<float>> p;
    for (PressureSolverKind k : {PressureSolverKind::Mic0Pcg, PressureSolverKind::Mgpcg}) {
        s.solver.pressure_solver = k;
        s.solver.pressure_tolerance = 1e-9;
        Simulation sim(s);
        sim.substep(1.0 / 100);
        const SubstepStats st = sim.substep(1.0 / 100);
        EXPECT_TRUE(st.pressure.converged);
        p.push_back(pressure_field(sim.projection(), sim.grid(), sim.project_params(1.0 / 100)));
    }
    double diff = 0, scale = 0;
    for (size_t c = 0; c < p[0].count(); ++c) {
        diff = std::max(diff, double(std::abs(p[0][c] - p[1][c])));
        scale = std::max(scale, double(std::abs(p[0][c])));
    }
    EXPECT_GT(scale, 1000.0);  // Pa: a real pressure field
    EXPECT_LT(diff / scale, 1e-5);
}

TEST(Solids, MovingObstacleRunIsBitwiseTheSameForAnyThreadCount) {
    Scene s = scene(R"({"domain": {"resolution": 16},
      "liquids": [{"shape": "box", "min": [0, 0, 0], "max": [0.5, 0.6, 1]}],
      "obstacles": [{"shape": "cylinder", "center": [0.6, 0.3, 0.5], "radius": 0.1, "height": 1, "axis": "z",
                     "motion": {"type": "constant", "velocity": [-0.5, 0, 0], "angular_velocity": [0, 0, 90]}}]})");
    std::vector<Particles> results;
    for (int threads : {1, 2, 4}) {
        ThreadLimit limit(threads);
        Simulation sim(s);
        for (int k = 0; k < 4; ++k) sim.advance_frame();
        results.push_back(sim.particles());
    }
    for (size_t r = 1; r < results.size(); ++r)
        for (int c = 0; c < Particles::kChannels; ++c)
            EXPECT_EQ(results[r].channel(c), results[0].channel(c)) << "run " << r << " channel " << c;
}

TEST(Solids, DamBreakAroundASphereStaysBounded) {
    // Where the liquid surface meets the sphere, cut faces nearly closed by the solid carry
    // almost no flux, and a ghost-fluid gradient across one once flung particles off the sphere
    // at 40-130 m/s. A dam of 0.8 m released into a sphere splashes at up to ~12 m/s.
    Scene s = io::load_scene_file(std::string(FLIPSIM_SOURCE_DIR) + "/scenes/obstacle_sphere.json");
    s.resolution = {64, 64, 64};
    Simulation sim(s);
    double fastest = 0;
    for (int f = 0; f < 9; ++f) {
        const FrameStats st = sim.advance_frame();
        fastest = std::max(fastest, st.max_speed);
        EXPECT_EQ(st.inside_solids, 0u);
    }
    std::printf("dam break around a sphere, 64^3, 0.3 s: fastest particle %.2f m/s\n", fastest);
    EXPECT_LT(fastest, 15.0);
}
