/// `flipsim mesh OUT_DIR`: rebuilds surface/ and vdb/ from a finished run's particle frames
/// with other surface settings, in parallel over frames, without simulating.
#include <algorithm>
#include <cstdio>
#include <filesystem>

#include "cli/commands.h"
#include "cli/guarded.h"
#include "runner/run_folder.h"
#include "flipsim/core/error.h"
#include "flipsim/core/parallel.h"
#include "flipsim/sim/memory_estimate.h"
#include "io/output.h"
#include "io/scene_json.h"
#include "surface/frame_outputs.h"
#include "surface/particle_vdb.h"

namespace flipsim::cli {

using namespace runner;  // the run-folder helpers, the progress bar

namespace fs = std::filesystem;

int mesh_command(const MeshOptions& o) {
    return guarded([&] {
        const std::string scene_path = (fs::path(o.out_dir) / "scene.json").string();
        const Scene scene = load_run_scene(o.out_dir, o.sets, {"output.surface.", "output.vdb"}, "flipsim mesh");
        if (!scene.output.particles)
            throw InputError(scene_path, "/output/particles", "the run saved no particle frames (output.particles was false), "
                             "and flipsim mesh builds surfaces from them; run again with output.particles true");
        if (!scene.output.surface.enabled && !scene.output.vdb)
            throw InputError("--set", "", "nothing to build: output.surface.enabled and output.vdb are both false");
        const auto [first, last] = parse_frames(o.frames, scene.output.frames);

        ThreadLimit limit(o.threads);
        if (scene.output.surface.enabled) io::prepare_output_dir((fs::path(o.out_dir) / "surface").string());
        if (scene.output.vdb) io::prepare_output_dir((fs::path(o.out_dir) / "vdb").string());
        // vtk/surface_NNNN.vtp are rebuilt with the meshes (vtk/surface.pvd, which lists them, stays).
        if (scene.output.vtk && scene.output.surface.enabled) io::prepare_output_dir((fs::path(o.out_dir) / "vtk").string());
        // Frames run side by side as far as memory allows (each holds its particles and its
        // surface voxels); each frame's own stages are parallel too (TBB nests them).
        const MemoryEstimate est = estimate_memory(scene);
        // (A particle frame with APIC's affine properties holds 15 floats a particle, not 6.)
        const double per_frame =
            est.surface_bytes + ((scene.output.particle_affine ? 96.0 : 60.0) + 2 * attribute_bytes(scene.output.particle_attributes, false)) *
                                    double(est.particles);
        const int side_by_side = int(std::clamp(0.5 * available_memory() / std::max(per_frame, 1.0), 1.0, 1e6));
        return for_each_frame(first, last, side_by_side, o.quiet, "mesh " + o.out_dir, "rebuilt in " + o.out_dir, [&](int frame) {
            const Particles p = surface::read_particle_frame(o.out_dir, frame, scene.output.particle_format);
            // Keep the simulation's velocity when the old VDB has it; else average the particles'.
            surface::CellVelocity v;
            const std::string vdb = (fs::path(o.out_dir) / surface::vdb_frame_name(frame)).string();
            if (scene.output.vdb && !surface::read_vdb_velocity(vdb, scene.grid(), v))
                v = surface::cell_velocity_from_particles(p, scene.grid());
            // And its pressure, which nothing but the simulation can give.
            surface::CellScalar pressure;
            const bool has_pressure = scene.output.vdb && scene.output.vdb_pressure && surface::read_vdb_pressure(vdb, scene.grid(), pressure);
            // And the tracked surface the run's surface was blended with (in the VDB, or beside
            // the mesh without one); a run that wrote none gets the particles' surface.
            surface::TrackedSurface tracked;
            const bool has_tracked =
                scene.solver.level_set.surface_tolerance > 0 &&
                (surface::read_vdb_tracked(vdb, scene.grid(), tracked) ||
                 surface::read_vdb_tracked((fs::path(o.out_dir) / surface::tracked_frame_name(frame)).string(), scene.grid(), tracked));
            // A mesh of the other format would pass for this one's.
            if (scene.output.surface.enabled) {
                const MeshFormat other = scene.output.surface.format == MeshFormat::Ply ? MeshFormat::Obj : MeshFormat::Ply;
                std::error_code e2;
                fs::remove(fs::path(o.out_dir) / surface::surface_frame_name(frame, other), e2);
            }
            surface::write_surface_frame(o.out_dir, p, scene, frame, scene.output.vdb ? &v : nullptr, has_pressure ? &pressure : nullptr,
                                         has_tracked ? &tracked : nullptr);
            return p.size();
        });
    });
}

}  // namespace flipsim::cli
