/// `flipsim figure bunny-blend`: the report's Figure 1. The Stanford bunny of water dropped into
/// a pool, simulated with RK2 advection at flip_ratio 0 (PIC), 0.3, 0.6 and 1 (FLIP), each
/// rendered at the same simulated times from the same camera and composed side by side.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <mutex>

#include <tbb/parallel_for.h>

#include "cli/commands.h"
#include "cli/guarded.h"
#include "runner/progress.h"
#include "runner/run_folder.h"
#include "flipsim/core/error.h"
#include "flipsim/core/parallel.h"
#include "flipsim/sim/memory_estimate.h"
#include "flipsim/sim/simulation.h"
#include "io/output.h"
#include "io/scene_json.h"
#include "render/figure.h"
#include "render/preview.h"
#include "surface/surface.h"

namespace flipsim::cli {

using namespace runner;  // the run-folder helpers, the progress bar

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
        const MemoryEstimate est = estimate_memory(base);
        const int side_by_side = int(std::clamp(0.5 * available_memory() / std::max(est.peak_bytes, 1.0), 1.0, 4.0));
        std::vector<std::vector<render::Image>> panels(frames.size(), std::vector<render::Image>(ratios.size()));
        Progress bar(int(ratios.size()) * last, !o.quiet);
        if (!o.quiet && !bar.enabled())
            std::fprintf(stderr, "flipsim: figure bunny-blend: 4 runs of %s to frame %d -> %s\n", scene_file.c_str(), last, out.c_str());
        std::mutex m;
        int done = 0;
        auto one_run = [&](size_t n) {
            const Scene& s = scenes[n];
            Simulation sim(s);
            const render::PreviewRenderer renderer(s);
            auto shoot = [&](int frame) {
                for (size_t row = 0; row < frames.size(); ++row)
                    if (frames[row] == frame) {
                        const surface::LiquidSurface ls(sim.particles(), s, frame);
                        const surface::SurfaceMesh mesh = ls.mesh();
                        render::PreviewContent c;
                        c.liquid = &mesh;
                        panels[row][n] = renderer.render(c, frame / s.output.fps);
                        char name[96];
                        std::snprintf(name, sizeof name, "panels/flip_ratio_%s_frame_%04d.png", ratio_text(ratios[n]).c_str(), frame);
                        io::write_file_atomic((fs::path(out) / name).string(), render::encode_png(panels[row][n]));
                    }
            };
            shoot(0);
            for (int k = 1; k <= last; ++k) {
                const FrameStats f = sim.advance_frame();
                shoot(k);
                std::lock_guard<std::mutex> lock(m);
                bar.update(++done, -1, f.particles);
            }
        };
        for (size_t b = 0; b < ratios.size(); b += size_t(side_by_side))
            tbb::parallel_for(b, std::min(ratios.size(), b + size_t(side_by_side)), size_t(1), one_run);
        bar.finish();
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
