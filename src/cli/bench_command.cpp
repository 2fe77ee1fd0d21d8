#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include <sys/resource.h>

#include "cli/commands.h"
#include "cli/guarded.h"
#include "flipsim/core/error.h"
#include "flipsim/core/parallel.h"
#include "flipsim/sim/simulation.h"
#include "io/scene_json.h"

namespace flipsim::cli {

namespace {
double median(std::vector<double> v) {
    if (v.empty()) return 0;
    std::sort(v.begin(), v.end());
    const size_t n = v.size();
    return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}
double peak_rss_mib() {
    rusage r{};
    getrusage(RUSAGE_SELF, &r);
    return double(r.ru_maxrss) / 1024.0;
}
}  // namespace

namespace {
struct Row {
    int res = 0, threads = 0;
    size_t particles = 0, cells = 0;
    double substep = 0, particle_stages = 0, rss = 0;
};
}  // namespace

int bench_command(const BenchOptions& o) {
    return guarded([&] {
        std::vector<io::Override> ov;
        for (const auto& s : o.sets) ov.push_back(io::parse_override(s));
        std::vector<int> thread_counts;
        for (int t : o.threads) thread_counts.push_back(t > 0 ? t : default_thread_count());
        std::printf("flipsim bench: dam break (liquid x<0.4, y<0.8, full z; 8 particles/cell; "
                    "flip_ratio 0.95; fixed dt 1/200 s), %d warm-up + %d timed substeps\n", o.warmup, o.substeps);
        std::vector<Row> rows;
        for (int res : o.resolutions)
            for (int threads : thread_counts) {
                ThreadLimit limit(threads);
                Scene s = o.scene.empty() ? default_dam_break(res) : io::load_scene_file(o.scene, ov);
                if (o.scene.empty()) {
                    s.name = "bench_dam_break";
                    s.solver.fixed_dt = 1.0 / 200.0;
                    s.solver.flip_ratio = 0.95;
                    s.solver.particles_per_cell = 8;
                    if (!ov.empty()) s = io::parse_scene(io::scene_to_json(s), "<bench>", ov);
                } else {
                    s.resolution = {res, res, res};
                }
                Simulation sim(s);
                const double dt = s.solver.fixed_dt ? *s.solver.fixed_dt : 1.0 / 200.0;
                for (int i = 0; i < o.warmup; ++i) sim.substep(dt);
                std::vector<double> total, particle_stages;
                std::vector<std::vector<double>> per(kStageCount);
                std::vector<double> iters, unknowns;
                for (int i = 0; i < o.substeps; ++i) {
                    const SubstepStats st = sim.substep(dt);
                    total.push_back(st.ms.total());
                    particle_stages.push_back(st.ms[Stage::P2G] + st.ms[Stage::G2P] + st.ms[Stage::Advect]);
                    for (int k = 0; k < kStageCount; ++k) per[size_t(k)].push_back(st.ms.ms[size_t(k)]);
                    iters.push_back(st.pressure.iterations);
                    unknowns.push_back(double(st.pressure.unknowns));
                }
                Row row{res, threads, sim.particles().size(), sim.grid().cell_count(), median(total),
                        median(particle_stages), peak_rss_mib()};
                rows.push_back(row);
                const double budget = 120.0 * double(row.particles + row.cells) / 1048576.0;
                std::printf("\n%d^3, %d threads: %zu particles, %zu cells, %.0f fluid cells, pressure iterations %.0f (median), "
                            "peak RSS %.0f MiB (budget 120 B/particle + 120 B/cell: %.0f MiB)\n",
                            res, threads, row.particles, row.cells, median(unknowns), median(iters), row.rss, budget);
                std::printf("  %-12s %10s %7s\n", "stage", "median ms", "share");
                const double tm = median(total);
                for (int k = 0; k < kStageCount; ++k) {
                    const double m = median(per[size_t(k)]);
                    if (Stage(k) == Stage::Output || Stage(k) == Stage::Density) continue;  // not per substep
                    std::printf("  %-12s %10.2f %6.1f%%\n", std::string(stage_name(Stage(k))).c_str(), m, tm > 0 ? 100 * m / tm : 0);
                }
                std::printf("  %-12s %10.2f\n", "substep", tm);
                std::fflush(stdout);
            }
        // Summary: time per substep by resolution and thread count, the speed-up of the last
        // thread count over the first, and how time grows with the cell count.
        std::printf("\nsummary: median ms per substep\n  %6s %10s %10s", "res", "cells", "particles");
        for (int t : thread_counts) std::printf("  %7d thr", t);
        if (thread_counts.size() > 1) std::printf("  %8s %14s", "speed-up", "particle stages");
        std::printf("\n");
        for (size_t r = 0; r < rows.size(); r += thread_counts.size()) {
            std::printf("  %6d %10zu %10zu", rows[r].res, rows[r].cells, rows[r].particles);
            for (size_t t = 0; t < thread_counts.size(); ++t) std::printf("  %11.1f", rows[r + t].substep);
            if (thread_counts.size() > 1) {
                const Row& a = rows[r];
                const Row& b = rows[r + thread_counts.size() - 1];
                std::printf("  %7.2fx %13.2fx", a.substep / b.substep, a.particle_stages / b.particle_stages);
            }
            std::printf("\n");
        }
        for (size_t t = 0; t < thread_counts.size(); ++t)
            for (size_t r = thread_counts.size(); r < rows.size(); r += thread_counts.size()) {
                const Row& a = rows[r - thread_counts.size() + t];
                const Row& b = rows[r + t];
                std::printf("  scaling %d^3 -> %d^3, %d threads: time grows as cells^%.2f\n", a.res, b.res, b.threads,
                            std::log(b.substep / a.substep) / std::log(double(b.cells) / double(a.cells)));
            }
        return 0;
    });
}

}  // namespace flipsim::cli
