// `flipsim run` ends with previews and a movie; `flipsim render` rebuilds them byte for byte
// from the saved surfaces or particles (PLY or OpenVDB Points); `flipsim plot` draws stats.csv and names a bad line.
#include <gtest/gtest.h>

#include <filesystem>

#include "../test_util.h"
#include "io/output.h"
#include "render/image.h"

namespace fs = std::filesystem;
using namespace flipsim;

namespace {
using Result = test::CliResult;
Result run(const std::string& args) { return test::run_flipsim(args); }
const char* kScene = R"({"name": "small", "domain": {"resolution": 16},
  "liquids": [{"shape": "box", "min": [0, 0, 0], "max": [0.4, 0.6, 1]}],
  "obstacles": [{"shape": "box", "min": [0.6, 0, 0.3], "max": [0.8, 0.3, 0.6],
                 "motion": {"type": "constant", "velocity": [0, 0.5, 0]}}],
  "output": {"frames": 3, "vdb": false, "preview": {"width": 96, "height": 54}}})";

void expect_same_previews(const std::string& a, const std::string& b, int frames) {
    for (int f = 0; f <= frames; ++f) {
        const std::string n = io::frame_file_name("preview", f, "png");
        ASSERT_TRUE(fs::exists(a + "/" + n)) << n;
        EXPECT_EQ(test::read_text(a + "/" + n), test::read_text(b + "/" + n)) << n;
    }
}
}  // namespace

TEST(RenderCli, RunEndsWithPreviewsAndAMovieAndRenderReproducesThemByteForByte) {
    const std::string d = test::temp_dir("render_cli");
    test::write_text(d + "/s.json", kScene);
    Result r = run("run " + d + "/s.json --out " + d + "/o --threads 2 -q");
    ASSERT_EQ(r.code, 0) << r.err;
    for (int f = 0; f <= 3; ++f) {
        int w = 0, h = 0;
        ASSERT_TRUE(render::png_size(d + "/o/" + io::frame_file_name("preview", f, "png"), w, h));
        EXPECT_EQ(w, 96);
        EXPECT_EQ(h, 54);
    }
    EXPECT_GT(fs::file_size(d + "/o/preview.mp4"), 1000u);
    EXPECT_NE(test::read_text(d + "/o/stats.csv").find(",ms_preview,pressure_converged,runaway_particles,emitted_particles,"), std::string::npos);
    fs::copy(d + "/o", d + "/ran", fs::copy_options::recursive);
    // Other settings give other images; the run's give its images back, at 1 thread too.
    r = run("render " + d + "/o --set output.preview.samples=3 --frames 2:2 -q");
    ASSERT_EQ(r.code, 0) << r.err;
    EXPECT_NE(test::read_text(d + "/o/preview/frame_0002.png"), test::read_text(d + "/ran/preview/frame_0002.png"));
    EXPECT_EQ(test::read_text(d + "/o/preview/frame_0001.png"), test::read_text(d + "/ran/preview/frame_0001.png"));
    fs::remove(d + "/o/preview.mp4");
    r = run("render " + d + "/o --threads 1 -q");
    ASSERT_EQ(r.code, 0) << r.err;
    expect_same_previews(d + "/o", d + "/ran", 3);
    ASSERT_TRUE(fs::exists(d + "/o/preview.mp4"));
    // One frame at another size: no movie of mixed sizes, the old one stays, and it says why.
    const std::string movie = test::read_text(d + "/o/preview.mp4");
    r = run("render " + d + "/o --frames 1 --set output.preview.width=64");
    ASSERT_EQ(r.code, 0) << r.err;
    EXPECT_NE(r.err.find("preview.mp4 not made: " + d + "/o/preview/frame_0001.png is 64x54, frame 0 is 96x54"), std::string::npos) << r.err;
    EXPECT_EQ(test::read_text(d + "/o/preview.mp4"), movie);
}

TEST(RenderCli, RenderReproducesRunsWithObjSurfacesAndWithParticlesOnly) {
    // The last: particles drawn from an OpenVDB Points cache (output.particle_format "vdb").
    int variant = 0;
    for (const std::string& set : {std::string("output.surface.format=obj"), std::string("output.surface.enabled=false"),
                                   std::string("output.surface.enabled=false --set output.particle_format=vdb")}) {
        const std::string d = test::temp_dir("render_cli_variant" + std::to_string(variant++));
        test::write_text(d + "/s.json", kScene);
        Result r = run("run " + d + "/s.json --out " + d + "/o --set " + set + " --set output.preview.movie=false -q");
        ASSERT_EQ(r.code, 0) << r.err;
        EXPECT_FALSE(fs::exists(d + "/o/preview.mp4"));
        fs::copy(d + "/o", d + "/ran", fs::copy_options::recursive);
        fs::remove_all(d + "/o/preview");
        r = run("render " + d + "/o -q");
        ASSERT_EQ(r.code, 0) << r.err;
        expect_same_previews(d + "/o", d + "/ran", 3);
    }
}

TEST(RenderCli, RigidBodiesAreDrawnWhereTheyAreAndRenderPlacesThemFromBodiesCsv) {
    const std::string d = test::temp_dir("render_cli_bodies");
    test::write_text(d + "/s.json", R"({"name": "bodies", "domain": {"min": [0,0,0], "max": [0.4,0.4,0.4], "resolution": 16},
      "liquids": [{"shape": "box", "min": [0, 0, 0], "max": [0.4, 0.15, 0.4]}],
      "obstacles": [{"shape": "box", "min": [0.15, 0.3, 0.15], "max": [0.25, 0.35, 0.25], "motion": {"type": "rigid", "density": 500,
                     "angular_velocity": [90, 0, 0]}}],
      "output": {"frames": 3, "vdb": false, "preview": {"width": 96, "height": 54, "movie": false}}})");
    Result r = run("run " + d + "/s.json --out " + d + "/o -q");
    ASSERT_EQ(r.code, 0) << r.err;
    // The body falls: its frames differ from frame 0 (drawn where it is, not where it started).
    EXPECT_NE(test::read_text(d + "/o/preview/frame_0000.png"), test::read_text(d + "/o/preview/frame_0003.png"));
    fs::copy(d + "/o", d + "/ran", fs::copy_options::recursive);
    fs::remove_all(d + "/o/preview");
    r = run("render " + d + "/o -q");
    ASSERT_EQ(r.code, 0) << r.err;
    expect_same_previews(d + "/o", d + "/ran", 3);
    // Without bodies.csv it cannot place them.
    fs::remove(d + "/o/bodies.csv");
    r = run("render " + d + "/o -q");
    EXPECT_EQ(r.code, 2);
    EXPECT_NE(r.err.find(d + "/o/bodies.csv"), std::string::npos) << r.err;
}

TEST(RenderCli, BadInputIsExitTwoWithTheFileNamed) {
    const std::string d = test::temp_dir("render_cli_bad");
    Result r = run("render " + d + "/none -q");
    EXPECT_EQ(r.code, 2);
    EXPECT_NE(r.err.find(d + "/none"), std::string::npos) << r.err;
    test::write_text(d + "/s.json", kScene);
    r = run("run " + d + "/s.json --out " + d + "/o --set output.preview.enabled=false -q");
    ASSERT_EQ(r.code, 0) << r.err;
    EXPECT_FALSE(fs::exists(d + "/o/preview"));
    r = run("render " + d + "/o --set solver.cfl=1 -q");
    EXPECT_EQ(r.code, 2);
    EXPECT_NE(r.err.find("output.preview.*"), std::string::npos) << r.err;
    r = run("render " + d + "/o --set output.preview.width=3 -q");
    EXPECT_EQ(r.code, 2);
    EXPECT_NE(r.err.find("/output/preview/width"), std::string::npos) << r.err;
    r = run("render " + d + "/o --frames 2:9 -q");
    EXPECT_EQ(r.code, 2);
    // A frame with neither surface nor particles is named; the others are still rendered.
    fs::remove(d + "/o/surface/frame_0002.ply");
    fs::remove(d + "/o/particles/frame_0002.ply");
    r = run("render " + d + "/o -q");
    EXPECT_EQ(r.code, 2);
    EXPECT_NE(r.err.find("frame_0002.ply"), std::string::npos) << r.err;
    EXPECT_TRUE(fs::exists(d + "/o/preview/frame_0003.png"));
    EXPECT_FALSE(fs::exists(d + "/o/preview/frame_0002.png"));
}

TEST(RenderCli, WithoutFfmpegTheRunWarnsOnceAndKeepsThePngs) {
    const std::string d = test::temp_dir("render_cli_noffmpeg");
    test::write_text(d + "/s.json", kScene);
    // With ffmpeg on PATH the run makes its movie (so this machine has one) ...
    const Result r = test::run_flipsim("run " + d + "/s.json --out " + d + "/o --frames 1 -q");
    ASSERT_EQ(r.code, 0) << r.err;
    ASSERT_TRUE(fs::exists(d + "/o/preview.mp4"));
    // ... and with a PATH without it (the binary is called by its full path) it warns.
    const int status = std::system(("env PATH=" + d + " " + std::string(FLIPSIM_BIN) + " run " + d + "/s.json --out " + d +
                                    "/o --frames 1 -q 2>" + d + "/err.txt").c_str());
    EXPECT_EQ(WEXITSTATUS(status), 0);
    const std::string err = test::read_text(d + "/err.txt");
    EXPECT_NE(err.find("warning: ffmpeg not found"), std::string::npos) << err;
    EXPECT_EQ(err.find("warning", err.find("warning") + 1), std::string::npos) << "one warning: " << err;
    EXPECT_TRUE(fs::exists(d + "/o/preview/frame_0001.png"));
    EXPECT_FALSE(fs::exists(d + "/o/preview.mp4"));
}

TEST(FigureCli, SmallBlendGivesFourColumnsAndItsRowsAndBadInputIsExitTwo) {
    const std::string d = test::temp_dir("figure_cli");
    test::write_text(d + "/s.json", R"({"name": "tiny", "domain": {"resolution": 12},
      "liquids": [{"shape": "sphere", "center": [0.5, 0.6, 0.5], "radius": 0.2}],
      "output": {"fps": 30, "preview": {"width": 80, "height": 48}}})");
    Result r = run("figure bunny-blend --scene " + d + "/s.json --times 0,0.5 --samples 1 --out " + d + "/f -q");
    ASSERT_EQ(r.code, 0) << r.err;
    int w = 0, h = 0;
    ASSERT_TRUE(render::png_size(d + "/f/figure1.png", w, h));
    EXPECT_GT(w, 4 * 80);
    EXPECT_GT(h, 2 * 48);
    for (const char* ratio : {"0.0", "0.3", "0.6", "1.0"})
        for (const char* frame : {"0000", "0015"})
            EXPECT_TRUE(fs::exists(d + "/f/panels/flip_ratio_" + std::string(ratio) + "_frame_" + frame + ".png")) << ratio << " " << frame;
    // After the splash the blends differ: PIC's and FLIP's panels are not the same picture,
    // while at t = 0 all four are.
    EXPECT_TRUE(test::read_text(d + "/f/panels/flip_ratio_0.0_frame_0015.png") != test::read_text(d + "/f/panels/flip_ratio_1.0_frame_0015.png"));
    EXPECT_TRUE(test::read_text(d + "/f/panels/flip_ratio_0.0_frame_0000.png") == test::read_text(d + "/f/panels/flip_ratio_1.0_frame_0000.png"));
    // The four runs were a sweep over solver.flip_ratio in f/runs, which keeps the frames drawn.
    EXPECT_EQ(test::read_text(d + "/f/runs/manifest.csv"), "run,solver.flip_ratio,status,exit_code\nflip_ratio=0.0,0.0,done,\n"
                                                          "flip_ratio=0.3,0.3,done,\nflip_ratio=0.6,0.6,done,\nflip_ratio=1.0,1.0,done,\n");
    EXPECT_TRUE(fs::exists(d + "/f/runs/flip_ratio=0.3/particles/frame_0015.ply"));
    EXPECT_FALSE(fs::exists(d + "/f/runs/flip_ratio=0.3/particles/frame_0014.ply"));
    r = run("figure bunny-splash --out " + d + "/g -q");
    EXPECT_EQ(r.code, 2);
    EXPECT_NE(r.err.find("unknown figure 'bunny-splash'; expected bunny-blend"), std::string::npos) << r.err;
    r = run("figure bunny-blend --scene " + d + "/s.json --times=-1 --out " + d + "/g -q");
    EXPECT_EQ(r.code, 2);
    EXPECT_NE(r.err.find("--times"), std::string::npos) << r.err;
    r = run("figure bunny-blend --scene " + d + "/none.json --out " + d + "/g -q");
    EXPECT_EQ(r.code, 2);
    EXPECT_NE(r.err.find(d + "/none.json"), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(d + "/g"));
}

TEST(PlotCli, KnownStatsGiveEveryPlotAtItsSize) {
    const std::string d = test::temp_dir("plot_cli");
    // A stats.csv with the run's columns: a volume that drifts, energy that decays.
    std::string csv = io::StatsCsv::header();
    const size_t columns = size_t(std::count(csv.begin(), csv.end(), ',')) + 1;
    for (int f = 0; f <= 20; ++f) {
        std::string row = std::to_string(f) + "," + std::to_string(f / 30.0);
        for (size_t c = 2; c < columns; ++c) row += "," + std::to_string(1.0 + 0.01 * f + 0.1 * double(c));
        csv += row + "\n";
    }
    test::write_text(d + "/stats.csv", csv);
    Result r = run("plot " + d + " -q");
    ASSERT_EQ(r.code, 0) << r.err;
    for (const char* name : {"volume", "kinetic_energy", "max_speed", "max_divergence", "pressure_iterations", "stage_times"}) {
        int w = 0, h = 0;
        ASSERT_TRUE(render::png_size(d + "/plots/" + name + ".png", w, h)) << name;
        EXPECT_EQ(w, 1000) << name;
        EXPECT_EQ(h, 600) << name;
    }
    r = run("plot " + d + " --width 640 --height 400 -q");
    ASSERT_EQ(r.code, 0) << r.err;
    int w = 0, h = 0;
    ASSERT_TRUE(render::png_size(d + "/plots/volume.png", w, h));
    EXPECT_EQ(w, 640);
    EXPECT_EQ(h, 400);
    for (const auto& e : fs::directory_iterator(d + "/plots")) EXPECT_EQ(e.path().extension(), ".png") << e.path();
}

TEST(PlotCli, MalformedOrMissingStatsAreExitTwoNamingFileAndLine) {
    const std::string d = test::temp_dir("plot_cli_bad");
    Result r = run("plot " + d + " -q");
    EXPECT_EQ(r.code, 2);
    EXPECT_NE(r.err.find(d + "/stats.csv"), std::string::npos) << r.err;
    const std::string header = io::StatsCsv::header();
    const size_t columns = size_t(std::count(header.begin(), header.end(), ',')) + 1;
    std::string good;
    for (size_t c = 0; c < columns; ++c) good += (c ? ",1" : "0");
    test::write_text(d + "/stats.csv", header + good + "\n" + good.substr(0, good.size() - 2) + "\n");
    r = run("plot " + d + " -q");
    EXPECT_EQ(r.code, 2);
    EXPECT_NE(r.err.find(d + "/stats.csv:3: expected " + std::to_string(columns)), std::string::npos) << r.err;
    test::write_text(d + "/stats.csv", header + good + "\n" + good + "\n" + "0,abc" + good.substr(3) + "\n");
    r = run("plot " + d + " -q");
    EXPECT_EQ(r.code, 2);
    EXPECT_NE(r.err.find("stats.csv:4: column 'time': expected a number, got 'abc'"), std::string::npos) << r.err;
    test::write_text(d + "/stats.csv", "frame,time\n0,0\n");
    r = run("plot " + d + " -q");
    EXPECT_EQ(r.code, 2);
    EXPECT_NE(r.err.find("stats.csv:1: missing column 'liquid_volume'"), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(d + "/plots/volume.png"));
}
