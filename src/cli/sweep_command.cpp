/// `flipsim sweep`: a parameter sweep's folders, jobs.txt and manifest.csv (runner/sweep.h), and
/// with --run its runs on GNU parallel, with --slurm a Slurm job array, with --collect the
/// summary of a sweep's runs (and --plot its plots).

#include <cstdio>
#include <filesystem>

#include "cli/commands.h"
#include "cli/guarded.h"
#include "cli/plot_script.h"
#include "cli/python_script.h"
#include "flipsim/core/error.h"
#include "io/output.h"
#include "runner/sweep.h"

namespace flipsim::cli {

namespace fs = std::filesystem;

namespace {

/// The summary's plots into DIR/plots/sweep_KEY.png (matplotlib, as `flipsim plot`).
void plot_summary(const sweep::Sweep& s, const std::string& summary, bool quiet) {
    const std::string plots = (fs::path(s.dir) / "plots").string();
    io::prepare_output_dir(plots);
    std::vector<std::string> args = {summary, plots};
    for (const sweep::Vary& v : s.def.vary) args.push_back(v.key);
    const std::string out = run_python_script(kSweepPlotScript, args, "flipsim sweep --plot", "the sweep plot script");
    if (!quiet) std::fprintf(stderr, "flipsim sweep: plots of %s:\n%s", summary.c_str(), out.c_str());
}

}  // namespace

int sweep_command(const SweepOptions& o) {
    return guarded([&] {
        if (!o.collect.empty()) {
            if (!o.scene.empty() || !o.vary.empty() || o.run || o.slurm)
                throw InputError("--collect", "", "takes the sweep's folder alone (with --plot, --quiet)");
            sweep::Sweep s = sweep::open(o.collect);
            const std::string summary = sweep::collect(s);
            if (!o.quiet) std::fprintf(stderr, "flipsim sweep: %zu runs -> %s\n", s.runs.size(), summary.c_str());
            if (o.plot) plot_summary(s, summary, o.quiet);
            return 0;
        }
        if (o.plot) throw InputError("--plot", "", "goes with --collect DIR");
        if (o.scene.empty()) throw InputError("flipsim sweep", "", "expected a scene file: flipsim sweep SCENE --vary KEY=V1,V2 --out DIR");
        if (o.out.empty()) throw InputError("--out", "", "expected the sweep's folder: --out DIR");
        if (!fs::exists(o.scene)) throw InputError(o.scene, "", "no such scene file");
        sweep::Definition d;
        d.scene = fs::absolute(o.scene).lexically_normal().string();
        for (const std::string& v : o.vary) d.vary.push_back(sweep::parse_vary(v));
        d.sets = o.sets;
        std::error_code ec;
        d.flipsim = fs::read_symlink("/proc/self/exe", ec).string();
        if (ec || d.flipsim.empty()) d.flipsim = "flipsim";
        sweep::Sweep s = sweep::prepare(d, o.out, o.force);
        if (!o.quiet)
            std::fprintf(stderr, "flipsim sweep: %zu runs -> %s (jobs.txt, manifest.csv)\n", s.runs.size(), s.dir.c_str());
        if (o.slurm) {
            const std::string sb = sweep::write_sbatch(s, o.partition, o.time, o.cpus);
            std::printf("sbatch %s\n", sb.c_str());
        }
        if (o.run) return sweep::run(s, o.jobs, o.quiet);
        if (!o.slurm && !o.quiet)
            std::fprintf(stderr, "flipsim sweep: run them with --run (GNU parallel), --slurm, or any engine over %s\n",
                         (fs::path(s.dir) / "jobs.txt").c_str());
        return 0;
    });
}

}  // namespace flipsim::cli
