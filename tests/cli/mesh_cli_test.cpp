// `flipsim run` writes surfaces and VDBs for every frame; `flipsim mesh` rebuilds them from the
// particle frames, byte for byte, and reports a broken frame without losing the others.
#include <gtest/gtest.h>

#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>

#include "../test_util.h"
#include "surface/mesh_file.h"
#include "surface/surface.h"

namespace fs = std::filesystem;
using namespace flipsim;

namespace {
using Result = test::CliResult;
Result run(const std::string& args) { return test::run_flipsim(args); }
// Coloured, with a source of another colour and the VTK files: `mesh` rebuilds the colours
// (from the particle frames' bytes) and the .vtp surfaces as the run wrote them.
const char* kScene = R"({"name": "small", "domain": {"resolution": 20},
  "liquids": [{"shape": "box", "min": [0, 0, 0], "max": [0.4, 0.6, 1], "color": [0.9, 0.3, 0.1]}],
  "sources": [{"shape": "sphere", "center": [0.7, 0.75, 0.5], "radius": 0.1, "velocity": [0, -1, 0], "color": [0.1, 0.3, 0.9]}],
  "obstacles": [{"shape": "sphere", "center": [0.7, 0.15, 0.5], "radius": 0.15}],
  "output": {"frames": 3, "vtk": true}})";
}  // namespace

TEST(MeshCli, RunWritesSurfacesAndMeshRebuildsThemByteForByte) {
    const std::string d = test::temp_dir("mesh_cli");
    test::write_text(d + "/s.json", kScene);
    Result r = run("run " + d + "/s.json --out " + d + "/o --threads 2 -q");
    ASSERT_EQ(r.code, 0) << r.err;
    for (int f = 0; f <= 3; ++f) {
        const std::string n = "/o/surface/frame_000" + std::to_string(f) + ".ply";
        ASSERT_TRUE(fs::exists(d + n)) << n;
        ASSERT_TRUE(fs::exists(d + "/o/vdb/frame_000" + std::to_string(f) + ".vdb"));
        const surface::SurfaceMesh m = surface::read_mesh_ply(d + n);
        EXPECT_GT(m.triangles.size(), 500u);
        ASSERT_EQ(m.colors.size(), m.positions.size());
        fs::copy_file(d + n, d + "/run_" + std::to_string(f) + ".ply");
        fs::copy_file(d + "/o/vtk/surface_000" + std::to_string(f) + ".vtp", d + "/run_" + std::to_string(f) + ".vtp");
    }
    const std::string csv = test::read_text(d + "/o/stats.csv");
    EXPECT_NE(csv.find(",ms_surface,ms_preview,pressure_converged,runaway_particles,emitted_particles,"), std::string::npos);
    // Other settings change the files; the run's settings give them back exactly, at 1 thread.
    r = run("mesh " + d + "/o --set output.surface.resolution_scale=1 -q");
    ASSERT_EQ(r.code, 0) << r.err;
    EXPECT_NE(test::read_text(d + "/o/surface/frame_0002.ply"), test::read_text(d + "/run_2.ply"));
    r = run("mesh " + d + "/o --set output.surface.thin_sheets=false -q");  // Zhu & Bridson's isotropic φ
    ASSERT_EQ(r.code, 0) << r.err;
    EXPECT_NE(test::read_text(d + "/o/surface/frame_0002.ply"), test::read_text(d + "/run_2.ply"));
    r = run("mesh " + d + "/o --threads 1 -q");
    ASSERT_EQ(r.code, 0) << r.err;
    for (int f = 0; f <= 3; ++f) {
        EXPECT_EQ(test::read_text(d + "/o/surface/frame_000" + std::to_string(f) + ".ply"),
                  test::read_text(d + "/run_" + std::to_string(f) + ".ply")) << "frame " << f;
        EXPECT_EQ(test::read_text(d + "/o/vtk/surface_000" + std::to_string(f) + ".vtp"),
                  test::read_text(d + "/run_" + std::to_string(f) + ".vtp")) << "frame " << f;
    }
    // OBJ instead, for two frames: the PLY of those frames goes, the others stay.
    r = run("mesh " + d + "/o --set output.surface.format=obj --frames 1:2 -q");
    ASSERT_EQ(r.code, 0) << r.err;
    EXPECT_TRUE(fs::exists(d + "/o/surface/frame_0001.obj"));
    EXPECT_FALSE(fs::exists(d + "/o/surface/frame_0001.ply"));
    EXPECT_TRUE(fs::exists(d + "/o/surface/frame_0003.ply"));
    EXPECT_EQ(test::read_text(d + "/o/surface/frame_0001.obj").rfind("# flipsim surface frame 1", 0), 0u);
}

// Without VDBs the tracked surface the meshes were blended with is kept beside them, and
// `flipsim mesh` gives the same bytes from it; without it, the particles' surface (another one).
TEST(MeshCli, WithoutVdbsTheTrackedSurfaceIsKeptAndMeshRebuildsTheSameBytes) {
    const std::string d = test::temp_dir("mesh_cli_tracked");
    test::write_text(d + "/s.json", kScene);
    ASSERT_EQ(run("run " + d + "/s.json --out " + d + "/o -q --set output.vdb=false --set output.vtk=false").code, 0);
    EXPECT_FALSE(fs::exists(d + "/o/vdb"));
    std::vector<std::string> ran;
    for (int f = 0; f <= 3; ++f) {
        ASSERT_TRUE(fs::exists(d + "/o/surface/frame_000" + std::to_string(f) + ".tracked.vdb")) << f;
        ran.push_back(test::read_text(d + "/o/surface/frame_000" + std::to_string(f) + ".ply"));
    }
    ASSERT_EQ(run("mesh " + d + "/o -q --threads 1").code, 0);
    for (int f = 0; f <= 3; ++f) EXPECT_EQ(test::read_text(d + "/o/surface/frame_000" + std::to_string(f) + ".ply"), ran[size_t(f)]) << f;
    fs::remove(d + "/o/surface/frame_0000.tracked.vdb");
    ASSERT_EQ(run("mesh " + d + "/o -q --frames 0:0").code, 0);
    EXPECT_NE(test::read_text(d + "/o/surface/frame_0000.ply"), ran[0]) << "the tracked surface changed nothing";
}

TEST(MeshCli, BrokenParticleFrameIsNamedAndTheOthersAreWritten) {
    const std::string d = test::temp_dir("mesh_cli_broken");
    test::write_text(d + "/s.json", kScene);
    ASSERT_EQ(run("run " + d + "/s.json --out " + d + "/o -q --set output.vdb=false").code, 0);
    for (int f = 0; f <= 3; ++f) fs::remove(d + "/o/surface/frame_000" + std::to_string(f) + ".ply");
    const std::string broken = d + "/o/particles/frame_0001.ply";
    const std::string bytes = test::read_text(broken);
    test::write_text(broken, bytes.substr(0, bytes.size() / 2));  // truncated mid-vertex
    const Result r = run("mesh " + d + "/o -q");
    EXPECT_EQ(r.code, 2) << r.err;
    EXPECT_NE(r.err.find(broken), std::string::npos) << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << "one message: " << r.err;
    EXPECT_FALSE(fs::exists(d + "/o/surface/frame_0001.ply"));
    for (int f : {0, 2, 3}) EXPECT_TRUE(fs::exists(d + "/o/surface/frame_000" + std::to_string(f) + ".ply")) << f;
    EXPECT_FALSE(fs::exists(d + "/o/vdb")) << "output.vdb stays false";
}

TEST(MeshCli, BadRequestsExitWith2) {
    const std::string d = test::temp_dir("mesh_cli_bad");
    test::write_text(d + "/s.json", kScene);
    ASSERT_EQ(run("run " + d + "/s.json --out " + d + "/np -q --frames 1 --set output.particles=false").code, 0);
    Result r = run("mesh " + d + "/np");
    EXPECT_EQ(r.code, 2);
    EXPECT_NE(r.err.find("output.particles was false"), std::string::npos) << r.err;
    r = run("mesh " + d + "/nothing_here");
    EXPECT_EQ(r.code, 2);
    EXPECT_NE(r.err.find("nothing_here"), std::string::npos) << r.err;
    ASSERT_EQ(run("run " + d + "/s.json --out " + d + "/o -q --frames 1").code, 0);
    r = run("mesh " + d + "/o --set solver.flip_ratio=0.5");
    EXPECT_EQ(r.code, 2);
    EXPECT_NE(r.err.find("changes only output.surface"), std::string::npos) << r.err;
    r = run("mesh " + d + "/o --set output.surface.resolution_scale=0");
    EXPECT_EQ(r.code, 2);
    EXPECT_NE(r.err.find("/output/surface/resolution_scale"), std::string::npos) << r.err;
    r = run("mesh " + d + "/o --set output.surface.thin_sheets=3");
    EXPECT_EQ(r.code, 2);
    EXPECT_NE(r.err.find("/output/surface/thin_sheets: expected true or false"), std::string::npos) << r.err;
    r = run("mesh " + d + "/o --frames 0:7");
    EXPECT_EQ(r.code, 2);
    EXPECT_NE(r.err.find("--frames"), std::string::npos) << r.err;
    // An output folder that cannot be written (a file where surface/ should be).
    fs::remove_all(d + "/o/surface");
    test::write_text(d + "/o/surface", "not a folder");
    r = run("mesh " + d + "/o");
    EXPECT_EQ(r.code, 2) << r.err;
    EXPECT_NE(r.err.find(d + "/o/surface"), std::string::npos) << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << "one message: " << r.err;
}

TEST(MeshCli, PressureGridHoldsTheHydrostaticPressureAndMeshKeepsIt) {
    // A tank at rest, its surface inside a cell: p = ρ g (h − y) at the cell centres, in Pa.
    const std::string d = test::temp_dir("mesh_cli_pressure");
    test::write_text(d + "/s.json", R"({"name": "tank", "domain": {"resolution": 16},
      "liquids": [{"shape": "box", "min": [0, 0, 0], "max": [1, 0.55, 1]}],
      "output": {"frames": 2, "vdb_pressure": true, "preview": {"enabled": false}}})");
    Result r = run("run " + d + "/s.json --out " + d + "/o -q");
    ASSERT_EQ(r.code, 0) << r.err;
    const std::string vdb = d + "/o/vdb/frame_0002.vdb";
    size_t active = 0;
    for (const surface::VdbGridInfo& g : surface::inspect_vdb(vdb))
        if (g.name == "p") {
            EXPECT_EQ(g.value_type, "float");
            EXPECT_NEAR(g.voxel_size, 1.0 / 16, 1e-12);
            active = g.active_voxels;
        }
    EXPECT_GT(active, 16u * 16u * 8u);  // the liquid's cells
    const double dx = 1.0 / 16, h = 0.55;
    for (const int j : {0, 3, 6}) {
        const double y = (j + 0.5) * dx;
        const float p = surface::vdb_value(vdb, "p", 8, j, 8)[0];
        EXPECT_NEAR(p / (1000 * 9.81 * (h - y)), 1.0, 0.02) << "cell row " << j;
    }
    // Frame 0 had no projection: its "p" grid is there, empty.
    for (const surface::VdbGridInfo& g : surface::inspect_vdb(d + "/o/vdb/frame_0000.vdb"))
        if (g.name == "p") EXPECT_EQ(g.active_voxels, 0u);
    // `flipsim mesh` rebuilds the VDB and keeps the simulation's pressure.
    const float before = surface::vdb_value(vdb, "p", 8, 3, 8)[0];
    r = run("mesh " + d + "/o -q");
    ASSERT_EQ(r.code, 0) << r.err;
    EXPECT_EQ(surface::vdb_value(vdb, "p", 8, 3, 8)[0], before);
}
