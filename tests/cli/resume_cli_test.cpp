// Checkpoint and resume through the real binary: a run stopped at any point (an earlier
// checkpoint, SIGINT, SIGTERM, SIGKILL mid-frame) and resumed writes every later frame byte
// for byte as the uninterrupted run; a checkpoint of another scene or version is refused.
#include <gtest/gtest.h>

#include <algorithm>
#include <sstream>

#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <thread>

#include "../test_util.h"
#include "io/ply.h"
#include "io/output.h"
#include "io/vtk.h"
#include "surface/mesh_file.h"

namespace fs = std::filesystem;
using namespace flipsim;

extern char** environ;

namespace {

using Result = test::CliResult;
Result run(const std::string& args) { return test::run_flipsim(args); }

// 24³ so that a frame takes long enough (tens of ms) to be caught in the middle.
const char* kScene = R"({"name": "resume", "domain": {"resolution": 24},
  "liquids": [{"shape": "box", "min": [0, 0, 0], "max": [0.45, 0.7, 1]}],
  "obstacles": [{"shape": "sphere", "center": [0.7, 0.2, 0.5], "radius": 0.12}],
  "output": {"frames": 10, "checkpoint_every": 3, "vdb": false, "surface": {"enabled": false},
             "preview": {"enabled": false}}})";

/// flipsim started in the background (through sh, which execs it, so the pid is flipsim's).
pid_t spawn(const std::string& args, const std::string& errfile) {
    const std::string cmd = "exec " + std::string(FLIPSIM_BIN) + " " + args + " >/dev/null 2>" + errfile;
    const char* argv[] = {"/bin/sh", "-c", cmd.c_str(), nullptr};
    pid_t pid = 0;
    EXPECT_EQ(posix_spawn(&pid, "/bin/sh", nullptr, nullptr, const_cast<char**>(argv), environ), 0);
    return pid;
}

bool wait_for(const std::string& path, double seconds) {
    const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
    while (std::chrono::steady_clock::now() < end) {
        if (fs::exists(path)) return true;
        std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
    return false;
}

void expect_same_frames(const std::string& a, const std::string& b, int frames) {
    for (int f = 0; f <= frames; ++f) {
        const std::string n = "/" + io::particle_frame_name(f);
        ASSERT_TRUE(fs::exists(b + n)) << n;
        EXPECT_TRUE(test::read_text(a + n) == test::read_text(b + n)) << n << " differs";
    }
}

/// The uninterrupted run every test compares with (2 threads).
std::string reference(const std::string& d) {
    test::write_text(d + "/s.json", kScene);
    const Result r = run("run " + d + "/s.json --out " + d + "/whole --threads 2 -q");
    EXPECT_EQ(r.code, 0) << r.err;
    return d + "/whole";
}

}  // namespace

TEST(ResumeCli, FromAnEarlierCheckpointAtAnotherThreadCountTheFramesAreTheSame) {
    const std::string d = test::temp_dir("resume_earlier");
    const std::string whole = reference(d);
    // Stopped after frame 7: checkpoints 6 and 7 are there; the newest is dropped, as if it never got written.
    Result r = run("run " + d + "/s.json --out " + d + "/o --frames 7 -q");
    ASSERT_EQ(r.code, 0) << r.err;
    EXPECT_TRUE(fs::exists(d + "/o/checkpoint/frame_0006.ckpt"));
    EXPECT_FALSE(fs::exists(d + "/o/checkpoint/frame_0003.ckpt")) << "only the last two are kept";
    fs::remove(d + "/o/checkpoint/frame_0007.ckpt");
    r = run("run --resume " + d + "/o --frames 10 --threads 1 -q");
    ASSERT_EQ(r.code, 0) << r.err;
    expect_same_frames(whole, d + "/o", 10);
    // stats.csv has one row per frame, those before the checkpoint kept.
    const std::string csv = test::read_text(d + "/o/stats.csv");
    EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 12);
}

TEST(ResumeCli, SigintOrSigtermStopsWithinASubstepExitsThreeAndResumes) {
    for (const int sig : {SIGINT, SIGTERM}) {
        const std::string d = test::temp_dir("resume_signal_" + std::to_string(sig));
        const std::string whole = reference(d);
        const pid_t pid = spawn("run " + d + "/s.json --out " + d + "/o", d + "/err.txt");
        ASSERT_TRUE(wait_for(d + "/o/particles/frame_0004.ply", 60));
        kill(pid, sig);
        int status = 0;
        waitpid(pid, &status, 0);
        ASSERT_TRUE(WIFEXITED(status));
        EXPECT_EQ(WEXITSTATUS(status), 3);
        const std::string err = test::read_text(d + "/err.txt");
        EXPECT_NE(err.find("flipsim run --resume " + d + "/o"), std::string::npos) << err;
        EXPECT_FALSE(fs::exists(d + "/o/particles/frame_0010.ply")) << "stopped early";
        const Result r = run("run --resume " + d + "/o -q");
        ASSERT_EQ(r.code, 0) << r.err;
        expect_same_frames(whole, d + "/o", 10);
    }
}

TEST(ResumeCli, SigkillMidFrameLeavesOnlyCompleteFilesAndResumes) {
    const std::string d = test::temp_dir("resume_kill");
    const std::string whole = reference(d);
    const pid_t pid = spawn("run " + d + "/s.json --out " + d + "/o", d + "/err.txt");
    ASSERT_TRUE(wait_for(d + "/o/particles/frame_0005.ply", 60));
    std::this_thread::sleep_for(std::chrono::milliseconds(15));  // into frame 6's simulation
    kill(pid, SIGKILL);
    waitpid(pid, nullptr, 0);
    // Every file with its final name is whole: the frames written are the reference's own.
    for (int f = 0; f <= 10; ++f) {
        const std::string n = "/" + io::particle_frame_name(f);
        if (fs::exists(d + "/o" + n)) {
            EXPECT_TRUE(test::read_text(d + "/o" + n) == test::read_text(whole + n)) << n;
        }
    }
    const Result r = run("run --resume " + d + "/o -q");
    ASSERT_EQ(r.code, 0) << r.err;
    expect_same_frames(whole, d + "/o", 10);
}

TEST(ResumeCli, AnotherSceneABrokenCheckpointOrBadFlagsAreRefused) {
    const std::string d = test::temp_dir("resume_bad");
    test::write_text(d + "/s.json", kScene);
    Result r = run("run " + d + "/s.json --out " + d + "/o --frames 6 -q");
    ASSERT_EQ(r.code, 0) << r.err;
    const std::string scene = test::read_text(d + "/o/scene.json");
    // Another scene: a changed flip_ratio.
    std::string other = scene;
    const size_t at = other.find("\"flip_ratio\": 0.95");
    ASSERT_NE(at, std::string::npos);
    other.replace(at, 18, "\"flip_ratio\": 0.5");
    test::write_text(d + "/o/scene.json", other);
    r = run("run --resume " + d + "/o -q");
    EXPECT_EQ(r.code, 2);
    EXPECT_NE(r.err.find("written for another scene"), std::string::npos) << r.err;
    test::write_text(d + "/o/scene.json", scene);
    // The newest checkpoint altered: the older one is used, with a warning.
    std::string ck = test::read_text(d + "/o/checkpoint/frame_0006.ckpt");
    ck[ck.size() / 2] ^= 1;
    test::write_text(d + "/o/checkpoint/frame_0006.ckpt", ck);
    r = run("run --resume " + d + "/o --frames 8");
    EXPECT_EQ(r.code, 0) << r.err;
    EXPECT_NE(r.err.find("checksum does not match"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("frames 3 to 8"), std::string::npos) << r.err;
    // Another format version, alone: refused with the version named.
    for (const auto& e : fs::directory_iterator(d + "/o/checkpoint")) fs::remove(e.path());
    r = run("run --resume " + d + "/o -q");
    EXPECT_EQ(r.code, 2);
    EXPECT_NE(r.err.find("no checkpoint to resume from"), std::string::npos) << r.err;
    r = run("run " + d + "/s.json --out " + d + "/o --frames 3 -q");
    ASSERT_EQ(r.code, 0) << r.err;
    ck = test::read_text(d + "/o/checkpoint/frame_0003.ckpt");
    ck[19] = char(99);  // the version right after the magic line
    test::write_text(d + "/o/checkpoint/frame_0003.ckpt", ck);
    r = run("run --resume " + d + "/o -q");
    EXPECT_EQ(r.code, 2);
    EXPECT_NE(r.err.find("checkpoint format version 99"), std::string::npos) << r.err;
    r = run("run " + d + "/s.json --resume " + d + "/o -q");
    EXPECT_EQ(r.code, 2);
    EXPECT_NE(r.err.find("--resume"), std::string::npos) << r.err;
    r = run("run --resume " + d + "/none -q");
    EXPECT_EQ(r.code, 2);
}

TEST(ResumeCli, AGuardStopsTheRunWithExitOneAndItsCheckpointResumesWithAnotherPolicy) {
    const std::string d = test::temp_dir("resume_guard");
    // A ball of water thrown down at 60 m/s: too fast for 3 substeps a frame.
    test::write_text(d + "/s.json", R"({"name": "fast", "domain": {"resolution": 16},
      "liquids": [{"shape": "box", "min": [0, 0, 0], "max": [0.45, 0.3, 1]},
                  {"shape": "sphere", "center": [0.7, 0.7, 0.5], "radius": 0.1, "velocity": [0, -60, 0]}],
      "solver": {"max_substeps": 3},
      "output": {"frames": 3, "vdb": false, "preview": {"enabled": false}}})");
    Result r = run("run " + d + "/s.json --out " + d + "/o -q");
    EXPECT_EQ(r.code, 1);
    EXPECT_NE(r.err.find("frame 1, substep 1, stage cfl: particles at up to 60 m/s"), std::string::npos) << r.err;
    EXPECT_EQ(r.err.find("internal error"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("frame 0, the last good one, is checkpointed"), std::string::npos) << r.err;
    ASSERT_TRUE(fs::exists(d + "/o/checkpoint/frame_0000.ckpt"));
    // The answer: clamp them, and go on from the checkpoint.
    std::string scene = test::read_text(d + "/o/scene.json");
    const size_t at = scene.find("\"runaway\": \"stop\"");
    ASSERT_NE(at, std::string::npos);
    scene.replace(at, 17, "\"runaway\": \"clamp\"");
    test::write_text(d + "/o/scene.json", scene);
    r = run("run --resume " + d + "/o -q");
    ASSERT_EQ(r.code, 0) << r.err;
    const std::string csv = test::read_text(d + "/o/stats.csv");
    const std::string row1 = csv.substr(csv.find("\n1,") + 1, csv.find('\n', csv.find("\n1,") + 1) - csv.find("\n1,") - 1);
    // The runaway_particles column, found by name (columns are added after it).
    auto fields = [](const std::string& line) {
        std::vector<std::string> f;
        std::stringstream ss(line);
        for (std::string x; std::getline(ss, x, ',');) f.push_back(x);
        return f;
    };
    const std::vector<std::string> names = fields(csv.substr(0, csv.find('\n'))), values = fields(row1);
    const size_t col = size_t(std::find(names.begin(), names.end(), "runaway_particles") - names.begin());
    ASSERT_LT(col, values.size());
    EXPECT_NE(values[col], "0") << "frame 1 clamped particles: " << row1;
}

// Frame 1's copy leaves its velocities in frame 1's particle file (no surface, VDB or
// preview reads them); the guard that stops frame 2 checkpoints frame 1 with them read back,
// and the run resumed from it is the one resumed from a checkpoint that kept them all along (a
// run of 1 frame with a surface, which reads them), bit for bit.
TEST(ResumeCli, AGuardAfterAFrameWhoseCopyLeftItsVelocitiesInItsFileResumesBitForBit) {
    const std::string d = test::temp_dir("resume_guard_velocities");
    // Gravity at 60 m/s² takes the falling ball past what 3 substeps a frame allow in frame 2.
    test::write_text(d + "/s.json", R"({"name": "fast", "domain": {"resolution": 16}, "gravity": [0, -60, 0],
      "liquids": [{"shape": "box", "min": [0, 0, 0], "max": [0.45, 0.3, 1]},
                  {"shape": "sphere", "center": [0.7, 0.8, 0.5], "radius": 0.1, "velocity": [0, -10, 0]}],
      "solver": {"max_substeps": 3},
      "output": {"frames": 6, "vdb": false, "surface": {"enabled": false}, "preview": {"enabled": false}}})");
    Result r = run("run " + d + "/s.json --out " + d + "/o -q");
    ASSERT_EQ(r.code, 1) << r.err;
    ASSERT_NE(r.err.find("frame 1, the last good one, is checkpointed"), std::string::npos) << r.err;
    // The reference builds a surface without a VDB, whose vertex velocities are the particles':
    // its copy keeps them, so its checkpoint is the simulation's own.
    r = run("run " + d + "/s.json --out " + d + "/ref --frames 1 -q --set output.surface.enabled=true");
    ASSERT_EQ(r.code, 0) << r.err;
    for (const char* o : {"/o", "/ref"}) {
        std::string scene = test::read_text(d + o + "/scene.json");
        const size_t at = scene.find("\"runaway\": \"stop\"");
        ASSERT_NE(at, std::string::npos);
        scene.replace(at, 17, "\"runaway\": \"clamp\"");
        test::write_text(d + o + "/scene.json", scene);
        r = run("run --resume " + d + o + " --frames 6 -q");
        ASSERT_EQ(r.code, 0) << r.err;
    }
    expect_same_frames(d + "/ref", d + "/o", 6);
}

TEST(ResumeCli, AFullDiskStopsTheRunNamingTheFileAndItResumesOnceThereIsRoom) {
    const std::string d = test::temp_dir("resume_full");
    const std::string whole = reference(d);
    // Frames 0 to 4 (checkpoints at 3 and 4), then on to 10 with frame 6's particle file on a
    // full disk: its temporary file is /dev/full, which fails every write with ENOSPC.
    Result r = run("run " + d + "/s.json --out " + d + "/o --frames 4 -q");
    ASSERT_EQ(r.code, 0) << r.err;
    fs::create_symlink("/dev/full", d + "/o/" + io::particle_frame_name(6) + ".tmp");
    r = run("run --resume " + d + "/o --frames 10 -q");
    EXPECT_EQ(r.code, 1);
    EXPECT_NE(r.err.find("cannot write '" + d + "/o/" + io::particle_frame_name(6) + "': No space left on device"),
              std::string::npos) << r.err;
    EXPECT_NE(r.err.find("frames up to 5 are complete; frame 4 is the newest checkpoint"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("flipsim run --resume " + d + "/o"), std::string::npos) << r.err;
    EXPECT_EQ(r.err.find("internal error"), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(d + "/o/" + io::particle_frame_name(6)));
    EXPECT_FALSE(fs::exists(fs::symlink_status(d + "/o/" + io::particle_frame_name(6) + ".tmp")));
    // A file size limit (ulimit -f, in 512-byte blocks for sh) fails a write the same way.
    const int status = std::system(("ulimit -f 20; exec " + std::string(FLIPSIM_BIN) + " run " + d + "/s.json --out " + d +
                                    "/limited -q 2>" + d + "/limited.err").c_str());
    EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 1) << status;
    const std::string err = test::read_text(d + "/limited.err");
    EXPECT_NE(err.find("File too large"), std::string::npos) << err;
    EXPECT_NE(err.find("no checkpoint was written yet, so make room and run again"), std::string::npos) << err;
    // With room again, the resumed run writes every frame as the uninterrupted one.
    r = run("run --resume " + d + "/o -q");
    ASSERT_EQ(r.code, 0) << r.err;
    expect_same_frames(whole, d + "/o", 10);
}

// A folder that stops being writable mid-run (the particles folder replaced by a file, as root
// ignores permissions): the background writer's failure stops the run with exit 1, naming the
// file and the reason. A resume into such a folder is refused up front (exit 2), naming it.
TEST(ResumeCli, AFolderThatBecomesUnwritableStopsTheRunNamingTheFile) {
    const std::string d = test::temp_dir("resume_unwritable");
    test::write_text(d + "/s.json", kScene);
    // Mid-run: wait for frame 2's particles, then pull the folder away under the run.
    const std::string cmd = std::string(FLIPSIM_BIN) + " run " + d + "/s.json --set output.checkpoint_every=1 --out " + d + "/m --frames 400 -q 2>" + d +
                            "/m.err; echo $? >" + d + "/m.rc";
    ASSERT_EQ(std::system(("(" + cmd + ") &").c_str()), 0);
    const auto t0 = std::chrono::steady_clock::now();
    auto waited = [&] { return std::chrono::steady_clock::now() - t0 > std::chrono::seconds(120); };
    while (!fs::exists(d + "/m/" + io::particle_frame_name(2)) && !waited())
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
    std::error_code ec;
    fs::rename(d + "/m/particles", d + "/m/particles_gone", ec);
    ASSERT_FALSE(ec) << ec.message();
    test::write_text(d + "/m/particles", "not a folder\n");
    while (!fs::exists(d + "/m.rc") && !waited()) std::this_thread::sleep_for(std::chrono::milliseconds(20));
    std::this_thread::sleep_for(std::chrono::milliseconds(50));  // the echo's write
    ASSERT_TRUE(fs::exists(d + "/m.rc")) << "the run did not stop";
    EXPECT_EQ(test::read_text(d + "/m.rc"), "1\n");
    const std::string err = test::read_text(d + "/m.err");
    // "cannot write '.../particles/frame_N.ply': Not a directory" (or, if the folder went while
    // a file was open in it, "cannot rename '...tmp' to '.../frame_N.ply': Not a directory"; or,
    // if a checkpoint read its frame's velocities back between the folder's going and the file's
    // coming, "cannot read '.../frame_N.ply': No such file or directory", or, reading them back
    // once the file stood in its place, "cannot read back frame N's velocities for its checkpoint:
    // .../frame_N.ply: cannot open PLY file: Not a directory").
    EXPECT_EQ(err.find("flipsim: cannot "), 0u) << err;
    EXPECT_NE(err.find(d + "/m/particles/frame_"), std::string::npos) << err;
    const bool named_why = err.find(".ply': Not a directory") != std::string::npos ||
                           err.find(".ply': No such file or directory") != std::string::npos ||
                           err.find(".ply: cannot open PLY file: Not a directory") != std::string::npos ||
                           err.find(".ply: cannot open PLY file: No such file or directory") != std::string::npos;
    EXPECT_TRUE(named_why) << err;
    EXPECT_NE(err.find("flipsim run --resume " + d + "/m"), std::string::npos) << err;
    EXPECT_EQ(err.find("internal error"), std::string::npos) << err;

    // Resuming into it: refused before anything runs.
    const Result r = run("run --resume " + d + "/m --frames 410 -q");
    EXPECT_EQ(r.code, 2) << r.err;
    EXPECT_NE(r.err.find(d + "/m/particles: cannot use as output folder: it exists and is not a folder"),
              std::string::npos) << r.err;
}

TEST(ResumeCli, AnApicRunResumesBitForBitWithItsAffineVelocities) {
    // The affine channels travel in the checkpoint (format version 2): the particle caches,
    // which hold them here, are the same bytes after a resume.
    const std::string d = test::temp_dir("resume_apic");
    const std::string scene = std::string(FLIPSIM_SOURCE_DIR) + "/scenes/rotating_sphere.json";
    const std::string opts = " -q --set domain.resolution=16 --set output.checkpoint_every=3 --set output.vdb=false"
                             " --set output.surface.enabled=false --set output.preview.enabled=false"
                             " --set 'output.particle_attributes=[\"affine\"]'";
    ASSERT_EQ(run("run " + scene + opts + " --frames 6 --out " + d + "/whole").code, 0);
    Result r = run("run " + scene + opts + " --frames 4 --out " + d + "/o");
    ASSERT_EQ(r.code, 0) << r.err;
    fs::remove(d + "/o/checkpoint/frame_0004.ckpt");  // resume from frame 3
    r = run("run --resume " + d + "/o --frames 6 --threads 1 -q");
    ASSERT_EQ(r.code, 0) << r.err;
    expect_same_frames(d + "/whole", d + "/o", 6);
    EXPECT_TRUE(io::read_particles_ply(d + "/o/particles/frame_0006.ply").affine_enabled());
}

TEST(ResumeCli, ARunWithSourcesSinksAndAttributesResumesBitForBit) {
    // Sources, a sink, an inflow side, forces, colour diffusion and every attribute: the
    // particle caches (which hold the attributes) and the VTK files are the same bytes after a
    // resume at another thread count (checkpoint version 3 carries the attributes and the next id).
    const std::string d = test::temp_dir("resume_sources");
    const std::string scene = std::string(FLIPSIM_SOURCE_DIR) + "/scenes/fountain.json";
    const std::string opts = " -q --set domain.resolution=20 --set output.checkpoint_every=3 --set output.vdb=false"
                             " --set output.surface.enabled=false --set output.preview.enabled=false --set output.vtk=true"
                             " --set solver.color_diffusion=0.001"
                             " --set 'output.particle_attributes=[\"age\",\"source\",\"id\",\"color\"]'"
                             " --set 'forces=[{\"type\":\"vortex\",\"center\":[0.5,0,0.5],\"strength\":1}]'";
    ASSERT_EQ(run("run " + scene + opts + " --frames 8 --threads 2 --out " + d + "/whole").code, 0);
    Result r = run("run " + scene + opts + " --frames 5 --out " + d + "/o");
    ASSERT_EQ(r.code, 0) << r.err;
    fs::remove(d + "/o/checkpoint/frame_0005.ckpt");  // resume from frame 3
    r = run("run --resume " + d + "/o --frames 8 --threads 1 -q");
    ASSERT_EQ(r.code, 0) << r.err;
    expect_same_frames(d + "/whole", d + "/o", 8);
    for (int f = 0; f <= 8; ++f) {
        const std::string n = "/" + io::vtk_frame_name("particles", f);
        EXPECT_TRUE(test::read_text(d + "/whole" + n) == test::read_text(d + "/o" + n)) << n << " differs";
    }
    EXPECT_EQ(test::read_text(d + "/whole/vtk/particles.pvd"), test::read_text(d + "/o/vtk/particles.pvd"));
    const Particles p = io::read_particles_ply(d + "/o/particles/frame_0008.ply");
    EXPECT_EQ(p.attributes(), uint32_t(kAttrAge | kAttrSource | kAttrId | kAttrColor));
    const std::string csv = test::read_text(d + "/o/stats.csv");
    EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 10);
}

TEST(ResumeCli, ARunWithRigidBodiesResumesBitForBitAndKeepsBodiesCsv) {
    // The bodies' state and bodies.csv travel in the checkpoint (format version 4).
    const std::string d = test::temp_dir("resume_bodies");
    test::write_text(d + "/s.json", R"({"name": "bodies", "domain": {"min": [0,0,0], "max": [0.4,0.4,0.4], "resolution": 20},
      "liquids": [{"shape": "box", "min": [0, 0, 0], "max": [0.4, 0.2, 0.4]}],
      "obstacles": [{"shape": "sphere", "center": [0.2, 0.28, 0.2], "radius": 0.05, "motion": {"type": "rigid", "density": 500}},
                    {"shape": "box", "min": [0.05, 0.22, 0.05], "max": [0.15, 0.26, 0.15], "motion": {"type": "rigid", "density": 800, "angular_velocity": [0, 30, 0]}}],
      "output": {"frames": 6, "checkpoint_every": 3, "vdb": false, "surface": {"enabled": false}, "preview": {"enabled": false}}})");
    ASSERT_EQ(run("run " + d + "/s.json --out " + d + "/whole -q").code, 0);
    Result r = run("run " + d + "/s.json --out " + d + "/o --frames 4 -q");
    ASSERT_EQ(r.code, 0) << r.err;
    fs::remove(d + "/o/checkpoint/frame_0004.ckpt");  // resume from frame 3
    r = run("run --resume " + d + "/o --frames 6 --threads 1 -q");
    ASSERT_EQ(r.code, 0) << r.err;
    expect_same_frames(d + "/whole", d + "/o", 6);
    const std::string csv = test::read_text(d + "/o/bodies.csv");
    EXPECT_EQ(csv, test::read_text(d + "/whole/bodies.csv"));
    EXPECT_EQ(csv.substr(0, csv.find('\n')), "frame,time,body,x,y,z,qw,qx,qy,qz,vx,vy,vz,wx,wy,wz");
    EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 1 + 7 * 2);  // frames 0-6, two bodies
}

TEST(ResumeCli, ANarrowBandRunResumesBitForBitAndMeshRebuildsItsSurfaces) {
    // The band's cells and the velocity the grid carries travel in the checkpoint (format
    // version 5); `flipsim mesh` takes the deep liquid from the tracked surface the VDB holds, so
    // it rebuilds the run's meshes byte for byte (and they have no inner surface at the band).
    const std::string d = test::temp_dir("resume_band");
    test::write_text(d + "/s.json", kScene);
    const std::string opts = " -q --set solver.narrow_band.enabled=true --set output.surface.enabled=true --set output.vdb=true";
    ASSERT_EQ(run("run " + d + "/s.json --out " + d + "/whole --frames 8 --threads 2" + opts).code, 0);
    Result r = run("run " + d + "/s.json --out " + d + "/o --frames 4" + opts);
    ASSERT_EQ(r.code, 0) << r.err;
    fs::remove(d + "/o/checkpoint/frame_0004.ckpt");  // resume from frame 3
    r = run("run --resume " + d + "/o --frames 8 --threads 1 -q");
    ASSERT_EQ(r.code, 0) << r.err;
    expect_same_frames(d + "/whole", d + "/o", 8);
    const std::string first = test::read_text(d + "/whole/surface/frame_0000.ply");
    ASSERT_EQ(run("mesh " + d + "/whole --threads 1 -q --frames 0:2").code, 0);
    EXPECT_TRUE(test::read_text(d + "/whole/surface/frame_0000.ply") == first);
    // Fewer particles than the liquid holds without the band, yet the frame-0 surface is the
    // box's alone: only vertices on its faces (none inside, where the band ends).
    const auto p = io::read_particles_ply(d + "/whole/particles/frame_0000.ply");
    EXPECT_LT(p.size(), size_t(24 * 24 * 24 * 0.45 * 0.7 * 8 * 0.8));
    const surface::SurfaceMesh m = surface::read_mesh_ply(d + "/whole/surface/frame_0000.ply");
    size_t inside = 0;
    for (const auto& v : m.positions) inside += v[0] > 0.05 && v[0] < 0.4 && v[1] > 0.05 && v[1] < 0.65 && v[2] > 0.05 && v[2] < 0.95;
    EXPECT_GT(m.positions.size(), 1000u);
    EXPECT_EQ(inside, 0u) << "an inner surface where the band ends";
}
