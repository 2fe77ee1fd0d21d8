#include <algorithm>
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

int bench_command(const BenchOptions& o) {
    return guarded([&] {
        ThreadLimit limit(o.threads);
        std::vector<io::Override> ov;
        for (const auto& s : o.sets) ov.push_back(io::parse_override(s));
        std::printf("flipsim bench: dam break (liquid x<0.4, y<0.8, full z; 8 particles/cell; "
                    "flip_ratio 0.95; fixed dt 1/200 s), %d threads, %d warm-up + %d timed substeps\n",
                    o.threads > 0 ? o.threads : default_thread_count(), o.warmup, o.substeps);
        for (int res : o.resolutions) {
            Scene s = o.scene.empty() ? default_dam_break(res) : io::load_scene_file(o.scene, ov);
            if (o.scene.empty()) {
                s.name = "bench_dam_break";
                s.solver.fixed_dt = 1.0 / 200.0;
                s.solver.flip_ratio = 0.95;
                s.solver.particles_per_cell = 8;
                if (!ov.empty()) s = io::parse_scene(io::scene_to_json(s), "<bench>", ov);
            } else {
                s.resolution = {res, res, res};
                s.domain_max = s.domain_min + (s.domain_max - s.domain_min);
            }
            Simulation sim(s);
            const double dt = s.solver.fixed_dt ? *s.solver.fixed_dt : 1.0 / 200.0;
            for (int i = 0; i < o.warmup; ++i) sim.substep(dt);
            std::vector<double> total;
            std::vector<std::vector<double>> per(kStageCount);
            std::vector<double> iters, unknowns;
            for (int i = 0; i < o.substeps; ++i) {
                const SubstepStats st = sim.substep(dt);
                total.push_back(st.ms.total());
                for (int k = 0; k < kStageCount; ++k) per[size_t(k)].push_back(st.ms.ms[size_t(k)]);
                iters.push_back(st.pressure.iterations);
                unknowns.push_back(double(st.pressure.unknowns));
            }
            std::printf("\n%d^3: %zu particles, %zu cells, %.0f fluid cells, pressure iterations %.0f (median), peak RSS %.0f MiB\n",
                        res, sim.particles().size(), sim.grid().cell_count(), median(unknowns), median(iters), peak_rss_mib());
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
        return 0;
    });
}

}  // namespace flipsim::cli
