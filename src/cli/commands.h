/// @file cli/commands.h
/// The CLI's commands as functions (main.cpp only parses flags). Each returns an exit code:
/// 0 success, 2 bad input, 1 internal error, 3 interrupted (SIGINT/SIGTERM; `run` only).
#pragma once
#include <string>
#include <vector>

namespace flipsim::cli {

struct RunOptions {
    std::string scene;             ///< empty: the built-in dam break
    std::string out;               ///< empty: out/<scene name>
    int frames = -1;               ///< -1: from the scene
    int threads = 0;               ///< 0: all cores
    std::vector<std::string> sets; ///< KEY=VALUE overrides
    bool quiet = false;
    bool dry_run = false;          ///< print the memory estimate and stop
    std::string resume;            ///< an output folder to continue from its newest checkpoint
    bool force = false;            ///< skip the memory and disk checks
    bool sync_output = false;      ///< write each frame's files before simulating the next
};
int run_command(const RunOptions& o);

struct ValidateOptions {
    std::string scene;
    std::vector<std::string> sets;
};
int validate_command(const ValidateOptions& o);

struct MeshOptions {
    std::string out_dir;           ///< a finished run's output folder
    std::vector<std::string> sets; ///< output.surface.KEY=VALUE / output.vdb=VALUE overrides
    std::string frames;            ///< "A:B" inclusive; empty: all
    int threads = 0;
    bool quiet = false;
};
/// Exit codes as run's; a frame that fails is reported and the others are still written.
int mesh_command(const MeshOptions& o);

struct WhitewaterOptions {
    std::string out_dir;           ///< a finished run's output folder (with its VDBs)
    std::vector<std::string> sets; ///< output.whitewater.KEY=VALUE overrides
    std::string frames;            ///< "A:B" inclusive; empty: all (A > 0 goes on from frame A - 1's file)
    bool quiet = false;
};
/// whitewater/frame_NNNN.ply of a finished run from its VDBs (exit 2: no VDBs, bad settings).
int whitewater_command(const WhitewaterOptions& o);

struct RenderOptions {
    std::string out_dir;           ///< a finished run's output folder
    std::vector<std::string> sets; ///< output.preview.KEY=VALUE overrides
    std::string frames;            ///< "A:B" inclusive; empty: all
    int threads = 0;
    bool quiet = false;
};
/// Renders preview/ (and preview.mp4) from the run's saved surfaces or particles.
int render_command(const RenderOptions& o);

struct PlotOptions {
    std::string out_dir;
    int width = 1000, height = 600;  ///< pixels per plot
    bool quiet = false;
};
/// OUT_DIR/plots/*.png from OUT_DIR/stats.csv (exit 2 for a missing or malformed CSV).
int plot_command(const PlotOptions& o);

struct FigureOptions {
    std::string name;                  ///< "bunny-blend"
    std::string out;                   ///< empty: out/figure_bunny_blend
    std::string scene;                 ///< empty: scenes/bunny_drop_64.json of the source tree
    std::vector<double> times{0.2, 1.0};  ///< simulated seconds, one row each
    int samples = 16;
    int threads = 0;
    bool quiet = false;
};
int figure_command(const FigureOptions& o);

struct SweepOptions {
    std::string scene;                ///< the scene every run varies
    std::vector<std::string> vary;    ///< KEY=V1,V2,...
    std::vector<std::string> sets;    ///< KEY=VALUE for every run
    std::string out;                  ///< the sweep's folder
    bool force = false;               ///< replace another sweep's manifest in `out`
    bool run = false;                 ///< run the pending and interrupted runs (GNU parallel)
    int jobs = 0;                     ///< at once; 0: as the cores and memory allow
    bool slurm = false;               ///< write out/sweep.sbatch
    std::string partition, time;      ///< its #SBATCH --partition and --time
    int cpus = 2;                     ///< its #SBATCH --cpus-per-task
    std::string collect;              ///< a sweep folder: write its summary.csv
    bool plot = false;                ///< and its plots
    bool quiet = false;
};
/// Exit codes: 0 (every run done with --run), 2 bad input (nothing written), 1 a run failed or a
/// program is missing, 3 stopped by a signal (runs checkpointed; --run again goes on).
int sweep_command(const SweepOptions& o);

struct BenchOptions {
    std::vector<int> resolutions{64, 128};
    int substeps = 10;
    int warmup = 2;
    std::vector<int> threads{0};   ///< each thread count in turn; 0: all cores
    std::string scene;             ///< empty: the benchmark dam break
    std::vector<std::string> sets;
};
int bench_command(const BenchOptions& o);

}  // namespace flipsim::cli
