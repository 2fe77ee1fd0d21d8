// The `flipsim` binary end to end: exit codes, one clear message per bad input, nothing
// half-written, and a run that writes exactly the documented outputs.
#include <gtest/gtest.h>

#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cctype>
#include <chrono>
#include <cstdlib>
#include <cstdio>
#include <filesystem>
#include <sstream>
#include <vector>

#include "flipsim/core/sanitizers.h"
#include "flipsim/simd/simd.h"
#include "io/checkpoint.h"
#include "io/ply.h"
#include "../test_util.h"

namespace fs = std::filesystem;
using namespace flipsim;

namespace {
using Result = test::CliResult;
Result run(const std::string& args) { return test::run_flipsim(args); }
std::string bad_scene(const std::string& dir, const std::string& text) {
    const std::string p = dir + "/bad.json";
    test::write_text(p, text);
    return p;
}
void expect_bad_input(const std::string& dir, const std::string& scene_text, const std::string& where,
                      const std::string& what) {
    const std::string scene = bad_scene(dir, scene_text);
    const std::string out = dir + "/out";
    const Result r = run("run " + scene + " --out " + out);
    EXPECT_EQ(r.code, 2) << r.err;
    EXPECT_NE(r.err.find(scene + ":" + where), std::string::npos) << r.err;
    EXPECT_NE(r.err.find(what), std::string::npos) << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << "one message: " << r.err;
    EXPECT_FALSE(fs::exists(out)) << "nothing may be written on bad input";
}
}  // namespace

TEST(Cli, SyntaxErrorExitsWith2AndNamesLineColumn) {
    const std::string d = test::temp_dir("cli_syntax");
    expect_bad_input(d, "{\n  \"name\": \"x\",\n  \"output\": {\"fps\": 30,}\n}\n", "3:", "syntax error");
}
TEST(Cli, UnknownKeyExitsWith2) {
    const std::string d = test::temp_dir("cli_unknown");
    expect_bad_input(d, R"({"output": {"frame": 3}})", "/output/frame", "did you mean 'frames'");
}
TEST(Cli, WrongTypeExitsWith2) {
    const std::string d = test::temp_dir("cli_type");
    expect_bad_input(d, R"({"domain": {"max": [1,1,1], "resolution": "high"}})", "/domain/resolution", "expected an integer");
}
TEST(Cli, OutOfRangeExitsWith2) {
    const std::string d = test::temp_dir("cli_range");
    expect_bad_input(d, R"({"solver": {"cfl": -1}})", "/solver/cfl", "expected a number in (0, 50], got -1");
}
TEST(Cli, MissingSceneFileExitsWith2) {
    const std::string d = test::temp_dir("cli_missing");
    const Result r = run("run " + d + "/nope.json --out " + d + "/out");
    EXPECT_EQ(r.code, 2);
    EXPECT_NE(r.err.find(d + "/nope.json: cannot read scene file: no such file"), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(d + "/out"));
}
TEST(Cli, UnwritableOutputFolderExitsWith2) {
    const std::string d = test::temp_dir("cli_unwritable");
    test::write_text(d + "/afile", "x");  // a file where a folder is needed fails even for root
    const Result r = run("run --frames 1 --set domain.resolution=8 --out " + d + "/afile/out");
    EXPECT_EQ(r.code, 2) << r.err;
    EXPECT_NE(r.err.find(d + "/afile/out: cannot create output folder"), std::string::npos) << r.err;
    const Result r2 = run("run --frames 1 --set domain.resolution=8 --out " + d + "/afile");
    EXPECT_EQ(r2.code, 2) << r2.err;
    EXPECT_NE(r2.err.find("not a folder"), std::string::npos) << r2.err;
}
TEST(Cli, BadFlagOrSetExitsWith2) {
    EXPECT_EQ(run("run --no-such-flag").code, 2);
    EXPECT_EQ(run("frobnicate").code, 2);
    const Result r = run("run --set solver.flip_ratio --out /tmp/flipsim_never");
    EXPECT_EQ(r.code, 2);
    EXPECT_NE(r.err.find("expected KEY=VALUE"), std::string::npos) << r.err;
}

TEST(Cli, RunWritesTheDocumentedOutputsAndReproducesFromSceneJson) {
    const std::string d = test::temp_dir("cli_run");
    const Result r = run("run --quiet --frames 2 --set domain.resolution=12 --out " + d + "/a");
    ASSERT_EQ(r.code, 0) << r.err;
    EXPECT_TRUE(r.err.empty()) << "--quiet prints nothing: " << r.err;
    for (const char* f : {"scene.json", "stats.csv", "particles/frame_0000.ply", "particles/frame_0001.ply",
                          "particles/frame_0002.ply"})
        EXPECT_TRUE(fs::exists(d + "/a/" + f)) << f;
    EXPECT_FALSE(fs::exists(d + "/a/particles/frame_0003.ply"));
    for (const auto& e : fs::recursive_directory_iterator(d + "/a"))
        EXPECT_NE(e.path().extension(), ".tmp") << e.path();
    const std::string csv = test::read_text(d + "/a/stats.csv");
    EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 4);  // header + frames 0, 1, 2
    // scene.json alone reproduces the run, bit for bit.
    ASSERT_EQ(run("run --quiet " + d + "/a/scene.json --out " + d + "/b").code, 0);
    EXPECT_EQ(test::read_text(d + "/a/particles/frame_0002.ply"), test::read_text(d + "/b/particles/frame_0002.ply"));
    EXPECT_GT(io::read_particles_ply(d + "/b/particles/frame_0002.ply").size(), 1000u);
    // A shorter run into the same folder leaves no frames of the longer one behind.
    ASSERT_EQ(run("run --quiet --frames 1 --set domain.resolution=12 --out " + d + "/a").code, 0);
    EXPECT_TRUE(fs::exists(d + "/a/particles/frame_0001.ply"));
    EXPECT_FALSE(fs::exists(d + "/a/particles/frame_0002.ply"));
}

TEST(Cli, ValidatePrintsTheResolvedScene) {
    const std::string d = test::temp_dir("cli_validate");
    const std::string scene = bad_scene(d, R"({"name": "v", "liquids": [{"shape": "sphere", "center": [0.5,0.5,0.5], "radius": 0.2}]})");
    const std::string out = d + "/resolved.json";
    const int status = std::system((std::string(FLIPSIM_BIN) + " validate " + scene + " >" + out + " 2>/dev/null").c_str());
    ASSERT_EQ(WEXITSTATUS(status), 0);
    const std::string text = test::read_text(out);
    EXPECT_NE(text.find("\"flip_ratio\": 0.95"), std::string::npos) << text;
    EXPECT_NE(text.find("\"radius\": 0.2"), std::string::npos) << text;
    EXPECT_EQ(run("validate " + bad_scene(d, R"({"solver": {"seed": -1}})")).code, 2);
}

namespace {
/// A scene whose only liquid is the mesh file `mesh_name` with `mesh_text`; returns the result
/// of `flipsim run` on it.
Result run_with_mesh(const std::string& dir, const std::string& mesh_name, const std::string* mesh_text) {
    if (mesh_text) test::write_text(dir + "/" + mesh_name, *mesh_text);
    const std::string scene = dir + "/scene.json";
    test::write_text(scene, R"({"liquids": [{"shape": "mesh", "path": ")" + mesh_name + R"("}]})");
    return run("run " + scene + " --out " + dir + "/out");
}
void expect_mesh_error(const std::string& test_name, const std::string& mesh_name, const std::string* text,
                       const std::string& where_what) {
    const std::string d = test::temp_dir(test_name);
    const Result r = run_with_mesh(d, mesh_name, text);
    EXPECT_EQ(r.code, 2) << r.err;
    EXPECT_NE(r.err.find(fs::path(d + "/" + mesh_name).lexically_normal().string() + where_what), std::string::npos) << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << "one message: " << r.err;
    EXPECT_FALSE(fs::exists(d + "/out")) << "nothing may be written on bad input";
}
}  // namespace

TEST(Cli, MissingMeshExitsWith2) {
    expect_mesh_error("cli_mesh_missing", "nothere.obj", nullptr, ": cannot read mesh file: no such file");
}
TEST(Cli, MeshParseErrorExitsWith2AndNamesTheLine) {
    const std::string t = "v 0 0 0\nv 1 0 0\nv 0 1 x\nf 1 2 3\n";
    expect_mesh_error("cli_mesh_parse", "bad.obj", &t, ":3: expected a number for vertex z, got 'x'");
}
TEST(Cli, MeshIndexOutOfRangeExitsWith2AndNamesTheLine) {
    const std::string t = "v 0 0 0\nv 1 0 0\nv 0 1 0\n\nf 1 2 4\n";
    expect_mesh_error("cli_mesh_index", "bad.obj", &t, ":5: vertex index 4 is out of range");
}
TEST(Cli, MeshNonFiniteCoordinateExitsWith2AndNamesTheLine) {
    const std::string t = "v 0 0 0\nv inf 0 0\nv 0 1 0\nf 1 2 3\n";
    expect_mesh_error("cli_mesh_nan", "bad.obj", &t, ":2: vertex x is not finite");
}
TEST(Cli, MeshThatIsNotOfItsFormatExitsWith2) {
    const std::string t = "v 0 0 0\n";
    expect_mesh_error("cli_mesh_empty", "bad.stl", &t, ": not an STL file");
}
// A mesh obstacle whose PLY header claims more rows or list values than the file holds is
// refused in well under a second (the first took 40 s: a billion empty rows walked one by one),
// with one message naming the file and the element or list that cannot fit.
TEST(Cli, PlyWhoseCountsCannotFitIsRefusedAtOnce) {
    const std::string d = test::temp_dir("cli_ply_counts");
    const std::string corpus = std::string(FLIPSIM_SOURCE_DIR) + "/fuzz/corpus/mesh_ply/";
    for (const auto& e : fs::directory_iterator(corpus)) {
        const std::string name = e.path().filename().string();
        if (name.rfind("regress_", 0) != 0) continue;
        SCOPED_TRACE(name);
        test::write_text(d + "/scene.json", R"({"obstacles": [{"shape": "mesh", "path": ")" + e.path().string() + R"("}]})");
        const auto t0 = std::chrono::steady_clock::now();
        const Result r = run("validate " + d + "/scene.json");
        const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        EXPECT_EQ(r.code, 2) << r.err;
        EXPECT_LT(seconds, 1.0);
        EXPECT_EQ(r.err.rfind("flipsim: " + e.path().string() + ":", 0), 0u) << r.err;
        const bool element = r.err.find("rows of element '") != std::string::npos, list = r.err.find(": a list of ") != std::string::npos;
        EXPECT_TRUE(element || list) << r.err;
        EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << "one message: " << r.err;
    }
}
TEST(Cli, OpenMeshWarnsButRuns) {
    const std::string d = test::temp_dir("cli_mesh_open");
    const std::string t = "v 0.2 0.2 0.2\nv 0.8 0.2 0.2\nv 0.2 0.8 0.2\nv 0.2 0.2 0.8\nf 1 3 2\nf 1 2 4\nf 1 4 3\n";  // one face missing
    test::write_text(d + "/tet.obj", t);
    test::write_text(d + "/scene.json", R"({"liquids": [{"shape": "mesh", "path": "tet.obj"}], "output": {"frames": 1}})");
    const Result r = run("run " + d + "/scene.json --out " + d + "/out");
    EXPECT_EQ(r.code, 0) << r.err;
    EXPECT_NE(r.err.find("tet.obj: warning: the mesh is open (3 boundary edges)"), std::string::npos) << r.err;
}
TEST(Cli, NegativeOrNonFiniteViscosityExitsWith2) {
    const std::string d = test::temp_dir("cli_viscosity");
    expect_bad_input(d, R"({"liquids": [{"shape": "sphere", "center": [0.5, 0.5, 0.5], "radius": 0.2, "viscosity": -2}]})",
                     "/liquids/0/viscosity", "expected a number in [0, 10000000], got -2");
    expect_bad_input(d, R"({"liquids": [{"shape": "sphere", "center": [0.5, 0.5, 0.5], "radius": 0.2, "viscosity": 1e999}]})",
                     "", "viscosity");
}

TEST(Cli, NegativeSurfaceTensionExitsWith2) {
    const std::string d = test::temp_dir("cli_sigma");
    expect_bad_input(d, R"({"solver": {"surface_tension": -0.07}})", "/solver/surface_tension", "expected a number in [0, 100], got -0.07");
    expect_bad_input(d, R"({"liquids": [{"shape": "ellipsoid", "center": [0.5, 0.5, 0.5], "radii": [0.2, 0, 0.1]}]})",
                     "/liquids/0/radii/1", "expected a number in (0, 1e6], got 0");
    // A capillary limit a frame cannot fit in max_substeps is refused before the run.
    expect_bad_input(d, R"({"domain": {"max": [0.01, 0.01, 0.01], "resolution": 64}, "solver": {"surface_tension": 0.0728}})",
                     "/solver/surface_tension", "raise solver.max_substeps or output.fps");
}

TEST(Cli, ShippedObstacleScenesValidate) {
    for (const char* name : {"obstacle_sphere.json", "moving_paddle.json", "bunny_drop.json", "bunny_drop_64.json", "honey_drop.json",
                             "honey_coil.json", "droplet.json"}) {
        const std::string p = std::string(FLIPSIM_SOURCE_DIR) + "/scenes/" + name;
        if (std::string(name).find("bunny") != std::string::npos &&
            !fs::exists(std::string(FLIPSIM_SOURCE_DIR) + "/scenes/meshes/bunny.obj")) {
            ADD_FAILURE() << "scenes/meshes/bunny.obj is missing: run scripts/setup.sh (it fetches npm bunny@1.0.1)";
            continue;
        }
        const Result r = run("validate " + p);
        EXPECT_EQ(r.code, 0) << name << ": " << r.err;
    }
}

TEST(Cli, DryRunPrintsTheMemoryEstimateAndWritesNothing) {
    const std::string d = test::temp_dir("cli_dry_run");
    const std::string out = d + "/out";
    const std::string cmd = std::string(FLIPSIM_BIN) + " run --dry-run --set domain.resolution=32 --out " + out + " > " + d + "/stdout.txt";
    ASSERT_EQ(std::system(cmd.c_str()), 0);
    const std::string text = test::read_text(d + "/stdout.txt");
    EXPECT_NE(text.find("dam_break: 32x32x32 cells, 83930 particles"), std::string::npos) << text;
    EXPECT_NE(text.find("estimated peak memory: "), std::string::npos) << text;
    EXPECT_FALSE(fs::exists(out));
}

TEST(Cli, RunThatCannotFitInMemoryIsRefusedAtOnceWithBothNumbers) {
    const std::string d = test::temp_dir("cli_no_memory");
    const auto t0 = std::chrono::steady_clock::now();
    const Result r = run("run --set domain.resolution=1024 --out " + d + "/o");
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    EXPECT_EQ(r.code, 2);
    EXPECT_LT(seconds, 1.0);
    EXPECT_NE(r.err.find("<built-in dam_break>: the run needs at least "), std::string::npos) << r.err;
    EXPECT_NE(r.err.find(" GiB of memory and "), std::string::npos) << r.err;
    EXPECT_NE(r.err.find(" GiB is available"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("--force"), std::string::npos) << r.err;
    EXPECT_FALSE(std::filesystem::exists(d + "/o")) << "nothing written";
}

TEST(Cli, RunWhoseFilesCannotFitOnTheDiskIsRefused) {
    const std::string d = test::temp_dir("cli_no_disk");
    // A million frames of a 24³ tank: terabytes.
    const Result r = run("run --set domain.resolution=24 --frames 1000000 --out " + d + "/o -q");
    EXPECT_EQ(r.code, 2);
    EXPECT_NE(r.err.find(d + "/o: the run's files need about "), std::string::npos) << r.err;
    EXPECT_NE(r.err.find(" free;"), std::string::npos) << r.err;
    EXPECT_FALSE(std::filesystem::exists(d + "/o"));
}

TEST(Cli, BackgroundWriterWritesTheSameFilesAsSyncOutput) {
    // Every output on: particles, surface, VDB, previews, checkpoints, stats.csv.
    const std::string d = test::temp_dir("cli_writer");
    test::write_text(d + "/s.json", R"({"name": "writer", "domain": {"resolution": 20},
      "liquids": [{"shape": "box", "min": [0, 0, 0], "max": [0.45, 0.7, 1]}],
      "obstacles": [{"shape": "sphere", "center": [0.7, 0.2, 0.5], "radius": 0.12}],
      "output": {"frames": 5, "checkpoint_every": 2, "preview": {"width": 64, "height": 36, "movie": false}}})");
    Result r = run("run " + d + "/s.json --out " + d + "/bg -q");
    ASSERT_EQ(r.code, 0) << r.err;
    r = run("run " + d + "/s.json --out " + d + "/sync --sync-output -q");
    ASSERT_EQ(r.code, 0) << r.err;
    int files = 0;
    for (const auto& e : fs::recursive_directory_iterator(d + "/sync")) {
        if (!e.is_regular_file()) continue;
        const std::string rel = fs::relative(e.path(), d + "/sync").string();
        const std::string a = test::read_text(e.path().string()), b = test::read_text(d + "/bg/" + rel);
        ASSERT_TRUE(fs::exists(d + "/bg/" + rel)) << rel;
        ++files;
        if (rel == "stats.csv" || e.path().extension() == ".ckpt") {
            // Their timing columns differ; every other column must not.
            auto untimed = [](const std::string& text) {
                const size_t at = text.find("frame,time,");
                std::istringstream in(text.substr(at == std::string::npos ? 0 : at));
                std::string line, header, kept;
                std::getline(in, header);
                std::vector<bool> timing;
                std::istringstream h(header);
                for (std::string c; std::getline(h, c, ',');) timing.push_back(c.rfind("ms_", 0) == 0 || c == "wall_seconds");
                while (std::getline(in, line)) {
                    std::istringstream l(line);
                    size_t col = 0;
                    for (std::string v; std::getline(l, v, ','); ++col)
                        if (col < timing.size() && !timing[col]) kept += v + ",";
                    kept += "\n";
                }
                return kept;
            };
            if (rel == "stats.csv") {
                EXPECT_EQ(untimed(a), untimed(b)) << rel;
            } else {
                io::Checkpoint ca = io::read_checkpoint(e.path().string()), cb = io::read_checkpoint(d + "/bg/" + rel);
                EXPECT_EQ(untimed(ca.stats_csv), untimed(cb.stats_csv)) << rel;
                ca.stats_csv.clear();
                cb.stats_csv.clear();
                EXPECT_TRUE(io::encode_checkpoint(ca) == io::encode_checkpoint(cb)) << rel << ": the state differs";
            }
        } else if (e.path().extension() == ".vdb") {
            // OpenVDB draws a random UUID for the header of every file (bytes 16 to 64).
            ASSERT_EQ(a.size(), b.size()) << rel;
            EXPECT_TRUE(a.compare(0, 16, b, 0, 16) == 0 && a.compare(64, std::string::npos, b, 64, std::string::npos) == 0) << rel;
        } else {
            EXPECT_TRUE(a == b) << rel << " differs";
        }
    }
    EXPECT_GE(files, 6 * 4 + 3);  // per frame: particles, surface, vdb, preview; stats, scene, checkpoints
}

TEST(Cli, MemoryEstimateBoundsTheRunCommandsPeak) {
#if FLIPSIM_ASAN || FLIPSIM_TSAN
    GTEST_SKIP() << "a sanitizer's shadow memory is not the run's";
#endif
    // The estimate `--dry-run` prints against the peak RSS of the same `flipsim run` (with its
    // surfaces, previews, checkpoints and the background writer's frame copies).
    const std::string d = test::temp_dir("cli_memory");
    test::write_text(d + "/s.json", R"({"name": "memory", "domain": {"resolution": 40},
      "liquids": [{"shape": "box", "min": [0, 0, 0], "max": [0.4, 0.8, 1]}],
      "output": {"frames": 30, "checkpoint_every": 3, "preview": {"width": 160, "height": 90, "movie": false}}})");
    const std::string text_file = d + "/dry.txt";
    ASSERT_EQ(std::system((std::string(FLIPSIM_BIN) + " run " + d + "/s.json --dry-run > " + text_file).c_str()), 0);
    const std::string text = test::read_text(text_file);
    const size_t at = text.find("estimated peak memory: ");
    ASSERT_NE(at, std::string::npos) << text;
    const double estimate_mib = std::stod(text.substr(at + 23));
    const Result r = run("run " + d + "/s.json --out " + d + "/o -q");
    ASSERT_EQ(r.code, 0) << r.err;
    rusage u{};
    getrusage(RUSAGE_CHILDREN, &u);  // the largest child waited for: the run
    const double measured_mib = double(u.ru_maxrss) / 1024.0;
    std::printf("40^3 run: estimated %.0f MiB, measured peak RSS %.1f MiB\n", estimate_mib, measured_mib);
    EXPECT_GE(estimate_mib, 0.95 * measured_mib);
    // The surface output's term bounds a developed splash (fitted at 96³ over 40 frames); at
    // 40³ the fixed parts weigh more and the splash is smaller, so the estimate reads high here
    // (1.56× over 30 frames; 1.74× over 6, before the splash).
    EXPECT_LE(estimate_mib, 1.75 * measured_mib);
}

// `flipsim bench` prints, per resolution and thread count, the measured memory bandwidth and
// each stage's time against its memory floor, and names the particle kernels it ran.
TEST(Cli, BenchPrintsEachStageAgainstItsMemoryFloor) {
    const std::string d = test::temp_dir("cli_bench");
    const int status = std::system((std::string(FLIPSIM_BIN) + " bench --resolutions 12 --substeps 2 --warmup 0 --threads 1 >" +
                                    d + "/out.txt 2>&1").c_str());
    ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0);
    struct { std::string out; } r{test::read_text(d + "/out.txt")};
    EXPECT_NE(r.out.find("particle kernels: "), std::string::npos) << r.out;
    const size_t at = r.out.find("memory bandwidth (triad, 1 threads): ");
    ASSERT_NE(at, std::string::npos) << r.out;
    EXPECT_GT(std::atof(r.out.c_str() + at + 37), 0.1) << r.out;  // GB/s, measured
    EXPECT_NE(r.out.find("MB moved"), std::string::npos) << r.out;
    for (const char* stage : {"binning", "p2g", "levelset", "pressure", "extrapolate", "g2p", "pushout"}) {
        // "  stage   ms   share%   MB   floor   N.Nx": a row with its ratio to the floor.
        const size_t row = r.out.find(std::string("  ") + stage + " ");
        ASSERT_NE(row, std::string::npos) << stage << "\n" << r.out;
        const std::string line = r.out.substr(row, r.out.find('\n', row) - row);
        EXPECT_EQ(line.back(), 'x') << line;
    }
}

TEST(Cli, ApicRunWritesTheAffineParticleAttributesOnRequest) {
    const std::string d = test::temp_dir("cli_apic");
    const std::string scene = std::string(FLIPSIM_SOURCE_DIR) + "/scenes/rotating_sphere.json";
    const std::string quiet = " --quiet --frames 1 --set output.surface.enabled=false --set output.vdb=false"
                              " --set output.preview.enabled=false --set domain.resolution=16";
    ASSERT_EQ(run("run" + quiet + " " + scene + " --set 'output.particle_attributes=[\"affine\"]' --out " + d + "/a").code, 0);
    const Particles p = io::read_particles_ply(d + "/a/particles/frame_0001.ply");
    ASSERT_TRUE(p.affine_enabled());
    ASSERT_GT(p.size(), 1000u);
    // The ball spins at π rad/s about z: ∂u_x/∂y = -π, ∂u_y/∂x = π, on average over the ball.
    double cxy = 0, cyx = 0;
    for (size_t i = 0; i < p.size(); ++i) { cxy += p.affine[1][i]; cyx += p.affine[3][i]; }
    EXPECT_NEAR(cxy / double(p.size()), -3.14159, 0.3);
    EXPECT_NEAR(cyx / double(p.size()), 3.14159, 0.3);
    const std::string head = test::read_text(d + "/a/particles/frame_0001.ply").substr(0, 400);
    EXPECT_NE(head.find("property float vz\nproperty float cxx\nproperty float cxy\n"), std::string::npos) << head;
    // Without the request the cache keeps its six properties.
    ASSERT_EQ(run("run" + quiet + " " + scene + " --out " + d + "/b").code, 0);
    EXPECT_FALSE(io::read_particles_ply(d + "/b/particles/frame_0001.ply").affine_enabled());
    // Asking for them without APIC is refused, naming the place.
    expect_bad_input(d, R"({"output": {"particle_attributes": ["affine"]}})", "/output/particle_attributes/0",
                     "needs solver.transfer \"apic\"");
    expect_bad_input(d, R"({"solver": {"transfer": "apic"}, "output": {"particle_attributes": ["speed"]}})",
                     "/output/particle_attributes/0", "expected one of \"affine\"");
}

// FLIPSIM_SIMD takes on/off or an instruction set the processor runs, in any case; anything
// else is refused before the command runs, with the names it would take.
TEST(Cli, SimdEnvironmentTakesAnInstructionSetOrIsRefused) {
    const std::string d = test::temp_dir("cli_simd_env");
    setenv("FLIPSIM_SIMD", "avx9", 1);
    const Result bad = run("run --dry-run --out " + d + "/out");
    EXPECT_EQ(bad.code, 2) << bad.err;
    EXPECT_NE(bad.err.find("FLIPSIM_SIMD=avx9: expected 0, off, 1, on"), std::string::npos) << bad.err;
    EXPECT_EQ(std::count(bad.err.begin(), bad.err.end(), '\n'), 1) << "one message: " << bad.err;
    for (const char* v : {"0", "OFF", "on"}) {
        setenv("FLIPSIM_SIMD", v, 1);
        EXPECT_EQ(run("run --dry-run --out " + d + "/out").code, 0) << v;
    }
    // The kernels the bench names on its first line: the scalar reference for "Off", else the
    // instruction set asked for.
    auto kernels = [&](const char* v) {
        setenv("FLIPSIM_SIMD", v, 1);
        const std::string out = d + "/bench.txt";
        const int status = std::system((std::string(FLIPSIM_BIN) + " bench --resolutions 8 --substeps 1 --warmup 0 --threads 1 > " +
                                        out + " 2>&1").c_str());
        EXPECT_EQ(WIFEXITED(status) ? WEXITSTATUS(status) : -1, 0) << v;
        const std::string text = test::read_text(out);
        const size_t at = text.find("particle kernels: ");
        return at == std::string::npos ? text : text.substr(at + 18, text.find('\n', at) - at - 18);
    };
    EXPECT_EQ(kernels("Off"), "scalar");
    for (const std::string& t : simd_targets()) {
        std::string lower = t;
        for (char& c : lower) c = char(std::tolower(static_cast<unsigned char>(c)));
        EXPECT_EQ(kernels(lower.c_str()), t);
    }
    unsetenv("FLIPSIM_SIMD");
}
