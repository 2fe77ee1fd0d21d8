#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>

#include "cli/commands.h"
#include "cli/guarded.h"
#include "cli/progress.h"
#include "flipsim/core/error.h"
#include "flipsim/core/parallel.h"
#include "flipsim/sim/memory_estimate.h"
#include "flipsim/sim/simulation.h"
#include "io/output.h"
#include "io/ply.h"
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

int run_command(const RunOptions& o) {
    return guarded([&] {
        Scene scene = load(o.scene, o.sets);
        if (o.frames >= 0) scene.output.frames = o.frames;
        if (o.dry_run) {
            ThreadLimit limit(o.threads);
            const MemoryEstimate m = estimate_memory(scene);
            const double mib = 1.0 / (1024.0 * 1024.0);
            std::printf("%s: %dx%dx%d cells, %zu particles, about %zu liquid cells\n", scene.name.c_str(),
                        scene.resolution.x, scene.resolution.y, scene.resolution.z, m.particles, m.liquid_cells);
            std::printf("estimated peak memory: %.0f MiB (particles %.0f, grids %.0f, pressure solve %.0f, surface output %.0f, program %.0f MiB)\n",
                        m.peak_bytes * mib, m.particle_bytes * mib, m.grid_bytes * mib, m.solver_bytes * mib,
                        m.surface_bytes * mib, m.fixed_bytes * mib);
            return 0;
        }
        const std::string out = o.out.empty() ? "out/" + scene.name : o.out;
        ThreadLimit limit(o.threads);
        // Everything is validated before the first byte is written: the preview renderer
        // reads the obstacles' mesh files.
        const PreviewSettings& preview = scene.output.preview;
        std::unique_ptr<render::PreviewRenderer> renderer;
        if (preview.enabled) renderer = std::make_unique<render::PreviewRenderer>(scene);
        io::prepare_output_dir(out);
        namespace fs = std::filesystem;
        // Frames of an earlier, longer run in the same folder would pass for this run's.
        std::error_code ec;
        for (const char* sub : {"particles", "surface", "vdb", "preview"})
            for (const auto& e : fs::directory_iterator(fs::path(out) / sub, ec)) {
                const std::string name = e.path().filename().string();
                const std::string ext = e.path().extension().string();
                if (name.rfind("frame_", 0) == 0 && (ext == ".ply" || ext == ".obj" || ext == ".vdb" || ext == ".png" || ext == ".tmp"))
                    fs::remove(e.path(), ec);
            }
        fs::remove(fs::path(out) / "preview.mp4", ec);
        if (scene.output.particles) fs::create_directories(fs::path(out) / "particles");
        if (scene.output.surface.enabled) fs::create_directories(fs::path(out) / "surface");
        if (scene.output.vdb) fs::create_directories(fs::path(out) / "vdb");
        if (preview.enabled) fs::create_directories(fs::path(out) / "preview");
        io::write_file_atomic((fs::path(out) / "scene.json").string(), io::scene_to_json(scene));

        Simulation sim(scene);
        io::StatsCsv stats;
        const std::string stats_path = (fs::path(out) / "stats.csv").string();
        auto write_frame = [&](FrameStats f) {
            const auto t0 = std::chrono::steady_clock::now();
            if (scene.output.particles) {
                char comment[96];
                std::snprintf(comment, sizeof comment, "flipsim frame %d time %.9g", f.frame, f.time);
                io::write_file_atomic((fs::path(out) / io::particle_frame_name(f.frame)).string(),
                                      io::encode_particles_ply(sim.particles(), comment));
            }
            f.ms[Stage::Output] += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
            surface::SurfaceMesh mesh;
            if (scene.output.surface.enabled || scene.output.vdb) {
                const auto ts = std::chrono::steady_clock::now();
                // Frame 0 has no grid velocity yet: its "v" comes from the particles.
                surface::CellVelocity v;
                if (scene.output.vdb)
                    v = f.frame == 0 ? surface::cell_velocity_from_particles(sim.particles(), sim.grid())
                                     : surface::cell_velocity(sim.velocity(), sim.liquid_phi(), sim.grid());
                mesh = surface::write_surface_frame(out, sim.particles(), scene, f.frame, scene.output.vdb ? &v : nullptr);
                f.ms_surface = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - ts).count();
            }
            if (renderer) {
                // The same mesh (float, as the PLY holds it) or particles `flipsim render` reads back.
                const auto tp = std::chrono::steady_clock::now();
                render::PreviewContent content;
                if (scene.output.surface.enabled) content.liquid = &mesh;
                else content.particles = &sim.particles();
                render::write_preview_frame(out, *renderer, content, f.frame, scene.output.fps);
                f.ms_preview = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - tp).count();
            }
            stats.add(f);
            io::write_file_atomic(stats_path, stats.text());
            return f;
        };
        Progress bar(scene.output.frames, !o.quiet);
        if (!o.quiet && !bar.enabled())
            std::fprintf(stderr, "flipsim: %s: %zu particles, %dx%dx%d cells, %d frames -> %s\n",
                         scene.name.c_str(), sim.particles().size(), scene.resolution.x,
                         scene.resolution.y, scene.resolution.z, scene.output.frames, out.c_str());
        write_frame(sim.measure());
        bool warned = false;
        for (int k = 1; k <= scene.output.frames; ++k) {
            const FrameStats f = write_frame(sim.advance_frame());
            if (!f.pressure_converged && !warned && !o.quiet) {
                std::fprintf(stderr, "\nflipsim: warning: frame %d: pressure solve stopped at max_iterations (%d) with relative residual %.3g\n",
                             k, scene.solver.pressure_max_iterations, f.pressure_residual);
                warned = true;
            }
            bar.update(k, f.substeps, f.particles);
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
