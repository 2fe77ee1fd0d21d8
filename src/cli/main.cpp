/// @file cli/main.cpp
/// The `flipsim` command line: flag parsing only; the commands live in commands.h.
#include <csignal>
#include <cstdio>
#include <string>
#include <malloc.h>

#include <CLI/CLI.hpp>

#include "cli/commands.h"
#include "flipsim/core/heap.h"
#include "flipsim/simd/simd.h"

int main(int argc, char** argv) {
    using namespace flipsim::cli;
    // Every frame allocates and frees the same large buffers (surface voxels, trees, meshes,
    // file bytes). glibc's threshold adapts to what is freed, so buffers of a few MB were
    // mapped afresh and unmapped on free, every frame paying page faults and zeroing for them
    // again (a fifth of the surfacing's time in a profile); kept in the heap they are reused.
    // Above 32 MiB (glibc's own largest threshold) they are mapped: a heap never returns the
    // holes between them, which held 0.7–1 GiB of the 256³ dam break's peak (6.6–6.9 → 5.9
    // GiB RSS), and the surfacing of such grids, on the output thread, takes 1.5× as long.
    mallopt(M_MMAP_THRESHOLD, 32 << 20);
    mallopt(M_TRIM_THRESHOLD, 1 << 30);
    // One heap for every thread (core/heap.h): the output thread's surface, mesh and file
    // buffers then reuse the simulation's freed scratch. Measured on the default dam break:
    // 64³ over 20 frames 274, 277 → 245, 242 MiB peak RSS at the same wall time (9.7–9.9 s);
    // 256³ over 2 frames 9,390 → 8,846 MiB. The stages barely allocate in their loops
    // (buffers are kept between substeps), so the lock costs them nothing measurable; the
    // output thread's surfacing about 5 %, off the critical path.
    flipsim::use_one_heap_arena();
    // A file size limit (ulimit -f) then fails the write with "File too large", reported with
    // the file's name, instead of killing the run with SIGXFSZ.
    std::signal(SIGXFSZ, SIG_IGN);
    if (const std::string bad = flipsim::apply_simd_environment(); !bad.empty()) {
        std::fprintf(stderr, "flipsim: %s\n", bad.c_str());
        return 2;
    }
    CLI::App app{"flipsim: a PIC/FLIP liquid simulator"};
    app.require_subcommand(1);
    app.set_version_flag("--version", "flipsim 0.1.0");

    RunOptions run;
    auto* r = app.add_subcommand("run", "simulate a scene (default: the built-in dam break)");
    r->add_option("scene", run.scene, "scene file (JSON)");
    r->add_option("--out,-o", run.out, "output folder (default out/<scene name>)");
    r->add_option("--frames", run.frames, "number of frames (overrides output.frames)")->check(CLI::Range(0, 1000000));
    r->add_option("--threads", run.threads, "worker threads (default: all cores)")->check(CLI::Range(1, 4096));
    r->add_option("--set", run.sets, "override a scene key by dotted path, e.g. solver.flip_ratio=0.6")->allow_extra_args(false);
    r->add_flag("--quiet,-q", run.quiet, "print nothing but errors");
    r->add_option("--resume", run.resume, "continue the run in this output folder from its newest checkpoint");
    r->add_flag("--force", run.force, "run even when the memory estimate exceeds the memory available or the files the free disk space");
    r->add_flag("--sync-output", run.sync_output, "write each frame's files before simulating the next, instead of on a background thread while it simulates (the files are the same)");
    r->add_flag("--dry-run", run.dry_run, "validate the scene, print the particle count and the memory it will need, write nothing");

    ValidateOptions val;
    auto* v = app.add_subcommand("validate", "check a scene and print it with every default filled in");
    v->add_option("scene", val.scene, "scene file (JSON)")->required();
    v->add_option("--set", val.sets, "override a scene key by dotted path")->allow_extra_args(false);

    MeshOptions mesh;
    auto* m = app.add_subcommand("mesh", "rebuild surface/ and vdb/ of a finished run from its particle frames");
    m->add_option("out_dir", mesh.out_dir, "the run's output folder")->required();
    m->add_option("--set", mesh.sets, "override an output.surface key or output.vdb, e.g. output.surface.smoothing=4")->allow_extra_args(false);
    m->add_option("--frames", mesh.frames, "frames A:B (inclusive; default all)");
    m->add_option("--threads", mesh.threads, "worker threads (default: all cores)")->check(CLI::Range(1, 4096));
    m->add_flag("--quiet,-q", mesh.quiet, "print nothing but errors");

    WhitewaterOptions ww;
    auto* wh = app.add_subcommand("whitewater", "make whitewater/ (spray, foam, bubbles) of a finished run from its VDBs");
    wh->add_option("out_dir", ww.out_dir, "the run's output folder")->required();
    wh->add_option("--set", ww.sets, "override an output.whitewater key, e.g. output.whitewater.lifetime=3")->allow_extra_args(false);
    wh->add_option("--frames", ww.frames, "frames A:B (inclusive; default all; A > 0 goes on from frame A-1's whitewater)");
    wh->add_flag("--quiet,-q", ww.quiet, "print nothing but errors");

    RenderOptions ren;
    auto* rn = app.add_subcommand("render", "render preview/ and preview.mp4 of a finished run from its surfaces (or particles)");
    rn->add_option("out_dir", ren.out_dir, "the run's output folder")->required();
    rn->add_option("--set", ren.sets, "override an output.preview key, e.g. output.preview.samples=8")->allow_extra_args(false);
    rn->add_option("--frames", ren.frames, "frames A:B (inclusive; default all)");
    rn->add_option("--threads", ren.threads, "worker threads (default: all cores)")->check(CLI::Range(1, 4096));
    rn->add_flag("--quiet,-q", ren.quiet, "print nothing but errors");

    PlotOptions plot;
    auto* pl = app.add_subcommand("plot", "plot a run's stats.csv into OUT_DIR/plots/ (matplotlib)");
    pl->add_option("out_dir", plot.out_dir, "the run's output folder")->required();
    pl->add_option("--width", plot.width, "pixels per plot (default 1000)")->check(CLI::Range(200, 8000));
    pl->add_option("--height", plot.height, "pixels per plot (default 600)")->check(CLI::Range(150, 8000));
    pl->add_flag("--quiet,-q", plot.quiet, "print nothing but errors");

    FigureOptions fig;
    auto* fg = app.add_subcommand("figure", "make the report's Figure 1: bunny-blend (PIC to FLIP side by side)");
    fg->add_option("name", fig.name, "the figure: bunny-blend")->required();
    fg->add_option("--out,-o", fig.out, "output folder (default out/figure_bunny_blend)");
    fg->add_option("--scene", fig.scene, "the scene to blend (default scenes/bunny_drop_64.json)");
    fg->add_option("--times", fig.times, "simulated times of the rows in seconds (default 0.2,1.0)")->delimiter(',');
    fg->add_option("--samples", fig.samples, "rays per pixel (default 16)")->check(CLI::Range(1, 1024));
    fg->add_option("--threads", fig.threads, "worker threads (default: all cores)")->check(CLI::Range(1, 4096));
    fg->add_flag("--quiet,-q", fig.quiet, "print nothing but errors");

    SweepOptions sw;
    auto* sp = app.add_subcommand("sweep", "a parameter sweep: one run per combination of --vary values (jobs.txt, manifest.csv), "
                                           "run with --run (GNU parallel) or --slurm; --collect DIR merges the results");
    sp->add_option("scene", sw.scene, "scene file (JSON) every run varies");
    sp->add_option("--vary", sw.vary, "KEY=V1,V2,... (values split at top-level commas, each as --set takes it); repeat for more keys")
        ->allow_extra_args(false);
    sp->add_option("--set", sw.sets, "override a scene key in every run, as for run")->allow_extra_args(false);
    sp->add_option("--out,-o", sw.out, "the sweep's folder (one run folder per combination in it)");
    sp->add_flag("--force", sw.force, "replace the manifest of another sweep in --out");
    sp->add_flag("--run", sw.run, "run the pending and interrupted runs with GNU parallel; again after a stop goes on");
    sp->add_option("--jobs,-j", sw.jobs, "runs at once (default: as the cores and the runs' memory estimates allow)")->check(CLI::Range(1, 4096));
    sp->add_flag("--slurm", sw.slurm, "write OUT/sweep.sbatch, a Slurm job array over jobs.txt, and print its sbatch command");
    sp->add_option("--partition", sw.partition, "--slurm: the partition");
    sp->add_option("--time", sw.time, "--slurm: the time limit per run (e.g. 2:00:00)");
    sp->add_option("--cpus", sw.cpus, "--slurm: CPUs per run (default 2)")->check(CLI::Range(1, 4096));
    sp->add_option("--collect", sw.collect, "a sweep's folder: write its summary.csv (each run's last stats.csv row)");
    sp->add_flag("--plot", sw.plot, "with --collect: plots per varied key in DIR/plots/ (matplotlib)");
    sp->add_flag("--quiet,-q", sw.quiet, "print nothing but errors");

    BenchOptions bench;
    auto* b = app.add_subcommand("bench", "time the dam break per substep and per stage");
    b->add_option("--resolutions", bench.resolutions, "cubic resolutions, e.g. 64,128")->delimiter(',')->check(CLI::Range(4, 1024));
    b->add_option("--substeps", bench.substeps, "timed substeps per resolution")->check(CLI::Range(1, 100000));
    b->add_option("--warmup", bench.warmup, "untimed substeps first")->check(CLI::Range(0, 100000));
    b->add_option("--threads", bench.threads, "worker thread counts, e.g. 1,2 (default: all cores)")->delimiter(',')->check(CLI::Range(1, 4096));
    b->add_option("--set", bench.sets, "override a scene key of the benchmark scene")->allow_extra_args(false);

    try {
        app.parse(argc, argv);
    } catch (const CLI::CallForHelp& e) {
        return app.exit(e);
    } catch (const CLI::CallForAllHelp& e) {
        return app.exit(e);
    } catch (const CLI::CallForVersion& e) {
        return app.exit(e);
    } catch (const CLI::ParseError& e) {
        app.exit(e);
        return 2;  // bad input
    }
    if (*r) return run_command(run);
    if (*v) return validate_command(val);
    if (*b) return bench_command(bench);
    if (*m) return mesh_command(mesh);
    if (*rn) return render_command(ren);
    if (*wh) return whitewater_command(ww);
    if (*pl) return plot_command(plot);
    if (*fg) return figure_command(fig);
    if (*sp) return sweep_command(sw);
    return 2;
}
