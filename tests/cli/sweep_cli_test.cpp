// `flipsim sweep`: the runs of a 2 × 2 sweep are `flipsim run`'s byte for byte, an interrupted
// --run goes on where it stopped with the same bits, a failing run does not stop the others,
// bad input writes nothing, the Slurm script parses, --collect merges one row per run.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "../test_util.h"
#include "runner/sweep.h"

namespace fs = std::filesystem;
using namespace flipsim;

namespace {
using Result = test::CliResult;
Result run(const std::string& args) { return test::run_flipsim(args); }

// Small enough for a test, long enough (about a second a run) to be interrupted in one.
const char* kScene = R"({"domain": {"resolution": 22},
  "liquids": [{"shape": "box", "min": [0, 0, 0], "max": [0.4, 0.6, 1]}],
  "output": {"frames": 16, "vdb": false, "checkpoint_every": 4, "preview": {"enabled": false}}})";
const char* kVary = " --vary solver.flip_ratio=0.6,0.9 --vary solver.seed=1,2";
const std::vector<std::string> kRuns = {"flip_ratio=0.6,seed=1", "flip_ratio=0.6,seed=2", "flip_ratio=0.9,seed=1",
                                        "flip_ratio=0.9,seed=2"};

std::vector<std::string> lines(const std::string& path) {
    std::ifstream in(path);
    std::vector<std::string> out;
    for (std::string l; std::getline(in, l);) out.push_back(l);
    return out;
}

/// Every particle frame of run folder a equals b's, byte for byte.
void expect_same_particles(const std::string& a, const std::string& b, int frames) {
    for (int f = 0; f <= frames; ++f) {
        char n[32];
        std::snprintf(n, sizeof n, "/particles/frame_%04d.ply", f);
        ASSERT_TRUE(fs::exists(a + n)) << a + n;
        EXPECT_TRUE(test::read_text(a + n) == test::read_text(b + n)) << a + n << " differs from " << b + n;
    }
}
}  // namespace

TEST(SweepValues, SplitAtTopLevelCommasOnly) {
    EXPECT_EQ(sweep::split_top_level("0.6,0.9"), (std::vector<std::string>{"0.6", "0.9"}));
    EXPECT_EQ(sweep::split_top_level("[1,0,0],[2,0,0]"), (std::vector<std::string>{"[1,0,0]", "[2,0,0]"}));
    EXPECT_EQ(sweep::split_top_level(R"({"a":[1,2]},"x,y",flip)"), (std::vector<std::string>{R"({"a":[1,2]})", R"("x,y")", "flip"}));
    const sweep::Vary v = sweep::parse_vary("liquids.0.velocity=[1,0,0],[2,0,0]");
    EXPECT_EQ(v.key, "liquids.0.velocity");
    EXPECT_EQ(v.values.size(), 2u);
    EXPECT_THROW(sweep::parse_vary("solver.seed="), InputError);
    EXPECT_THROW(sweep::parse_vary("solver.seed"), InputError);
    EXPECT_THROW(sweep::parse_vary("solver.seed=1,,2"), InputError);
}

TEST(SweepCli, FourRunsAreFlipsimRunsByteForByteAndCollectGivesARowEach) {
    const std::string d = test::temp_dir("sweep_four");
    test::write_text(d + "/s.json", kScene);
    Result r = run("sweep " + d + "/s.json" + kVary + " --out " + d + "/sw -q");
    ASSERT_EQ(r.code, 0) << r.err;
    const std::vector<std::string> jobs = lines(d + "/sw/jobs.txt");
    ASSERT_EQ(jobs.size(), 4u);  // one command a line, nothing else
    for (const std::string& j : jobs) EXPECT_NE(j.find(" run "), std::string::npos) << j;
    std::vector<std::string> m = lines(d + "/sw/manifest.csv");
    ASSERT_EQ(m.size(), 5u);
    EXPECT_EQ(m[0], "run,solver.flip_ratio,solver.seed,status,exit_code");
    EXPECT_EQ(m[1], "\"flip_ratio=0.6,seed=1\",0.6,1,pending,");
    r = run("sweep " + d + "/s.json" + kVary + " --out " + d + "/sw --run --jobs 2");
    ASSERT_EQ(r.code, 0) << r.err;
    EXPECT_NE(r.err.find("[4/4]"), std::string::npos) << r.err;  // a line per finished run
    m = lines(d + "/sw/manifest.csv");
    for (size_t k = 1; k < m.size(); ++k) EXPECT_NE(m[k].find(",done,"), std::string::npos) << m[k];
    // The same settings by hand, at another thread count: the same bytes.
    for (const std::string& name : {kRuns[1], kRuns[2]}) {
        const std::string ratio = name.substr(11, 3), seed = name.substr(20);
        r = run("run " + d + "/s.json --set solver.flip_ratio=" + ratio + " --set solver.seed=" + seed + " --out " + d + "/by_hand --threads 1 -q");
        ASSERT_EQ(r.code, 0) << r.err;
        expect_same_particles(d + "/sw/" + name, d + "/by_hand", 16);
    }
    // A second --run has nothing left to do.
    r = run("sweep " + d + "/s.json" + kVary + " --out " + d + "/sw --run");
    EXPECT_EQ(r.code, 0) << r.err;
    EXPECT_NE(r.err.find("all 4 runs are done"), std::string::npos) << r.err;
    r = run("sweep --collect " + d + "/sw --plot");
    ASSERT_EQ(r.code, 0) << r.err;
    const std::vector<std::string> sum = lines(d + "/sw/summary.csv");
    ASSERT_EQ(sum.size(), 5u);
    EXPECT_EQ(sum[0].rfind("run,solver.flip_ratio,solver.seed,status,volume_drift,total_wall_seconds,frame,time,", 0), 0u) << sum[0];
    for (size_t k = 1; k < sum.size(); ++k) EXPECT_NE(sum[k].find(",done,"), std::string::npos) << sum[k];
    EXPECT_GT(fs::file_size(d + "/sw/plots/sweep_solver.flip_ratio.png"), 10000u);
    EXPECT_GT(fs::file_size(d + "/sw/plots/sweep_solver.seed.png"), 10000u);
}

TEST(SweepCli, AnInterruptedRunGoesOnWhereItStoppedWithTheSameBits) {
    const std::string d = test::temp_dir("sweep_interrupt");
    test::write_text(d + "/s.json", kScene);
    // One run at a time; SIGINT once the first has finished and the second has written its
    // frame 0 (so it is simulating, its signal handlers in place).
    const std::string script = "cd " + d + " && (" + FLIPSIM_BIN + " sweep s.json" + kVary +
                               " --out sw --run --jobs 1 2> first.txt & P=$!; "
                               "until [ -f sw/joblog.txt ] && [ $(wc -l < sw/joblog.txt) -ge 2 ] && "
                               "[ -f \"sw/" + kRuns[1] + "/stats.csv\" ]; do sleep 0.02; done; "
                               "kill -INT $P; wait $P; echo $? > code.txt)";
    ASSERT_EQ(std::system(("bash -c '" + script + "'").c_str()), 0);
    EXPECT_EQ(test::read_text(d + "/code.txt"), "3\n") << test::read_text(d + "/first.txt");
    std::vector<std::string> m = lines(d + "/sw/manifest.csv");
    ASSERT_EQ(m.size(), 5u);
    EXPECT_NE(m[1].find(",done,"), std::string::npos) << m[1];
    EXPECT_NE(m[2].find(",interrupted,"), std::string::npos) << m[2] << "\n" << test::read_text(d + "/first.txt");
    EXPECT_NE(m[3].find(",pending,"), std::string::npos) << m[3];
    EXPECT_NE(m[4].find(",pending,"), std::string::npos) << m[4];
    EXPECT_FALSE(fs::exists(d + "/sw/" + kRuns[2] + "/stats.csv"));  // never started
    Result r = run("sweep " + d + "/s.json" + kVary + " --out " + d + "/sw --run --jobs 2");
    ASSERT_EQ(r.code, 0) << r.err;
    EXPECT_NE(r.err.find("3 of 4 runs to go"), std::string::npos) << r.err;
    // Against an uninterrupted sweep.
    r = run("sweep " + d + "/s.json" + kVary + " --out " + d + "/whole --run -q");
    ASSERT_EQ(r.code, 0) << r.err;
    for (const std::string& name : kRuns) expect_same_particles(d + "/sw/" + name, d + "/whole/" + name, 16);
}

TEST(SweepCli, AFailingRunIsMarkedWithItsExitCodeAndTheOthersFinish) {
    const std::string d = test::temp_dir("sweep_fail");
    test::write_text(d + "/s.json", kScene);
    // One pressure iteration cannot converge: that run's guard stops it (exit 1).
    Result r = run("sweep " + d + "/s.json --vary solver.pressure.max_iterations=1,2000 --set output.frames=2 --out " + d + "/sw --run");
    EXPECT_EQ(r.code, 1) << r.err;
    const std::vector<std::string> m = lines(d + "/sw/manifest.csv");
    ASSERT_EQ(m.size(), 3u);
    EXPECT_EQ(m[1], "max_iterations=1,1,failed,1");
    EXPECT_EQ(m[2], "max_iterations=2000,2000,done,");
    // A second --run retries the guard's failure (exit 1), not bad input's (exit 2).
    test::write_text(d + "/sw/manifest.csv", "run,solver.pressure.max_iterations,status,exit_code\n"
                                             "max_iterations=1,1,failed,2\nmax_iterations=2000,2000,pending,\n");
    fs::remove_all(d + "/sw/max_iterations=1");
    r = run("sweep " + d + "/s.json --vary solver.pressure.max_iterations=1,2000 --set output.frames=2 --out " + d + "/sw --run");
    EXPECT_EQ(r.code, 1) << r.err;
    EXPECT_NE(r.err.find("1 of 2 runs to go"), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(d + "/sw/max_iterations=1"));
    EXPECT_EQ(lines(d + "/sw/manifest.csv")[1], "max_iterations=1,1,failed,2");
}

TEST(SweepCli, BadInputIsExitTwoAndWritesNothing) {
    const std::string d = test::temp_dir("sweep_bad");
    test::write_text(d + "/s.json", kScene);
    Result r = run("sweep " + d + "/s.json --vary solver.flip_rato=0.5,0.6 --out " + d + "/a");
    EXPECT_EQ(r.code, 2);
    EXPECT_NE(r.err.find("did you mean 'flip_ratio'"), std::string::npos) << r.err;
    r = run("sweep " + d + "/s.json --vary solver.seed= --out " + d + "/a");
    EXPECT_EQ(r.code, 2);
    EXPECT_NE(r.err.find("empty list"), std::string::npos) << r.err;
    // Both bad combinations are listed, before anything is written.
    r = run("sweep " + d + "/s.json --vary solver.flip_ratio=0.5,2,3 --out " + d + "/a");
    EXPECT_EQ(r.code, 2);
    EXPECT_NE(r.err.find("2 of 3 combinations do not validate"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("flip_ratio=2:"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("flip_ratio=3:"), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(d + "/a"));
    // Another sweep in the folder is refused unless --force.
    ASSERT_EQ(run("sweep " + d + "/s.json --vary solver.seed=1,2 --out " + d + "/b -q").code, 0);
    r = run("sweep " + d + "/s.json --vary solver.seed=1,3 --out " + d + "/b -q");
    EXPECT_EQ(r.code, 2);
    EXPECT_NE(r.err.find("holds another sweep"), std::string::npos) << r.err;
    EXPECT_EQ(run("sweep " + d + "/s.json --vary solver.seed=1,3 --out " + d + "/b --force -q").code, 0);
    EXPECT_NE(test::read_text(d + "/b/manifest.csv").find("seed=3"), std::string::npos);
}

TEST(SweepCli, TheSlurmScriptParsesNamesTheArrayAndTheRequeueAndRunsItsTask) {
    const std::string d = test::temp_dir("sweep_slurm");
    test::write_text(d + "/s.json", kScene);
    Result r = run("sweep " + d + "/s.json" + kVary + " --set output.frames=2 --out " + d + "/sw --slurm --time 0:30:00 --cpus 2 -q");
    ASSERT_EQ(r.code, 0) << r.err;
    const std::string sb = test::read_text(d + "/sw/sweep.sbatch");
    EXPECT_EQ(std::system(("bash -n " + d + "/sw/sweep.sbatch").c_str()), 0);
    EXPECT_NE(sb.find("#SBATCH --array=0-3\n"), std::string::npos) << sb;
    EXPECT_NE(sb.find("#SBATCH --signal=B:TERM@120\n"), std::string::npos) << sb;
    EXPECT_NE(sb.find("#SBATCH --requeue\n"), std::string::npos) << sb;
    EXPECT_NE(sb.find("scontrol requeue"), std::string::npos) << sb;
    EXPECT_NE(sb.find("#SBATCH --time=0:30:00\n"), std::string::npos) << sb;
    // Task 2 as Slurm would start it: the third line of jobs.txt.
    ASSERT_EQ(std::system(("SLURM_ARRAY_TASK_ID=2 SLURM_CPUS_PER_TASK=1 bash " + d + "/sw/sweep.sbatch").c_str()), 0);
    EXPECT_TRUE(fs::exists(d + "/sw/" + kRuns[2] + "/particles/frame_0002.ply"));
    EXPECT_FALSE(fs::exists(d + "/sw/" + kRuns[1] + "/stats.csv"));
    // --collect reads the statuses from the folders a job engine filled.
    ASSERT_EQ(run("sweep --collect " + d + "/sw -q").code, 0);
    const std::vector<std::string> m = lines(d + "/sw/manifest.csv");
    ASSERT_EQ(m.size(), 5u);
    EXPECT_NE(m[3].find(",done,"), std::string::npos) << m[3];
    EXPECT_NE(m[2].find(",pending,"), std::string::npos) << m[2];
    EXPECT_EQ(lines(d + "/sw/summary.csv").size(), 5u);
}
