/// `flipsim render OUT_DIR`: renders or re-renders a finished run's previews from its saved
/// surfaces (or its particles where it saved no surface), without simulating, and rebuilds the
/// movie. The images are the run's own, byte for byte, with the same settings.
#include <algorithm>
#include <cstdio>
#include <filesystem>

#include "cli/commands.h"
#include "cli/guarded.h"
#include "runner/run_folder.h"
#include "flipsim/core/error.h"
#include "flipsim/core/parallel.h"
#include "io/output.h"
#include "io/ply.h"
#include "render/preview_outputs.h"
#include "surface/frame_outputs.h"
#include "whitewater/whitewater_files.h"
#include "surface/mesh_file.h"
#include "surface/particle_vdb.h"

namespace flipsim::cli {

using namespace runner;  // the run-folder helpers, the progress bar

namespace fs = std::filesystem;

int render_command(const RenderOptions& o) {
    return guarded([&] {
        Scene scene = load_run_scene(o.out_dir, o.sets, {"output.preview."}, "flipsim render");
        const auto [first, last] = parse_frames(o.frames, scene.output.frames);
        ThreadLimit limit(o.threads);
        io::prepare_output_dir((fs::path(o.out_dir) / "preview").string());
        const render::PreviewRenderer renderer(scene);
        // Rigid bodies are drawn where bodies.csv has them.
        std::map<int, std::vector<BodyRow>> bodies;
        const std::string bodies_path = (fs::path(o.out_dir) / "bodies.csv").string();
        if (std::any_of(scene.obstacles.begin(), scene.obstacles.end(), [](const Obstacle& b) { return b.rigid(); })) {
            bodies = io::read_bodies_csv(bodies_path);
            size_t rigid = 0;
            for (const Obstacle& b : scene.obstacles) rigid += b.rigid();
            for (int k = first; k <= last; ++k) {
                if (!bodies.count(k)) throw InputError(bodies_path, "", "has no rows for frame " + std::to_string(k));
                if (bodies[k].size() != rigid)
                    throw InputError(bodies_path, "", "has " + std::to_string(bodies[k].size()) + " rows for frame " + std::to_string(k) +
                                                          ", the scene " + std::to_string(rigid) + " rigid bodies");
                for (const BodyRow& r : bodies[k])
                    if (r.obstacle >= scene.obstacles.size() || !scene.obstacles[r.obstacle].rigid())
                        throw InputError(bodies_path, "", "frame " + std::to_string(k) + " has a row for obstacle " +
                                                              std::to_string(r.obstacle) + ", which is not a rigid body of the scene");
            }
        }
        // Frames side by side, two per thread (the PNG encoding of one overlaps the tracing of
        // another), as far as half the available memory allows: a frame holds its mesh (or
        // particles), Embree's copy and tree of it (about 6 times the file) and the image.
        double largest = 0;
        for (int k = first; k <= last; ++k)
            for (const std::string& name : {surface::surface_frame_name(k, MeshFormat::Ply), surface::surface_frame_name(k, MeshFormat::Obj),
                                            io::particle_frame_name(k, scene.output.particle_format)}) {
                std::error_code ec;
                const auto bytes = fs::file_size(fs::path(o.out_dir) / name, ec);
                if (!ec) largest = std::max(largest, double(bytes));
            }
        const double per_frame = 8.0 * largest + 40.0 * scene.output.preview.width * scene.output.preview.height;
        const int side_by_side = int(std::clamp(0.5 * available_memory() / std::max(per_frame, 1.0), 1.0,
                                                2.0 * (o.threads > 0 ? o.threads : default_thread_count())));
        const int code = for_each_frame(first, last, side_by_side, o.quiet, "render " + o.out_dir, "rendered in " + o.out_dir, [&](int frame) {
            // What the run drew: its surface mesh where it saved one, else its particles.
            render::PreviewContent content;
            surface::SurfaceMesh mesh;
            Particles particles;
            const fs::path ply = fs::path(o.out_dir) / surface::surface_frame_name(frame, MeshFormat::Ply);
            const fs::path obj = fs::path(o.out_dir) / surface::surface_frame_name(frame, MeshFormat::Obj);
            const fs::path pts = fs::path(o.out_dir) / io::particle_frame_name(frame, scene.output.particle_format);
            if (fs::exists(ply)) {
                mesh = surface::read_mesh_ply(ply.string());
                content.liquid = &mesh;
            } else if (fs::exists(obj)) {
                mesh = surface::read_mesh_obj(obj.string());
                content.liquid = &mesh;
            } else if (fs::exists(pts)) {
                particles = surface::read_particle_frame(o.out_dir, frame, scene.output.particle_format);
                content.particles = &particles;
            } else {
                throw InputError(ply.string(), "", "missing, and so is " + pts.string() +
                                                      ": nothing to render this frame from (the run saved neither a surface nor particles)");
            }
            if (!bodies.empty()) content.bodies = &bodies.at(frame);
            // And its whitewater, where the run (or `flipsim whitewater`) made it.
            std::vector<std::array<float, 3>> foam;
            std::vector<uint8_t> foam_type;
            const fs::path ww = fs::path(o.out_dir) / whitewater::frame_name(frame);
            if (fs::exists(ww)) {
                const whitewater::Diffuse d = whitewater::read_ply(ww.string());
                foam.resize(d.size());
                for (size_t q = 0; q < d.size(); ++q) foam[q] = {d.x[q], d.y[q], d.z[q]};
                foam_type = d.type;
                content.whitewater = &foam;
                content.whitewater_type = &foam_type;
            }
            render::write_preview_frame(o.out_dir, renderer, content, frame, scene.output.fps);
            return content.liquid ? mesh.positions.size() : particles.size();
        });
        if (code == 0 && scene.output.preview.movie) {
            const std::string warning = render::make_movie(o.out_dir, scene.output.fps, scene.output.frames);
            if (!warning.empty()) std::fprintf(stderr, "flipsim: warning: %s\n", warning.c_str());
        }
        return code;
    });
}

}  // namespace flipsim::cli
