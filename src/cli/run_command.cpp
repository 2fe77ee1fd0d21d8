#include <atomic>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>

#include "cli/commands.h"
#include "cli/guarded.h"
#include "cli/output_queue.h"
#include "cli/progress.h"
#include "cli/run_folder.h"
#include "io/checkpoint.h"
#include "flipsim/core/error.h"
#include "flipsim/core/parallel.h"
#include "flipsim/sim/memory_estimate.h"
#include "flipsim/sim/simulation.h"
#include "io/output.h"
#include "io/ply.h"
#include "io/vtk.h"
#include "io/scene_json.h"
#include "render/preview_outputs.h"
#include "surface/frame_outputs.h"

namespace flipsim::cli {

namespace {

std::vector<io::Override> parse_sets(const std::vector<std::string>& sets) {
    std::vector<io::Override> o;
    for (const auto& s : sets) o.push_back(io::parse_override(s));
    return o;
}

Scene load(const std::string& path, const std::vector<std::string>& sets) {
    const auto ov = parse_sets(sets);
    Scene s = path.empty() ? io::default_scene(ov) : io::load_scene_file(path, ov);
    for (const std::string& w : s.warnings) std::fprintf(stderr, "flipsim: %s\n", w.c_str());
    return s;
}

}  // namespace

namespace {

/// The first SIGINT or SIGTERM asks the run to stop after the frame in progress; the handler
/// then steps aside, so a second one ends the program at once.
std::atomic<int> g_stop_signal{0};
extern "C" void on_stop_signal(int sig) {
    g_stop_signal = sig;
    std::signal(sig, SIG_DFL);
}

/// Installs the handler for the lifetime of a run and puts the old ones back after it.
class StopSignals {
  public:
    StopSignals() {
        g_stop_signal = 0;
        old_int_ = std::signal(SIGINT, on_stop_signal);
        old_term_ = std::signal(SIGTERM, on_stop_signal);
    }
    ~StopSignals() {
        std::signal(SIGINT, old_int_);
        std::signal(SIGTERM, old_term_);
    }
    StopSignals(const StopSignals&) = delete;
    StopSignals& operator=(const StopSignals&) = delete;

  private:
    void (*old_int_)(int) = SIG_DFL;
    void (*old_term_)(int) = SIG_DFL;
};

/// The newest checkpoint of out_dir that reads; an older one (with a warning) when the newest
/// does not. Throws InputError when none does.
io::Checkpoint newest_checkpoint(const std::string& out, bool quiet) {
    namespace fs = std::filesystem;
    const std::vector<int> frames = io::checkpoint_frames(out);
    if (frames.empty())
        throw InputError((fs::path(out) / "checkpoint").string(), "",
                         "no checkpoint to resume from (a run writes one every output.checkpoint_every frames, at its end, and when interrupted)");
    std::string first_error;
    for (auto it = frames.rbegin(); it != frames.rend(); ++it) {
        try {
            return io::read_checkpoint((fs::path(out) / io::checkpoint_name(*it)).string());
        } catch (const InputError& e) {
            if (first_error.empty()) first_error = e.what();
            if (!quiet) std::fprintf(stderr, "flipsim: warning: %s; trying an older checkpoint\n", e.what());
        }
    }
    throw InputError((fs::path(out) / "checkpoint").string(), "", "no checkpoint reads: " + first_error);
}

std::string gib(double bytes) {
    char b[32];
    std::snprintf(b, sizeof b, "%.1f GiB", bytes / (1024.0 * 1024.0 * 1024.0));
    return b;
}

/// Refuses (InputError, so exit 2) a run whose memory estimate exceeds the memory available,
/// or whose files would not fit in the output folder's free space, before anything is
/// allocated or written. The memory check first uses a bound that needs no particle count, so
/// a scene far too large is refused at once.
void check_resources(const Scene& scene, const std::string& where, const std::string& out, int frames_to_write) {
    namespace fs = std::filesystem;
    const double available = available_memory();
    const std::string hint = "; make the grid coarser, lower solver.particles_per_cell or the surface's resolution_scale, "
                             "or pass --force to run anyway";
    const double bound = memory_lower_bound(scene);
    if (bound > available)
        throw InputError(where, "", "the run needs at least " + gib(bound) + " of memory and " + gib(available) +
                                        " is available (flipsim run --dry-run itemizes the estimate)" + hint);
    const MemoryEstimate m = estimate_memory(scene);
    if (m.peak_bytes > available)
        throw InputError(where, "", "the run needs about " + gib(m.peak_bytes) + " of memory and " + gib(available) +
                                        " is available (flipsim run --dry-run itemizes the estimate)" + hint);
    fs::path p = fs::absolute(out);
    std::error_code ec;
    while (!fs::exists(p, ec) && p.has_parent_path() && p != p.parent_path()) p = p.parent_path();
    const fs::space_info sp = fs::space(p, ec);
    const double need = estimate_output_bytes(scene, m.particles, frames_to_write);
    if (!ec && need > double(sp.available))
        throw InputError(out, "", "the run's files need about " + gib(need) + " and " + p.string() + " has " +
                                      gib(double(sp.available)) + " free; free some space, write fewer outputs "
                                      "(output.particles, output.surface.enabled, output.vdb, output.preview.enabled) or frames, "
                                      "or pass --force to run anyway");
}

}  // namespace

int run_command(const RunOptions& o) {
    return guarded([&] {
        namespace fs = std::filesystem;
        const bool resume = !o.resume.empty();
        if (resume && (!o.scene.empty() || !o.sets.empty() || !o.out.empty()))
            throw InputError("--resume", "", "takes the run's output folder alone (its scene.json is the scene); "
                                             "only --frames, --threads and --quiet go with it");
        if (resume) check_run_folder(o.resume);
        Scene scene = resume ? load((fs::path(o.resume) / "scene.json").string(), {}) : load(o.scene, o.sets);
        if (o.frames >= 0) scene.output.frames = o.frames;
        if (o.dry_run) {
            ThreadLimit limit(o.threads);
            const MemoryEstimate m = estimate_memory(scene);
            const double mib = 1.0 / (1024.0 * 1024.0);
            std::printf("%s: %dx%dx%d cells, %zu particles, about %zu liquid cells\n", scene.name.c_str(),
                        scene.resolution.x, scene.resolution.y, scene.resolution.z, m.particles, m.liquid_cells);
            // The obstacle meshes' part only where there are meshes (the line is otherwise as it was).
            char meshes[64] = "";
            if (m.mesh_bytes > 0) std::snprintf(meshes, sizeof meshes, ", obstacle meshes %.0f MiB", m.mesh_bytes * mib);
            std::printf("estimated peak memory: %.0f MiB (particles %.0f, grids %.0f, pressure solve %.0f, surface output %.0f, "
                        "frame state copies %.0f, program %.0f MiB%s)\n",
                        m.peak_bytes * mib, m.particle_bytes * mib, m.grid_bytes * mib, m.solver_bytes * mib,
                        m.surface_bytes * mib, m.snapshot_bytes * mib, m.fixed_bytes * mib, meshes);
            return 0;
        }
        const std::string out = resume ? o.resume : o.out.empty() ? "out/" + scene.name : o.out;
        ThreadLimit limit(o.threads);
        if (!o.force) {
            const std::string where = resume ? (fs::path(out) / "scene.json").string() : o.scene.empty() ? "<built-in dam_break>" : o.scene;
            check_resources(scene, where, out, scene.output.frames);
        }
        // Everything is validated before the first byte is written: the preview renderer
        // reads the obstacles' mesh files, a resume its checkpoint.
        const PreviewSettings& preview = scene.output.preview;
        std::unique_ptr<render::PreviewRenderer> renderer;
        if (preview.enabled) renderer = std::make_unique<render::PreviewRenderer>(scene);
        const std::string scene_key = io::checkpoint_scene_key(scene);
        io::Checkpoint ck;
        std::string ck_path;  // the checkpoint a resume starts from
        if (resume) {
            ck = newest_checkpoint(out, o.quiet);
            ck_path = (fs::path(out) / io::checkpoint_name(ck.state.frame)).string();
            if (ck.scene_key != scene_key)
                throw InputError(ck_path, "", "written for another scene than " + (fs::path(out) / "scene.json").string() +
                                                  " (its domain, solver, liquids, obstacles or fps differ); run it again instead of resuming");
            if (ck.state.frame > scene.output.frames)
                throw InputError("--frames", "", "the newest checkpoint is at frame " + std::to_string(ck.state.frame) +
                                                     ", past the " + std::to_string(scene.output.frames) + " frames asked");
        }
        io::prepare_output_dir(out);
        std::error_code ec;
        if (!resume) {
            // Frames (and checkpoints) of an earlier, longer run in the same folder would pass for this run's.
            for (const char* sub : {"particles", "surface", "vdb", "preview", "checkpoint", "vtk"})
                for (const auto& e : fs::directory_iterator(fs::path(out) / sub, ec)) {
                    const std::string name = e.path().filename().string();
                    const std::string ext = e.path().extension().string();
                    const bool frame = name.rfind("frame_", 0) == 0 || name.rfind("particles_", 0) == 0 || name.rfind("surface_", 0) == 0;
                    if ((frame && (ext == ".ply" || ext == ".obj" || ext == ".vdb" || ext == ".png" || ext == ".ckpt" ||
                                   ext == ".vtp" || ext == ".tmp")) ||
                        ext == ".pvd")
                        fs::remove(e.path(), ec);
                }
        }
        fs::remove(fs::path(out) / "preview.mp4", ec);
        // Each subfolder checked like the folder itself (a file in its place, or no room to
        // create it, is an input error naming it, not an internal one).
        if (scene.output.particles) io::prepare_output_dir((fs::path(out) / "particles").string());
        if (scene.output.surface.enabled) io::prepare_output_dir((fs::path(out) / "surface").string());
        if (scene.output.vdb) io::prepare_output_dir((fs::path(out) / "vdb").string());
        if (preview.enabled) io::prepare_output_dir((fs::path(out) / "preview").string());
        if (scene.output.vtk) io::prepare_output_dir((fs::path(out) / "vtk").string());
        io::prepare_output_dir((fs::path(out) / "checkpoint").string());
        io::write_file_atomic((fs::path(out) / "scene.json").string(), io::scene_to_json(scene));

        Simulation sim(scene);
        io::StatsCsv stats;
        if (resume) {
            stats = io::StatsCsv(ck.stats_csv, ck_path);
            try {
                sim.restore(std::move(ck.state));
            } catch (const InputError& e) {
                throw InputError(ck_path, "", e.detail);
            }
        }
        const std::string stats_path = (fs::path(out) / "stats.csv").string();
        // Rigid bodies: bodies.csv, a row per body per frame (kept in the checkpoints like stats.csv).
        const bool has_bodies = !sim.bodies().empty();
        const std::string bodies_path = (fs::path(out) / "bodies.csv").string();
        std::string bodies_csv = resume ? ck.bodies_csv : std::string();
        if (has_bodies && bodies_csv.empty()) bodies_csv = io::bodies_csv_header();
        if (!resume) fs::remove(bodies_path, ec);
        const GridSpec grid = sim.grid();
        int written = resume ? sim.frame() : sim.frame() - 1;  // the last frame whose files are all written
        // The state after a frame, copied once: the particles its files are written from, its
        // checkpoint (whose stats.csv text the output thread fills in) and, for the guards, the
        // last good frame.
        using Snapshot = std::shared_ptr<io::Checkpoint>;
        auto snapshot = [&] { return std::make_shared<io::Checkpoint>(io::Checkpoint{sim.state(), scene_key, ""}); };
        // The state after frame k, the scene it belongs to and stats.csv so far; the last two stay.
        auto write_checkpoint = [&](io::Checkpoint& c) {
            c.stats_csv = stats.text();
            c.bodies_csv = bodies_csv;
            io::write_file_atomic((fs::path(out) / io::checkpoint_name(c.state.frame)).string(), io::encode_checkpoint(c));
            const std::vector<int> all = io::checkpoint_frames(out);
            for (size_t n = 0; n + 2 < all.size(); ++n) fs::remove(fs::path(out) / io::checkpoint_name(all[n]), ec);
        };
        // A frame's files, then its stats.csv row, then (when due) its checkpoint, from its
        // snapshot (on the output thread). vdb_velocity is the grid velocity the VDB holds,
        // taken before the next frame changes it.
        auto frame_job = [&](FrameStats f, Snapshot snap, std::shared_ptr<surface::CellVelocity> vdb_velocity, double ms_velocity,
                             bool checkpoint, std::shared_ptr<surface::CellScalar> vdb_pressure) {
            return [&, f, snap, vdb_velocity, ms_velocity, checkpoint, vdb_pressure]() mutable {
                const Particles& particles = snap->state.particles;
                const auto t0 = std::chrono::steady_clock::now();
                if (scene.output.particles) {
                    char comment[96];
                    std::snprintf(comment, sizeof comment, "flipsim frame %d time %.9g", f.frame, f.time);
                    io::write_file_atomic((fs::path(out) / io::particle_frame_name(f.frame)).string(),
                                          io::encode_particles_ply(particles, comment, scene.output.particle_affine,
                                                                  scene.output.particle_attributes));
                }
                if (scene.output.vtk) {
                    io::write_file_atomic((fs::path(out) / io::vtk_frame_name("particles", f.frame)).string(),
                                          io::encode_particles_vtp(particles, scene.output.particle_attributes));
                    io::write_file_atomic((fs::path(out) / "vtk/particles.pvd").string(), io::encode_pvd("particles", f.frame, scene.output.fps));
                }
                f.ms[Stage::Output] += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
                surface::SurfaceMesh mesh;
                if (scene.output.surface.enabled || scene.output.vdb) {
                    const auto ts = std::chrono::steady_clock::now();
                    // Frame 0 has no grid velocity yet: its "v" comes from the particles.
                    if (scene.output.vdb && !vdb_velocity)
                        vdb_velocity = std::make_shared<surface::CellVelocity>(surface::cell_velocity_from_particles(particles, grid));
                    mesh = surface::write_surface_frame(out, particles, scene, f.frame, vdb_velocity.get(), vdb_pressure.get());
                    if (scene.output.vtk && scene.output.surface.enabled)
                        io::write_file_atomic((fs::path(out) / "vtk/surface.pvd").string(), io::encode_pvd("surface", f.frame, scene.output.fps));
                    f.ms_surface = ms_velocity + std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - ts).count();
                }
                if (renderer) {
                    // The same mesh (float, as the PLY holds it) or particles `flipsim render` reads back.
                    const auto tp = std::chrono::steady_clock::now();
                    render::PreviewContent content;
                    if (scene.output.surface.enabled) content.liquid = &mesh;
                    else content.particles = &particles;
                    content.bodies = &snap->state.bodies;
                    render::write_preview_frame(out, *renderer, content, f.frame, scene.output.fps);
                    f.ms_preview = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - tp).count();
                }
                if (has_bodies) {
                    bodies_csv += io::bodies_csv_rows(f.frame, f.time, snap->state.bodies);
                    io::write_file_atomic(bodies_path, bodies_csv);
                }
                stats.add(f);
                io::write_file_atomic(stats_path, stats.text());
                written = f.frame;
                if (checkpoint) write_checkpoint(*snap);
            };
        };
        // Declared after everything its jobs use, so that it is gone (its job done) before they are.
        OutputQueue queue(!o.sync_output);
        auto submit_frame = [&](const FrameStats& f, const Snapshot& snap, bool checkpoint) {
            std::shared_ptr<surface::CellVelocity> v;
            double ms_velocity = 0;
            if (scene.output.vdb && f.frame > 0) {
                const auto tv = std::chrono::steady_clock::now();
                v = std::make_shared<surface::CellVelocity>(surface::cell_velocity(sim.velocity(), sim.liquid_phi(), grid));
                ms_velocity = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - tv).count();
            }
            // The last substep's pressure in the cells it solved for (frame 0 has none yet).
            std::shared_ptr<surface::CellScalar> pressure;
            if (scene.output.vdb && scene.output.vdb_pressure && f.frame > 0 && sim.last_dt() > 0) {
                pressure = std::make_shared<surface::CellScalar>();
                pressure->grid = grid;
                const Array3<float> p = sim.pressure();
                pressure->v.assign(p.data(), p.data() + p.count());
                pressure->active.resize(p.count());
                const std::vector<int32_t>& unknown = sim.projection().system.unknown_of_cell;
                for (size_t c = 0; c < p.count() && c < unknown.size(); ++c) pressure->active[c] = unknown[c] >= 0;
            }
            queue.submit(frame_job(f, snap, std::move(v), ms_velocity, checkpoint, std::move(pressure)));
        };
        const int first = sim.frame();
        Progress bar(scene.output.frames, !o.quiet);
        if (!o.quiet && !bar.enabled())
            std::fprintf(stderr, "flipsim: %s: %zu particles, %dx%dx%d cells, frames %d to %d -> %s\n",
                         scene.name.c_str(), sim.particles().size(), scene.resolution.x, scene.resolution.y,
                         scene.resolution.z, first, scene.output.frames, out.c_str());
        StopSignals signals;
        bool warned = false;
        const int every = scene.output.checkpoint_every;
        // Frame 0's row; measuring bins the particles, so the snapshot follows it.
        const FrameStats first_row = resume ? FrameStats{} : sim.measure();
        // The last good frame, for a checkpoint when a guard stops the next one halfway.
        Snapshot last_good = snapshot();
        try {
            if (!resume) submit_frame(first_row, last_good, false);
            for (int k = first + 1; k <= scene.output.frames; ++k) {
                FrameStats row;
                try {
                    row = sim.advance_frame();
                } catch (const GuardError& e) {
                    bar.finish();
                    // Said first: finishing the last frame's files may still fail (a full disk).
                    std::fprintf(stderr, "flipsim: %s\n", e.what());
                    queue.flush();
                    write_checkpoint(*last_good);
                    std::fprintf(stderr, "flipsim: stopped; frame %d, the last good one, is checkpointed. Change what caused it "
                                         "(solver.runaway may change in %s) and continue with\n  flipsim run --resume %s\n",
                                 last_good->state.frame, (fs::path(out) / "scene.json").c_str(), out.c_str());
                    return 1;
                }
                last_good = snapshot();
                const int sig = g_stop_signal;
                submit_frame(row, last_good, sig != 0 || (every > 0 && (k % every == 0 || k == scene.output.frames)));
                if (!row.pressure_converged && !warned && !o.quiet) {
                    std::fprintf(stderr, "\nflipsim: warning: frame %d: pressure solve stopped at max_iterations (%d) with relative residual %.3g\n",
                                 k, scene.solver.pressure_max_iterations, row.pressure_residual);
                    warned = true;
                }
                bar.update(k, row.substeps, row.particles);
                if (sig != 0) {
                    queue.flush();
                    bar.finish();
                    std::fprintf(stderr, "flipsim: %s at frame %d of %d: frame %d is complete and checkpointed; continue with\n"
                                         "  flipsim run --resume %s\n",
                                 sig == SIGINT ? "interrupted" : "terminated", k, scene.output.frames, k, out.c_str());
                    return 3;
                }
            }
            queue.flush();
        } catch (const WriteError& e) {
            // A full disk or a size limit: say what is complete and how to go on once there is room.
            bar.finish();
            const std::vector<int> saved = io::checkpoint_frames(out);
            std::fprintf(stderr, "flipsim: %s\nflipsim: stopped; ", e.what());
            if (written >= 0) std::fprintf(stderr, "frames up to %d are complete; ", written);
            if (saved.empty())
                std::fprintf(stderr, "no checkpoint was written yet, so make room and run again\n");
            else
                std::fprintf(stderr, "frame %d is the newest checkpoint. Make room and continue with\n  flipsim run --resume %s\n",
                             saved.back(), out.c_str());
            return 1;
        }
        bar.finish();
        if (renderer && preview.movie) {
            const std::string warning = render::make_movie(out, scene.output.fps, scene.output.frames);
            if (!warning.empty()) std::fprintf(stderr, "flipsim: warning: %s\n", warning.c_str());
        }
        if (!o.quiet) std::fprintf(stderr, "flipsim: done: %s\n", out.c_str());
        return 0;
    });
}

int validate_command(const ValidateOptions& o) {
    return guarded([&] {
        const Scene scene = load(o.scene, o.sets);
        std::cout << io::scene_to_json(scene);
        const GridSpec g = scene.grid();
        std::fprintf(stderr, "flipsim: %s is valid: %dx%dx%d cells of %.6g m\n",
                     o.scene.empty() ? "<built-in dam_break>" : o.scene.c_str(), g.n.x, g.n.y, g.n.z, g.dx);
        return 0;
    });
}

}  // namespace flipsim::cli
