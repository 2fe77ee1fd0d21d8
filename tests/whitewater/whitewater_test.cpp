// Whitewater (src/whitewater): still water emits none; a dam break emits spray at its impact and
// foam after; bubbles rise, foam stays within a cell of the surface, spray flies ballistically;
// `flipsim whitewater` gives back the run's files byte for byte (from frame 0 or from any frame
// on), a resumed run too; any thread count gives the same particles; bad input exits 2.
#include <gtest/gtest.h>

#include <tbb/global_control.h>
#include <tbb/task_arena.h>

#include <cmath>
#include <filesystem>

#include "../test_util.h"
#include "whitewater/whitewater.h"
#include "whitewater/whitewater_files.h"

namespace fs = std::filesystem;
using namespace flipsim;
using whitewater::Diffuse;
using whitewater::Fields;

namespace {

using Result = test::CliResult;
Result run(const std::string& args) { return test::run_flipsim(args); }

/// A pool at rest on the scene's cells: filled to `h` (m), velocity u inside and a cell above.
Fields pool(const Scene& s, double h, const Vec3d& u = {0, 0, 0}) {
    Fields f;
    f.grid = s.grid();
    const GridSpec& g = f.grid;
    f.v.assign(g.cell_count(), {float(u.x), float(u.y), float(u.z)});
    f.active.assign(g.cell_count(), 0);
    f.phi.assign(g.cell_count(), 0.0f);
    for (int k = 0; k < g.n.z; ++k)
        for (int j = 0; j < g.n.y; ++j)
            for (int i = 0; i < g.n.x; ++i) {
                const double phi = std::clamp(g.cell_center(i, j, k).y - h, -3 * g.dx, 3 * g.dx);
                f.phi[g.cell_index(i, j, k)] = float(phi);
                f.active[g.cell_index(i, j, k)] = phi < g.dx;
            }
    return f;
}

Scene small_scene() {
    Scene s;
    s.resolution = {24, 24, 24};
    s.output.whitewater.enabled = true;
    return s;
}

const char* kDamBreak = R"({"name": "ww", "domain": {"resolution": 32},
  "liquids": [{"shape": "box", "min": [0, 0, 0], "max": [0.4, 0.8, 1]}],
  "output": {"frames": 24, "checkpoint_every": 8, "whitewater": {"enabled": true, "trapped_air_rate": 300, "wave_crest_rate": 300},
             "surface": {"enabled": false}, "preview": {"enabled": false}}})";

std::vector<std::vector<std::string>> stats_rows(const std::string& csv) {
    std::vector<std::vector<std::string>> rows;
    std::istringstream in(csv);
    std::string line;
    while (std::getline(in, line)) {
        std::vector<std::string> cells;
        std::istringstream ls(line);
        std::string c;
        while (std::getline(ls, c, ',')) cells.push_back(c);
        rows.push_back(cells);
    }
    return rows;
}

}  // namespace

TEST(Whitewater, BubblesRiseFoamStaysAtTheSurfaceSprayIsBallistic) {
    const Scene s = small_scene();
    const double dx = s.grid().dx, h = 0.5;
    const Fields still = pool(s, h);
    Diffuse d;
    d.push({0.5f, float(h - 0.3), 0.5f}, {0, 0, 0}, whitewater::kBubble, 1.0f);
    d.push({0.3f, float(h + 0.2 * dx), 0.3f}, {0, 0, 0}, whitewater::kFoam, 1.0f);
    d.push({0.7f, float(h + 0.3), 0.6f}, {0.5f, 1.0f, 0.0f}, whitewater::kSpray, 1.0f);
    const Vec3d spray0(0.7, h + 0.3, 0.6);
    double t = 0;
    double bubble_y = d.y[0];
    for (int f = 1; f <= 6; ++f) {
        whitewater::advance(s, still, still, t, t + 1.0 / 30, f, d);
        t += 1.0 / 30;
        ASSERT_EQ(d.size(), 3u) << "still water emits none, nothing leaves";
        EXPECT_GT(d.y[0], bubble_y) << "the bubble rises (frame " << f << ")";
        bubble_y = d.y[0];
        EXPECT_LE(std::abs(d.y[1] - h), dx) << "foam stays within a cell of the surface";
        EXPECT_EQ(d.type[1], whitewater::kFoam);
        EXPECT_LT(d.life[1], 1.0f) << "foam ages";
    }
    // Spray: x = x0 + v0 t + g t²/2, less the semi-implicit step's g t Δt/2 (8 steps a frame of
    // 1/30 s: Δt = 1/240 s).
    const double y = spray0.y + 1.0 * t - 0.5 * 9.81 * t * t - 0.5 * 9.81 * t / 240;
    EXPECT_NEAR(d.x[2], spray0.x + 0.5 * t, 1e-5);
    EXPECT_NEAR(d.y[2], y, 1e-5);
    EXPECT_EQ(d.type[2], whitewater::kSpray);
    EXPECT_EQ(d.life[0], 1.0f) << "bubbles keep their life";
}

TEST(Whitewater, FastLiquidEmitsAndAnyThreadCountGivesTheSameParticles) {
    Scene s = small_scene();
    // A pool streaming at 3 m/s through a shear layer: energy and vorticity above their ranges.
    Fields a = pool(s, 0.5, {3, 0, 0});
    for (int k = 0; k < a.grid.n.z; ++k)
        for (int j = 0; j < a.grid.n.y; ++j)
            for (int i = 0; i < a.grid.n.x; ++i)
                if (k < a.grid.n.z / 2) a.v[a.grid.cell_index(i, j, k)] = {-3, 0, 0};
    std::vector<Diffuse> out;
    for (const int threads : {1, 2, 3}) {
        tbb::task_arena arena(threads);
        Diffuse d;
        arena.execute([&] { whitewater::advance(s, a, a, 0, 1.0 / 30, 1, d); });
        out.push_back(d);
    }
    ASSERT_GT(out[0].size(), 20u) << "the shear layer at the surface emits";
    for (const Diffuse& d : out) {
        EXPECT_EQ(d.x, out[0].x);
        EXPECT_EQ(d.vy, out[0].vy);
        EXPECT_EQ(d.type, out[0].type);
    }
    s.output.whitewater.max_particles = 7;
    Diffuse capped;
    whitewater::advance(s, a, a, 0, 1.0 / 30, 1, capped);
    EXPECT_EQ(capped.size(), 7u) << "no emission beyond max_particles";
    s.output.whitewater.trapped_air_rate = 1e9;  // millions a cell per step: the cap, not memory, decides
    s.output.whitewater.max_particles = 100;
    Diffuse flood;
    whitewater::advance(s, a, a, 0, 1.0 / 30, 1, flood);
    EXPECT_EQ(flood.size(), 100u);
}

TEST(Whitewater, PlyRoundTripsExactlyAndBrokenFilesAreNamed) {
    Diffuse d;
    d.push({0.1f, 0.2f, 0.3f}, {1.5f, -2.25f, 1e-7f}, whitewater::kFoam, 0.75f);
    d.push({0.4f, 0.5f, 0.6f}, {0, 0, 0}, whitewater::kBubble, 2.0f);
    const std::string dir = test::temp_dir("whitewater_ply");
    const std::string path = dir + "/w.ply";
    test::write_text(path, whitewater::encode_ply(d, "flipsim whitewater frame 3 time 0.1"));
    const std::string text = test::read_text(path);
    EXPECT_NE(text.find("property float vz\nproperty uchar type\nproperty float life\nend_header\n"), std::string::npos);
    const Diffuse back = whitewater::read_ply(path);
    EXPECT_EQ(back.x, d.x);
    EXPECT_EQ(back.vz, d.vz);
    EXPECT_EQ(back.type, d.type);
    EXPECT_EQ(back.life, d.life);
    test::write_text(path, text.substr(0, text.size() - 5));
    try {
        whitewater::read_ply(path);
        ADD_FAILURE() << "a truncated file was read";
    } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
    }
}

// Through the binary: still water emits none; the dam break sprays at its impact and foams
// after (counts in stats.csv); `flipsim whitewater` rebuilds the files byte for byte, from the
// start or from a frame on; a resumed run writes the same ones.
TEST(Whitewater, RunWritesItAndTheCommandRebuildsItByteForByte) {
    const std::string d = test::temp_dir("whitewater_run");
    test::write_text(d + "/still.json", R"({"domain": {"resolution": 24}, "liquids": [{"shape": "box", "min": [0,0,0], "max": [1,0.43,1]}],
        "output": {"frames": 6, "whitewater": {"enabled": true}, "preview": {"enabled": false}}})");
    ASSERT_EQ(run("run " + d + "/still.json --out " + d + "/still -q").code, 0);
    for (int f = 0; f <= 6; ++f) EXPECT_EQ(whitewater::read_ply(d + "/still/" + whitewater::frame_name(f)).size(), 0u) << f;

    test::write_text(d + "/s.json", kDamBreak);
    Result r = run("run " + d + "/s.json --out " + d + "/o -q");
    ASSERT_EQ(r.code, 0) << r.err;
    const auto rows = stats_rows(test::read_text(d + "/o/stats.csv"));
    ASSERT_EQ(rows.size(), 26u);
    const auto col = [&](const std::string& name) {
        const auto it = std::find(rows[0].begin(), rows[0].end(), name);
        EXPECT_NE(it, rows[0].end()) << name;
        return size_t(it - rows[0].begin());
    };
    const size_t spray = col("whitewater_spray"), foam = col("whitewater_foam"), bubbles = col("whitewater_bubbles");
    // The front reaches the far wall at about 0.35 s (frame 10) and runs up it.
    size_t spray_before = 0, spray_impact = 0, foam_end = 0;
    for (size_t f = 1; f < rows.size(); ++f) {
        const size_t n = std::stoul(rows[f][spray]);
        if (f - 1 <= 8) spray_before = std::max(spray_before, n);
        if (f - 1 >= 10 && f - 1 <= 14) spray_impact = std::max(spray_impact, n);
        foam_end = std::stoul(rows[f][foam]);
        std::printf("frame %zu: spray %s foam %s bubbles %s\n", f - 1, rows[f][spray].c_str(), rows[f][foam].c_str(), rows[f][bubbles].c_str());
    }
    EXPECT_GT(spray_impact, 50u) << "spray at the impact";
    EXPECT_LT(5 * spray_before, spray_impact) << "little before it";
    EXPECT_GT(foam_end, 1000u) << "foam after it";
    std::vector<std::string> files;
    for (int f = 0; f <= 24; ++f) files.push_back(test::read_text(d + "/o/" + whitewater::frame_name(f)));
    ASSERT_EQ(run("whitewater " + d + "/o -q").code, 0);
    for (int f = 0; f <= 24; ++f) EXPECT_EQ(test::read_text(d + "/o/" + whitewater::frame_name(f)), files[size_t(f)]) << f;
    ASSERT_EQ(run("whitewater " + d + "/o --frames 17:24 -q").code, 0);
    for (int f = 17; f <= 24; ++f) EXPECT_EQ(test::read_text(d + "/o/" + whitewater::frame_name(f)), files[size_t(f)]) << f;
    // Other settings, other files.
    ASSERT_EQ(run("whitewater " + d + "/o --frames 0:24 --set output.whitewater.lifetime=0.1 -q").code, 0);
    EXPECT_NE(test::read_text(d + "/o/" + whitewater::frame_name(24)), files[24]);
    // A run stopped at frame 16 (its checkpoint) and resumed.
    ASSERT_EQ(run("run " + d + "/s.json --out " + d + "/r --frames 16 -q").code, 0);
    ASSERT_EQ(run("run --resume " + d + "/r --frames 24 -q").code, 0);
    for (int f = 0; f <= 24; ++f) EXPECT_EQ(test::read_text(d + "/r/" + whitewater::frame_name(f)), files[size_t(f)]) << f;
}

TEST(Whitewater, BadInputExitsWith2AndNamesThePlace) {
    const std::string d = test::temp_dir("whitewater_bad");
    test::write_text(d + "/s.json", R"({"domain": {"resolution": 16}, "liquids": [{"shape": "box", "min": [0,0,0], "max": [1,0.4,1]}],
        "output": {"frames": 2, "preview": {"enabled": false}}})");
    for (const auto& [set, where] : std::vector<std::pair<std::string, std::string>>{
             {"output.whitewater.lifetime=-1", "/output/whitewater/lifetime"},
             {"output.whitewater.trapped_air_rate=-5", "/output/whitewater/trapped_air_rate"},
             {"output.whitewater.energy_max=0.1", "/output/whitewater/energy_max"},
             {"output.whitewater.time_step=0", "/output/whitewater/time_step"},
             {"output.whitewater.enabled=true --set output.vdb=false", "/output/vdb"}}) {
        const Result r = run("run " + d + "/s.json --out " + d + "/o -q --set " + set);
        EXPECT_EQ(r.code, 2) << set << ": " << r.err;
        EXPECT_NE(r.err.find(where), std::string::npos) << r.err;
    }
    ASSERT_EQ(run("run " + d + "/s.json --out " + d + "/novdb -q --set output.vdb=false").code, 0);
    Result r = run("whitewater " + d + "/novdb");
    EXPECT_EQ(r.code, 2);
    EXPECT_NE(r.err.find("/output/vdb"), std::string::npos) << r.err;
    ASSERT_EQ(run("run " + d + "/s.json --out " + d + "/ok -q").code, 0);
    r = run("whitewater " + d + "/ok --set output.whitewater.drag=2");
    EXPECT_EQ(r.code, 2);
    EXPECT_NE(r.err.find("/output/whitewater/drag"), std::string::npos) << r.err;
    r = run("whitewater " + d + "/ok --frames 2:2");
    EXPECT_EQ(r.code, 2) << "frame 1's whitewater is missing: " << r.err;
    EXPECT_NE(r.err.find("whitewater/frame_0001.ply"), std::string::npos) << r.err;
    fs::remove(d + "/ok/vdb/frame_0001.vdb");
    r = run("whitewater " + d + "/ok");
    EXPECT_EQ(r.code, 2);
    EXPECT_NE(r.err.find("vdb/frame_0001.vdb"), std::string::npos) << r.err;
}
