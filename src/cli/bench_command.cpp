#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <vector>

#include <sys/mman.h>
#include <sys/resource.h>

#include "cli/commands.h"
#include "cli/guarded.h"
#include "flipsim/core/error.h"
#include "flipsim/core/parallel.h"
#include "flipsim/sim/simulation.h"
#include "flipsim/simd/simd.h"
#include "io/scene_json.h"

namespace flipsim::cli {

namespace {
double median(std::vector<double> v) {
    if (v.empty()) return 0;
    std::sort(v.begin(), v.end());
    const size_t n = v.size();
    return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}
/// Peak RSS since the last reset_peak_rss() (Linux: VmHWM, reset through clear_refs), so one
/// resolution's peak is not an earlier one's, nor the triad's arrays'; the process's peak
/// where /proc does not allow that.
double peak_rss_mib() {
    if (FILE* f = std::fopen("/proc/self/status", "r")) {
        char line[256];
        double kib = -1;
        while (std::fgets(line, sizeof line, f))
            if (std::sscanf(line, "VmHWM: %lf kB", &kib) == 1) break;
        std::fclose(f);
        if (kib >= 0) return kib / 1024.0;
    }
    rusage r{};
    getrusage(RUSAGE_SELF, &r);
    return double(r.ru_maxrss) / 1024.0;
}
void reset_peak_rss() {
    if (FILE* f = std::fopen("/proc/self/clear_refs", "w")) {
        std::fputs("5", f);
        std::fclose(f);
    }
}
}  // namespace

namespace {
/// A STREAM-like triad a[i] = b[i] + s·c[i] over three 64 MiB float arrays on the current
/// thread limit, best of 5, in GB/s counted as STREAM does (3 × 4 bytes per element; the
/// write-allocate read of a is not counted).
double triad_gbs() {
    const size_t n = size_t(1) << 24;
    // Mapped and unmapped here, whatever the heap's threshold (main.cpp's mallopt): a heap
    // that kept them would count them in the simulation's peak RSS.
    const size_t bytes = 3 * n * sizeof(float);
    void* mem = mmap(nullptr, bytes, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
    if (mem == MAP_FAILED) return 0.0;
    struct Unmap {
        void* p;
        size_t n;
        ~Unmap() { munmap(p, n); }
    } unmap{mem, bytes};
    float* a = static_cast<float*>(mem);
    float* b = a + n;
    float* c = b + n;
    parallel_chunks(n, 1 << 16, [&](size_t b0, size_t e0) {  // first touch by the threads that use them
        for (size_t i = b0; i < e0; ++i) { a[i] = 0.0f; b[i] = 1.0f; c[i] = 2.0f; }
    });
    double best = 1e30;
    for (int rep = 0; rep < 5; ++rep) {
        const auto t0 = std::chrono::steady_clock::now();
        parallel_chunks(n, 1 << 16, [&](size_t b0, size_t e0) {
            for (size_t i = b0; i < e0; ++i) a[i] = b[i] + 1.5f * c[i];
        });
        best = std::min(best, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    }
    if (a[n / 2] != 4.0f) throw InternalError("the triad computed a wrong value");
    return 3.0 * 4.0 * double(n) / best / 1e9;
}

/// The bytes a stage must at least move once per substep: its inputs read and its outputs
/// written once each, not what its algorithm streams (docs/performance.md derives each line).
/// P particles, C cells, U pressure unknowns, `it` pressure iterations, L extrapolation layers.
double stage_bytes(Stage st, double P, double C, double U, double it, double L) {
    switch (st) {
        case Stage::Binning: return 76 * P + 8 * C;      // positions, cell ids, order; 6 channels permuted
        case Stage::P2G: return 24 * P + 15 * C;         // particles read; 3 face velocities + flags written
        case Stage::Labels: return 9 * C;                // bin starts read; labels + fill written
        case Stage::LevelSet: return 12 * P + 13 * C;    // positions read; labels read, phi, surface written
        case Stage::Save: return 24 * C;                 // the velocity copied
        case Stage::Forces: return 9 * C;                // labels read, v faces read and written
        case Stage::Boundary: return 36 * C;             // face weights read, velocity read and written
        case Stage::Pressure: return it * 110 * U + 45 * C;  // per CG iteration A, 5 vectors, one V-cycle pass; build
        case Stage::Extrapolate: return 2 * L * 30 * C;  // two calls, per layer velocity + flags read and written
        case Stage::G2P: return 48 * P + 24 * C;         // particles read and written; two velocity grids read
        case Stage::PushOut: return 24 * P;              // positions and velocities read, written where pushed
        default: return 0;
    }
}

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
                    "flip_ratio 0.95; fixed dt 1/200 s), %d warm-up + %d timed substeps; particle kernels: %s\n",
                    o.warmup, o.substeps, simd_target());
        std::vector<Row> rows;
        for (int res : o.resolutions)
            for (int threads : thread_counts) {
                ThreadLimit limit(threads);
                const double gbs = triad_gbs();
                reset_peak_rss();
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
                std::vector<double> iters, unknowns, viscous_iters;
                for (int i = 0; i < o.substeps; ++i) {
                    const SubstepStats st = sim.substep(dt);
                    total.push_back(st.ms.total());
                    particle_stages.push_back(st.ms[Stage::P2G] + st.ms[Stage::G2P] + st.ms[Stage::Advect]);
                    for (int k = 0; k < kStageCount; ++k) per[size_t(k)].push_back(st.ms.ms[size_t(k)]);
                    iters.push_back(st.pressure.iterations);
                    viscous_iters.push_back(st.viscosity.iterations);
                    unknowns.push_back(double(st.pressure.unknowns));
                }
                Row row{res, threads, sim.particles().size(), sim.grid().cell_count(), median(total),
                        median(particle_stages), peak_rss_mib()};
                rows.push_back(row);
                const double budget = 120.0 * double(row.particles + row.cells) / 1048576.0;
                std::printf("\n%d^3, %d threads: %zu particles, %zu cells, %.0f fluid cells, pressure iterations %.0f (median), "
                            "peak RSS %.0f MiB (budget 120 B/particle + 120 B/cell: %.0f MiB)\n",
                            res, threads, row.particles, row.cells, median(unknowns), median(iters), row.rss, budget);
                if (sim.viscous())
                    std::printf("  viscosity iterations %.0f (median)\n", median(viscous_iters));
                // Each stage against its memory floor: the bytes it must move at the triad's rate.
                std::printf("  memory bandwidth (triad, %d threads): %.1f GB/s\n", threads, gbs);
                const double bw = gbs > 0 ? gbs : 1e30;  // no floor without a measurement
                std::printf("  %-12s %10s %7s %10s %10s %9s\n", "stage", "median ms", "share", "MB moved", "floor ms",
                            "x floor");
                const double tm = median(total);
                const double L = s.solver.resolved_extrapolation_layers();
                double floor_total = 0;
                for (int k = 0; k < kStageCount; ++k) {
                    const double m = median(per[size_t(k)]);
                    if (Stage(k) == Stage::Output || Stage(k) == Stage::Density) continue;  // not per substep
                    const double bytes = stage_bytes(Stage(k), double(row.particles), double(row.cells),
                                                     median(unknowns), median(iters), L);
                    const double fl = bytes / (bw * 1e9) * 1e3;
                    floor_total += fl;
                    if (bytes > 0)
                        std::printf("  %-12s %10.2f %6.1f%% %10.1f %10.2f %8.1fx\n", std::string(stage_name(Stage(k))).c_str(),
                                    m, tm > 0 ? 100 * m / tm : 0, bytes / 1e6, fl, fl > 0 ? m / fl : 0);
                    else
                        std::printf("  %-12s %10.2f %6.1f%%\n", std::string(stage_name(Stage(k))).c_str(), m,
                                    tm > 0 ? 100 * m / tm : 0);
                }
                std::printf("  %-12s %10.2f %7s %10s %10.2f %8.1fx\n", "substep", tm, "", "", floor_total,
                            floor_total > 0 ? tm / floor_total : 0);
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
