/// `flipsim figure bunny-blend`: the report's Figure 1. The Stanford bunny of water dropped into
/// a pool, simulated with RK2 advection at flip_ratio 0 (PIC), 0.3, 0.6 and 1 (FLIP), each
/// rendered at the same simulated times from the same camera and composed side by side. The
/// runs are a sweep (runner/sweep.h) in OUT/runs.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>

#include <tbb/parallel_for.h>

#include "cli/commands.h"
#include "cli/guarded.h"
#include "runner/run_folder.h"
#include "flipsim/core/error.h"
#include "flipsim/core/parallel.h"
#include "io/output.h"
#include "io/scene_json.h"
#include "render/figure.h"
#include "render/preview.h"
#include "runner/sweep.h"
#include "io/ply.h"
#include "surface/surface.h"

namespace flipsim::cli {

namespace fs = std::filesystem;

namespace {

std::string ratio_text(double r) {
    char b[32];
    std::snprintf(b, sizeof b, "%.1f", r);
    return b;
}

}  // namespace

int figure_command(const FigureOptions& o) {
    return guarded([&] {
        if (o.name != "bunny-blend")
            throw InputError("figure", "", "unknown figure '" + o.name + "'; expected bunny-blend");
        const std::string scene_file = o.scene.empty() ? std::string(FLIPSIM_SOURCE_DIR) + "/scenes/bunny_drop_64.json" : o.scene;
        const std::vector<double> ratios = {0.0, 0.3, 0.6, 1.0};
        if (o.times.size() < 1 || o.times.size() > 4)
            throw InputError("--times", "", "expected 1 to 4 simulated times in seconds, e.g. 0.2,1.0");
        for (double t : o.times)
            if (!(t >= 0) || t > 1e4) throw InputError("--times", "", "expected times in [0, 10000] s, got " + std::to_string(t));
        std::vector<Scene> scenes;
        for (double r : ratios) {
            std::vector<io::Override> ov = {{"solver.transfer", "flip"}, {"solver.flip_ratio", ratio_text(r)},
                                            {"solver.advection", "rk2"}, {"output.preview.samples", std::to_string(o.samples)}};
            scenes.push_back(io::load_scene_file(scene_file, ov));
        }
        const Scene& base = scenes[0];
        std::vector<int> frames;
        for (double t : o.times) frames.push_back(int(std::lround(t * base.output.fps)));
        std::sort(frames.begin(), frames.end());
        frames.erase(std::unique(frames.begin(), frames.end()), frames.end());
        const int last = frames.back();
        const std::string out = o.out.empty() ? "out/figure_bunny_blend" : o.out;
        ThreadLimit limit(o.threads);
        io::prepare_output_dir(out);
        io::prepare_output_dir((fs::path(out) / "panels").string());
        // The four runs side by side as far as memory allows; each is deterministic at any
        // thread count, so the figure is too.
        // The four runs are a sweep over solver.flip_ratio (runner/sweep.h) in OUT/runs: each a
        // `flipsim run` process writing its particle frames, as many at once as the cores and
        // memory allow, interruptible and resumed as any sweep. Each is deterministic at any
        // thread count, so the figure is too.
        sweep::Definition d;
        d.scene = fs::absolute(scene_file).lexically_normal().string();
        sweep::Vary ratio{"solver.flip_ratio", {}};
        for (double r : ratios) ratio.values.push_back(ratio_text(r));
        d.vary = {ratio};
        d.sets = {"solver.transfer=flip", "solver.advection=rk2", "output.preview.samples=" + std::to_string(o.samples),
                  "output.frames=" + std::to_string(last), "output.particles=true", "output.particle_format=ply",
                  "output.particle_attributes=[]", "output.surface.enabled=false", "output.vdb=false", "output.vtk=false",
                  "output.preview.enabled=false", "output.whitewater.enabled=false"};
        std::error_code ec;
        d.flipsim = fs::read_symlink("/proc/self/exe", ec).string();
        if (ec || d.flipsim.empty()) throw std::runtime_error("cannot find the flipsim program (/proc/self/exe)");
        // Another figure's runs (other --times, --scene or --samples) are replaced.
        sweep::Sweep sw = sweep::prepare(d, (fs::path(out) / "runs").string(), true);
        // A run done for another figure's rows lacks these rows' frames (only those drawn stay).
        for (sweep::Run& r : sw.runs)
            for (int f : frames)
                if (!fs::exists(fs::path(sw.dir) / r.name / io::particle_frame_name(f))) r.status = sweep::Status::Pending;
        const int code = sweep::run(sw, 0, o.quiet);
        if (code != 0) return code;
        // The panels: each run's surface at each row's frame, from its particle frame (the
        // particles-only surface, as the figure has always drawn it), from the same camera.
        std::vector<std::vector<render::Image>> panels(frames.size(), std::vector<render::Image>(ratios.size()));
        tbb::parallel_for(size_t(0), ratios.size() * frames.size(), size_t(1), [&](size_t job) {
            const size_t n = job % ratios.size(), row = job / ratios.size();
            const Scene& s = scenes[n];
            const int frame = frames[row];
            const Particles p = io::read_particles_ply((fs::path(sw.dir) / sw.runs[n].name / io::particle_frame_name(frame)).string());
            const surface::LiquidSurface ls(p, s, frame);
            const surface::SurfaceMesh mesh = ls.mesh();
            render::PreviewContent c;
            c.liquid = &mesh;
            panels[row][n] = render::PreviewRenderer(s).render(c, frame / s.output.fps);
            char name[96];
            std::snprintf(name, sizeof name, "panels/flip_ratio_%s_frame_%04d.png", ratio_text(ratios[n]).c_str(), frame);
            io::write_file_atomic((fs::path(out) / name).string(), render::encode_png(panels[row][n]));
        });
        // Only the frames drawn are kept of the particle caches (a 64³ run writes 5 MB a frame).
        for (const sweep::Run& r : sw.runs)
            for (int k = 0; k <= last; ++k)
                if (!std::binary_search(frames.begin(), frames.end(), k))
                    fs::remove(fs::path(sw.dir) / r.name / io::particle_frame_name(k), ec);
        std::vector<std::string> cols, rows;
        for (double r : ratios)
            cols.push_back("flip_ratio " + ratio_text(r) + (r == 0 ? " (PIC)" : r == 1 ? " (FLIP)" : ""));
        for (int f : frames) {
            char b[48];
            std::snprintf(b, sizeof b, "t = %.2f s", f / base.output.fps);
            rows.push_back(b);
        }
        char title[160];
        std::snprintf(title, sizeof title, "Stanford bunny of water, RK2 advection, %dx%dx%d cells: PIC to FLIP", base.resolution.x,
                      base.resolution.y, base.resolution.z);
        const render::Image fig = render::compose_figure(panels, cols, rows, title);
        const std::string path = (fs::path(out) / "figure1.png").string();
        io::write_file_atomic(path, render::encode_png(fig));
        if (!o.quiet) std::fprintf(stderr, "flipsim: figure: %s (%d x %d)\n", path.c_str(), fig.width, fig.height);
        return 0;
    });
}

}  // namespace flipsim::cli
