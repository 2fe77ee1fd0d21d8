// flipsim::run (flipsim/run.h): the frame loop of a run with its outputs, as `flipsim run` does
// it. The loop simulates frame k+1 while the output thread writes frame k's files from a
// snapshot; the snapshot of the last whole frame is also what a guard or a stop checkpoints.
#include <atomic>
#include <chrono>
#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <memory>

#include "flipsim/core/error.h"
#include "flipsim/core/parallel.h"
#include "flipsim/run.h"
#include "flipsim/sim/memory_estimate.h"
#include "io/checkpoint.h"
#include "io/scene_json.h"
#include "io/output.h"
#include "io/ply.h"
#include "io/vtk.h"
#include "render/preview_outputs.h"
#include "runner/output_queue.h"
#include "runner/progress.h"
#include "runner/run_folder.h"
#include "surface/frame_outputs.h"
#include "surface/particle_vdb.h"
#include "whitewater/whitewater_files.h"

namespace flipsim {

namespace {

namespace fs = std::filesystem;

/// The first SIGINT or SIGTERM asks the run to stop within a substep; the handler then steps
/// aside, so a second one ends the program at once. A lock-free atomic store is all it does.
std::atomic<bool> g_stop_requested{false};
std::atomic<int> g_stop_signal{0};
static_assert(std::atomic<bool>::is_always_lock_free && std::atomic<int>::is_always_lock_free);
extern "C" void on_stop_signal(int sig) {
    g_stop_signal = sig;
    g_stop_requested = true;
    std::signal(sig, SIG_DFL);
}

/// Installs the handler for the lifetime of a run and puts the old ones back after it.
class StopSignals {
  public:
    explicit StopSignals(bool install) : installed_(install) {
        g_stop_signal = 0;
        g_stop_requested = false;
        if (!installed_) return;
        old_int_ = std::signal(SIGINT, on_stop_signal);
        old_term_ = std::signal(SIGTERM, on_stop_signal);
    }
    ~StopSignals() {
        if (!installed_) return;
        std::signal(SIGINT, old_int_);
        std::signal(SIGTERM, old_term_);
    }
    StopSignals(const StopSignals&) = delete;
    StopSignals& operator=(const StopSignals&) = delete;

  private:
    bool installed_;
    void (*old_int_)(int) = SIG_DFL;
    void (*old_term_)(int) = SIG_DFL;
};

/// The newest checkpoint of out that reads; an older one (with a warning) when the newest
/// does not. Throws InputError when none does.
io::Checkpoint newest_checkpoint(const std::string& out, bool quiet) {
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

/// Refuses (InputError) a run whose memory estimate exceeds the memory available, or whose
/// files would not fit in the output folder's free space, before anything is allocated or
/// written. The memory check first uses a bound that needs no particle count, so a scene far
/// too large is refused at once.
void check_resources(const Scene& scene, const std::string& where, const std::string& out, int frames_to_write) {
    const double available = runner::available_memory();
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

/// The output folder made ready: frames of an earlier, longer run removed (they would pass for
/// this run's), each subfolder checked like the folder itself (a file in its place, or no room
/// to create it, is an input error naming it), the scene written.
void prepare_folder(const Scene& scene, const std::string& out, bool resume) {
    io::prepare_output_dir(out);
    std::error_code ec;
    if (!resume) {
        for (const char* sub : {"particles", "surface", "vdb", "preview", "checkpoint", "vtk", "whitewater"})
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
    if (scene.output.particles) io::prepare_output_dir((fs::path(out) / "particles").string());
    if (scene.output.surface.enabled) io::prepare_output_dir((fs::path(out) / "surface").string());
    if (scene.output.vdb) io::prepare_output_dir((fs::path(out) / "vdb").string());
    if (scene.output.preview.enabled) io::prepare_output_dir((fs::path(out) / "preview").string());
    if (scene.output.vtk) io::prepare_output_dir((fs::path(out) / "vtk").string());
    if (scene.output.whitewater.enabled) io::prepare_output_dir((fs::path(out) / "whitewater").string());
    io::prepare_output_dir((fs::path(out) / "checkpoint").string());
    io::write_file_atomic((fs::path(out) / "scene.json").string(), io::scene_to_json(scene));
}

using Snapshot = std::shared_ptr<io::Checkpoint>;

/// One run: its folder, its simulation and what its frames write. The loop is run_frames();
/// each frame's files are written by frame_job() on the output thread.
class Run {
  public:
    Run(const Scene& scene, const RunOptions& o, std::string out) : scene_(scene), o_(o), out_(std::move(out)) {}

    int start() {
        if (!o_.force) check_resources(scene_, where(), out_, scene_.output.frames);
        // Everything is validated before the first byte is written: the preview renderer reads
        // the obstacles' mesh files, a resume its checkpoint.
        if (scene_.output.preview.enabled) renderer_ = std::make_unique<render::PreviewRenderer>(scene_);
        scene_key_ = io::checkpoint_scene_key(scene_);
        io::Checkpoint ck;
        if (o_.resume) ck = open_checkpoint();
        prepare_folder(scene_, out_, o_.resume);
        sim_ = std::make_unique<Simulation>(scene_, o_.resume ? SimulationStart::ForRestore : SimulationStart::Seeded);
        if (o_.resume) restore(std::move(ck));
        bodies_path_ = (fs::path(out_) / "bodies.csv").string();
        if (!sim_->bodies().empty() && bodies_csv_.empty()) bodies_csv_ = io::bodies_csv_header();
        if (!o_.resume) {
            std::error_code ec;
            fs::remove(bodies_path_, ec);
        }
        written_ = o_.resume ? sim_->frame() : sim_->frame() - 1;
        return run_frames();
    }

  private:
    std::string where() const {
        if (o_.resume) return (fs::path(out_) / "scene.json").string();
        return o_.scene_file.empty() ? "<" + scene_.name + ">" : o_.scene_file;
    }

    /// The checkpoint a resume starts from, checked against the scene and the frames asked.
    io::Checkpoint open_checkpoint() {
        io::Checkpoint ck = newest_checkpoint(out_, o_.quiet);
        ck_path_ = (fs::path(out_) / io::checkpoint_name(ck.state.frame)).string();
        if (ck.scene_key != scene_key_)
            throw InputError(ck_path_, "", "written for another scene than " + (fs::path(out_) / "scene.json").string() +
                                               " (its domain, solver, liquids, obstacles or fps differ); run it again instead of resuming");
        if (ck.state.frame > scene_.output.frames)
            throw InputError("--frames", "", "the newest checkpoint is at frame " + std::to_string(ck.state.frame) + ", past the " +
                                                 std::to_string(scene_.output.frames) + " frames asked");
        return ck;
    }

    void restore(io::Checkpoint ck) {
        stats_ = io::StatsCsv(ck.stats_csv, ck_path_);
        bodies_csv_ = ck.bodies_csv;
        try {
            sim_->restore(std::move(ck.state));
        } catch (const InputError& e) {
            throw InputError(ck_path_, "", e.detail);
        }
    }

    /// The state after a frame, copied once: the particles its files are written from, its
    /// checkpoint (whose stats.csv text the output thread fills in) and, for the guards and
    /// stops, the last whole frame.
    Snapshot snapshot() const { return std::make_shared<io::Checkpoint>(io::Checkpoint{sim_->state(), scene_key_, "", "", io::kCheckpointVersion}); }

    /// The next frame's snapshot in the last one's buffers: the output thread is waited for
    /// first (it was to be at the next submit anyway), so the run holds one frame's copy of
    /// the state, not two while the new one is taken.
    void refresh(Snapshot& snap, runner::OutputQueue& queue) const {
        queue.flush();
        if (snap.use_count() != 1) {
            snap = snapshot();
            return;
        }
        sim_->copy_state(snap->state);
        snap->stats_csv.clear();
        snap->bodies_csv.clear();
    }

    /// The state after frame k, the scene it belongs to and stats.csv so far; the last two stay.
    void write_checkpoint(io::Checkpoint& c) {
        c.stats_csv = stats_.text();
        c.bodies_csv = bodies_csv_;
        io::write_checkpoint_file((fs::path(out_) / io::checkpoint_name(c.state.frame)).string(), c);
        const std::vector<int> all = io::checkpoint_frames(out_);
        std::error_code ec;
        for (size_t n = 0; n + 2 < all.size(); ++n) fs::remove(fs::path(out_) / io::checkpoint_name(all[n]), ec);
    }

    /// A frame's files, then its stats.csv row, then (when due) its checkpoint, from its
    /// snapshot (on the output thread). vdb_velocity is the grid velocity the VDB holds, taken
    /// before the next frame changes it.
    std::function<void()> frame_job(FrameStats f, Snapshot snap, std::shared_ptr<surface::CellVelocity> vdb_velocity,
                                    double ms_velocity, bool checkpoint, std::shared_ptr<surface::CellScalar> vdb_pressure) {
        return [this, f, snap, vdb_velocity, ms_velocity, checkpoint, vdb_pressure]() mutable {
            const OutputSettings& output = scene_.output;
            const Particles& state_particles = snap->state.particles;
            // What the surface and the preview are made from: the particles as their file holds
            // them, so `flipsim mesh` and `flipsim render` reading it give the same bytes.
            Particles from_file;
            const Particles* drawn = &state_particles;
            const auto t0 = std::chrono::steady_clock::now();
            if (output.particles && output.particle_format == ParticleFormat::Vdb) {
                from_file = surface::write_particles_vdb((fs::path(out_) / io::particle_frame_name(f.frame, ParticleFormat::Vdb)).string(),
                                                         state_particles, sim_->grid(), output.particle_half_velocity,
                                                         output.particle_affine, output.particle_attributes, f.frame, f.time);
                drawn = &from_file;
            } else if (output.particles) {
                char comment[96];
                std::snprintf(comment, sizeof comment, "flipsim frame %d time %.9g", f.frame, f.time);
                io::write_particles_ply((fs::path(out_) / io::particle_frame_name(f.frame)).string(), state_particles, comment,
                                        output.particle_affine, output.particle_attributes);
            }
            const Particles& particles = *drawn;
            if (output.vtk) {
                io::write_file_atomic((fs::path(out_) / io::vtk_frame_name("particles", f.frame)).string(),
                                      io::encode_particles_vtp(state_particles, output.particle_attributes));
                io::write_file_atomic((fs::path(out_) / "vtk/particles.pvd").string(), io::encode_pvd("particles", f.frame, output.fps));
            }
            f.ms[Stage::Output] += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
            if (output.vdb && !vdb_velocity) {
                // Frame 0 has no grid velocity yet: its "v" comes from the particles (counted
                // with the surface's time, as the grid's is).
                const auto tv = std::chrono::steady_clock::now();
                vdb_velocity = std::make_shared<surface::CellVelocity>(surface::cell_velocity_from_particles(particles, sim_->grid()));
                ms_velocity += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - tv).count();
            }
            if (velocities_leave_copy(vdb_velocity != nullptr)) {
                // The file holds them exactly and nothing below reads them: they leave the copy
                // while the surface is built (12 B a particle, 0.55 GB at 256³), and this frame's
                // checkpoint, or a guard or stop that checkpoints it, reads them back
                // (restore_velocities).
                Particles& kept = snap->state.particles;
                std::vector<float>().swap(kept.vx);
                std::vector<float>().swap(kept.vy);
                std::vector<float>().swap(kept.vz);
                velocities_in_file_ = f.frame;
            }
            surface::SurfaceMesh mesh;
            if (output.surface.enabled || output.vdb) {
                const auto ts = std::chrono::steady_clock::now();
                // Narrow band: the deep liquid's surface below the tracked surface's band.
                Array3<float> banded;
                if (snap->state.deep_phi.count() != 0) band_surface(snap->state.surface, snap->state.deep_phi, sim_->grid(), banded);
                const auto tracked = surface::tracked_surface(banded.count() != 0 ? banded : snap->state.surface, scene_);
                mesh = surface::write_surface_frame(out_, particles, scene_, f.frame, vdb_velocity.get(), vdb_pressure.get(),
                                                    tracked.get());
                if (output.vtk && output.surface.enabled)
                    io::write_file_atomic((fs::path(out_) / "vtk/surface.pvd").string(), io::encode_pvd("surface", f.frame, output.fps));
                f.ms_surface = ms_velocity + std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - ts).count();
            }
            if (output.whitewater.enabled) {
                // From the frame's VDB just written and the previous frame's (whitewater/*.h);
                // after a resume, from the resumed frame's files.
                const auto tw = std::chrono::steady_clock::now();
                whitewater::Counts c;
                if (!whitewater_ || whitewater_->frame() != f.frame - 1) {
                    // A resume of a run that had it off starts it at the resumed frame.
                    whitewater_ = std::make_unique<whitewater::FrameStepper>(out_, scene_, std::max(f.frame - 1, 0), true);
                    if (f.frame == 0) c = whitewater_->write_first();
                }
                if (f.frame > 0) c = whitewater_->step();
                f.whitewater_spray = c.spray, f.whitewater_foam = c.foam, f.whitewater_bubbles = c.bubbles;
                f.ms_whitewater = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - tw).count();
            }
            if (renderer_) {
                // The same mesh (float, as the PLY holds it) or particles `flipsim render` reads back.
                // Its vertex velocities are in its file and the preview does not draw them: they
                // go before Embree's copy of the mesh and its tree are built beside it.
                std::vector<std::array<float, 3>>().swap(mesh.velocities);
                const auto tp = std::chrono::steady_clock::now();
                render::PreviewContent content;
                if (output.surface.enabled) content.liquid = &mesh;
                else content.particles = &particles;
                content.bodies = &snap->state.bodies;
                std::vector<std::array<float, 3>> foam;
                std::vector<uint8_t> foam_type;
                if (whitewater_) {
                    whitewater_->for_preview(foam, foam_type);
                    content.whitewater = &foam;
                    content.whitewater_type = &foam_type;
                }
                render::write_preview_frame(out_, *renderer_, content, f.frame, output.fps);
                f.ms_preview = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - tp).count();
            }
            if (!bodies_csv_.empty()) {
                bodies_csv_ += io::bodies_csv_rows(f.frame, f.time, snap->state.bodies);
                io::write_file_atomic(bodies_path_, bodies_csv_);
            }
            stats_.add(f);
            io::write_file_atomic((fs::path(out_) / "stats.csv").string(), stats_.text());
            written_ = f.frame;
            if (checkpoint) {
                // The surface's memory goes before the velocities come back (the estimate
                // counts one or the other beside the copy).
                mesh = surface::SurfaceMesh{};
                vdb_velocity.reset();
                vdb_pressure.reset();
                restore_velocities(*snap);
                write_checkpoint(*snap);
            }
            snap.reset();  // done with it: the next frame's snapshot reuses its buffers (refresh)
        };
    }

    /// Whether a frame's copy may drop its velocities once its particle file is written: the
    /// PLY holds them as the floats they are, and nothing in the frame's job reads them before
    /// its checkpoint, which reads them back (the vertex velocities without a VDB and the
    /// preview of particles coloured by speed would; the VTK particles and frame 0's VDB
    /// velocity are made before).
    bool velocities_leave_copy(bool grid_velocity) const {
        const OutputSettings& o = scene_.output;
        return o.particles && o.particle_format == ParticleFormat::Ply &&
               (grid_velocity || !(o.surface.enabled || o.vdb)) && !(renderer_ && !o.surface.enabled);
    }

    /// A frame's velocities, back from its particle file when its copy dropped them: for its
    /// checkpoint (on the output thread), or for a guard's or a stop's (after the output queue
    /// flushed: the job that dropped them is done).
    void restore_velocities(io::Checkpoint& c) {
        if (c.state.particles.vx.size() == c.state.particles.size()) return;
        FLIPSIM_CHECK(velocities_in_file_ == c.state.frame, "a frame copy without velocities that its particle file does not hold");
        // A file gone or changed under the run (its folder pulled away, a disk fault) leaves the
        // frame without a checkpoint: the run stops as for a failed write (stopped_by_write).
        const std::string path = (fs::path(out_) / io::particle_frame_name(c.state.frame)).string();
        if (std::FILE* f = std::fopen(path.c_str(), "rb")) std::fclose(f);
        else throw WriteError("cannot read '" + path + "': " + std::strerror(errno) + " (frame " + std::to_string(c.state.frame) +
                              "'s velocities, for its checkpoint)");
        try {
            io::read_particle_velocities(path, c.state.particles);
        } catch (const InputError& e) {
            throw WriteError(std::string("cannot read back frame ") + std::to_string(c.state.frame) + "'s velocities for its checkpoint: " +
                             e.what());
        }
    }

    /// Queues frame f's files (and its checkpoint), with the grid quantities the VDB needs
    /// taken now, before the next frame changes them.
    void submit_frame(runner::OutputQueue& queue, const FrameStats& f, const Snapshot& snap, bool checkpoint) {
        const OutputSettings& output = scene_.output;
        std::shared_ptr<surface::CellVelocity> v;
        double ms_velocity = 0;
        if (output.vdb && f.frame > 0) {
            const auto tv = std::chrono::steady_clock::now();
            v = std::make_shared<surface::CellVelocity>(surface::cell_velocity(sim_->velocity(), sim_->liquid_phi(), sim_->grid()));
            ms_velocity = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - tv).count();
        }
        // The last substep's pressure in the cells it solved for (frame 0 has none yet).
        std::shared_ptr<surface::CellScalar> pressure;
        if (output.vdb && output.vdb_pressure && f.frame > 0 && sim_->last_dt() > 0) {
            pressure = std::make_shared<surface::CellScalar>();
            pressure->grid = sim_->grid();
            const Array3<float> p = sim_->pressure();
            pressure->v.assign(p.data(), p.data() + p.count());
            pressure->active.assign(p.count(), 0);
            for (const uint32_t c : sim_->pressure_cells()) pressure->active[c] = 1;
        }
        queue.submit(frame_job(f, snap, std::move(v), ms_velocity, checkpoint, std::move(pressure)));
    }

    /// A guard stopped frame k: the last whole frame is checkpointed.
    int stopped_by_guard(runner::OutputQueue& queue, runner::Progress& bar, const GuardError& e, const Snapshot& last_good) {
        bar.finish();
        // Said first: finishing the last frame's files may still fail (a full disk).
        std::fprintf(stderr, "flipsim: %s\n", e.what());
        queue.flush();
        restore_velocities(*last_good);
        write_checkpoint(*last_good);
        std::fprintf(stderr, "flipsim: stopped; frame %d, the last good one, is checkpointed. Change what caused it "
                             "(solver.runaway may change in %s) and continue with\n  flipsim run --resume %s\n",
                     last_good->state.frame, (fs::path(out_) / "scene.json").c_str(), out_.c_str());
        return kRunFailed;
    }

    /// A stop (signal, on_frame, the caller's flag) at or within frame k, the last whole frame
    /// checkpointed: `done` is that frame.
    int stopped_on_request(runner::OutputQueue& queue, runner::Progress& bar, int k, int done) {
        queue.flush();
        bar.finish();
        if (o_.quiet) return kRunStopped;
        const int sig = g_stop_signal;
        const char* why = sig == SIGINT ? "interrupted" : sig == SIGTERM ? "terminated" : "stopped";
        if (done == k)
            std::fprintf(stderr, "flipsim: %s at frame %d of %d: frame %d is complete and checkpointed; continue with\n"
                                 "  flipsim run --resume %s\n",
                         why, k, scene_.output.frames, k, out_.c_str());
        else
            std::fprintf(stderr, "flipsim: %s during frame %d of %d: frame %d, the last complete one, is checkpointed; continue with\n"
                                 "  flipsim run --resume %s\n",
                         why, k, scene_.output.frames, done, out_.c_str());
        return kRunStopped;
    }

    /// A full disk or a size limit: what is complete, and how to go on once there is room.
    int stopped_by_write(runner::Progress& bar, const WriteError& e) {
        bar.finish();
        const std::vector<int> saved = io::checkpoint_frames(out_);
        std::fprintf(stderr, "flipsim: %s\nflipsim: stopped; ", e.what());
        if (written_ >= 0) std::fprintf(stderr, "frames up to %d are complete; ", written_);
        if (saved.empty())
            std::fprintf(stderr, "no checkpoint was written yet, so make room and run again\n");
        else
            std::fprintf(stderr, "frame %d is the newest checkpoint. Make room and continue with\n  flipsim run --resume %s\n",
                         saved.back(), out_.c_str());
        return kRunFailed;
    }

    int run_frames() {
        Simulation& sim = *sim_;
        const int first = sim.frame();
        const int last = scene_.output.frames;
        runner::Progress bar(last, !o_.quiet);
        if (!o_.quiet && !bar.enabled())
            std::fprintf(stderr, "flipsim: %s: %zu particles, %dx%dx%d cells, frames %d to %d -> %s\n", scene_.name.c_str(),
                         std::as_const(sim).particles().size(), scene_.resolution.x, scene_.resolution.y, scene_.resolution.z, first, last,
                         out_.c_str());
        StopSignals signals(o_.handle_signals);
        sim.stop_when(&g_stop_requested, o_.stop);
        bool warned = false;
        const int every = scene_.output.checkpoint_every;
        // Declared after everything its jobs use, so that it is gone (its job done) before they are.
        runner::OutputQueue queue(!o_.sync_output);
        try {
            // Frame 0's row; measuring bins the particles, so the snapshot follows it.
            const FrameStats first_row = o_.resume ? FrameStats{} : sim.measure();
            Snapshot last_good = snapshot();
            if (!o_.resume) submit_frame(queue, first_row, last_good, false);
            for (int k = first + 1; k <= last; ++k) {
                FrameStats row;
                try {
                    row = sim.advance_frame();
                } catch (const GuardError& e) {
                    return stopped_by_guard(queue, bar, e, last_good);
                } catch (const StopRequested&) {
                    queue.flush();  // the files queued before the checkpoint
                    restore_velocities(*last_good);
                    write_checkpoint(*last_good);
                    return stopped_on_request(queue, bar, k, last_good->state.frame);
                }
                refresh(last_good, queue);
                const bool go_on = !o_.on_frame || o_.on_frame(k, row);
                const bool stop = !go_on || sim.stop_requested();
                submit_frame(queue, row, last_good, stop || (every > 0 && (k % every == 0 || k == last)));
                if (!row.pressure_converged && !warned && !o_.quiet) {
                    std::fprintf(stderr, "\nflipsim: warning: frame %d: pressure solve stopped at max_iterations (%d) with relative residual %.3g\n",
                                 k, scene_.solver.pressure_max_iterations, row.pressure_residual);
                    warned = true;
                }
                bar.update(k, row.substeps, row.particles);
                if (stop) return stopped_on_request(queue, bar, k, k);
            }
            queue.flush();
        } catch (const WriteError& e) {
            return stopped_by_write(bar, e);
        }
        bar.finish();
        if (renderer_ && scene_.output.preview.movie) {
            const std::string warning = render::make_movie(out_, scene_.output.fps, last);
            if (!warning.empty()) std::fprintf(stderr, "flipsim: warning: %s\n", warning.c_str());
        }
        if (!o_.quiet) std::fprintf(stderr, "flipsim: done: %s\n", out_.c_str());
        return kRunDone;
    }

    Scene scene_;
    const RunOptions& o_;
    std::string out_;
    std::unique_ptr<render::PreviewRenderer> renderer_;
    std::unique_ptr<whitewater::FrameStepper> whitewater_;  ///< on the output thread
    std::string scene_key_, ck_path_, bodies_path_;
    std::unique_ptr<Simulation> sim_;
    io::StatsCsv stats_;
    std::string bodies_csv_;  ///< bodies.csv so far (kept in the checkpoints like stats.csv); empty: no bodies
    int written_ = -1;        ///< the last frame whose files are all written
    int velocities_in_file_ = -1;  ///< the frame whose copy left its velocities in its particle file
};

}  // namespace

int run(const Scene& scene_in, const RunOptions& o) {
    Scene scene = scene_in;
    if (o.frames >= 0) scene.output.frames = o.frames;
    const std::string out = o.out.empty() ? "out/" + scene.name : o.out.string();
    if (o.resume) runner::check_run_folder(out);
    ThreadLimit limit(o.threads);
    Run r(scene, o, out);
    return r.start();
}

}  // namespace flipsim
