#include <cstdio>
#include <filesystem>
#include <iostream>

#include "cli/commands.h"
#include "cli/guarded.h"
#include "runner/run_folder.h"
#include "flipsim/core/error.h"
#include "flipsim/core/parallel.h"
#include "flipsim/sim/memory_estimate.h"
#include "flipsim/run.h"
#include "flipsim/sim/simulation.h"

namespace flipsim::cli {

namespace {

/// The scene file (or the built-in dam break) with --set overrides, its warnings said.
Scene load(const std::string& path, const std::vector<std::string>& sets) {
    Scene s = path.empty() ? flipsim::default_scene(sets) : flipsim::load_scene(path, sets);
    for (const std::string& w : s.warnings) std::fprintf(stderr, "flipsim: %s\n", w.c_str());
    return s;
}

}  // namespace

int run_command(const RunOptions& o) {
    return guarded([&] {
        namespace fs = std::filesystem;
        const bool resume = !o.resume.empty();
        if (resume && (!o.scene.empty() || !o.sets.empty() || !o.out.empty()))
            throw InputError("--resume", "", "takes the run's output folder alone (its scene.json is the scene); "
                                             "only --frames, --threads and --quiet go with it");
        if (resume) runner::check_run_folder(o.resume);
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
        // The run itself is the library's (flipsim/run.h); the CLI shows progress and owns the signals.
        flipsim::RunOptions r;
        r.out = resume ? o.resume : o.out;
        r.threads = o.threads;
        r.resume = resume;
        r.quiet = o.quiet;
        r.force = o.force;
        r.sync_output = o.sync_output;
        r.handle_signals = true;
        r.scene_file = resume ? "" : o.scene.empty() ? "<built-in dam_break>" : o.scene;
        return flipsim::run(scene, r);
    });
}

int validate_command(const ValidateOptions& o) {
    return guarded([&] {
        const Scene scene = load(o.scene, o.sets);
        std::cout << flipsim::scene_to_json(scene);
        const GridSpec g = scene.grid();
        std::fprintf(stderr, "flipsim: %s is valid: %dx%dx%d cells of %.6g m\n",
                     o.scene.empty() ? "<built-in dam_break>" : o.scene.c_str(), g.n.x, g.n.y, g.n.z, g.dx);
        return 0;
    });
}

}  // namespace flipsim::cli
