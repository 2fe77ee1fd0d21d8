// Micro-benchmarks of the hot stages on the 64^3 dam break (one substep in, so the state is real).
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cstdlib>
#include <memory>

#include "flipsim/core/parallel.h"
#include "flipsim/sim/simulation.h"
#include "flipsim/stages/advect.h"
#include "flipsim/stages/extrapolate.h"
#include "flipsim/stages/g2p.h"
#include "flipsim/stages/labels.h"
#include "flipsim/stages/level_set.h"
#include "flipsim/pressure/multigrid.h"
#include "flipsim/stages/p2g.h"

using namespace flipsim;

// FLIPSIM_BENCH_THREADS=N runs every benchmark on N worker threads (default: all cores).
static const ThreadLimit g_threads(std::getenv("FLIPSIM_BENCH_THREADS") ? std::atoi(std::getenv("FLIPSIM_BENCH_THREADS")) : 0);

namespace {
Simulation& state(int res) {
    static std::unique_ptr<Simulation> sim;
    static int built = 0;
    if (built != res) {
        Scene s = default_dam_break(res);
        s.solver.fixed_dt = 1.0 / 200;
        sim = std::make_unique<Simulation>(s);
        // FLIPSIM_BENCH_WARMUP=N: N substeps in (default 1, the dam still a column; 150 is the
        // splash, whose surface is many times larger).
        const char* w = std::getenv("FLIPSIM_BENCH_WARMUP");
        const int warmup = w ? std::max(1, std::atoi(w)) : 1;
        for (int i = 0; i < warmup; ++i) sim->substep(1.0 / 200);
        built = res;
    }
    return *sim;
}

/// A copy of the state's particles, binned, with the cell labels built from them.
struct Binned {
    ParticleBins bins;
    BinScratch scratch;
    Particles p;
    CellLabels labels;
    explicit Binned(Simulation& sim) : p(sim.particles()) {
        bin_particles(p, sim.grid(), bins, scratch);
        label_cells(bins, sim.grid(), labels, nullptr, 8);
    }
};
}  // namespace

// Binning the (already nearly sorted) particles of a substep: the counting sort and the
// permutation of every channel.
static void BM_Binning(benchmark::State& st) {
    Simulation& sim = state(int(st.range(0)));
    Binned b(sim);  // binning again re-sorts particles already sorted, as a substep does
    for (auto _ : st) bin_particles(b.p, sim.grid(), b.bins, b.scratch);
}
BENCHMARK(BM_Binning)->Arg(64)->Arg(128)->Unit(benchmark::kMillisecond);

static void BM_P2G(benchmark::State& st) {
    Simulation& sim = state(int(st.range(0)));
    Binned b(sim);
    MacVelocity vel;
    FaceFlags valid;
    for (auto _ : st) particles_to_grid(b.p, b.bins, sim.grid(), vel, valid);
    st.counters["particles"] = double(b.p.size());
}
BENCHMARK(BM_P2G)->Arg(64)->Unit(benchmark::kMillisecond);

// The liquid level set (and volume fractions) in the surface band, from binned particles.
static void BM_LevelSet(benchmark::State& st) {
    Simulation& sim = state(int(st.range(0)));
    Binned b(sim);
    Array3<float> phi, fraction;
    for (auto _ : st)
        build_liquid_phi(b.p, b.bins, b.labels, sim.grid(), LevelSetParams{}, 8, phi, &fraction);
}
BENCHMARK(BM_LevelSet)->Arg(64)->Unit(benchmark::kMillisecond);

// As a substep without obstacles builds it: no volume fractions, only the face band.
static void BM_LevelSetSubstep(benchmark::State& st) {
    Simulation& sim = state(int(st.range(0)));
    Binned b(sim);
    Array3<float> phi;
    for (auto _ : st)
        build_liquid_phi(b.p, b.bins, b.labels, sim.grid(), LevelSetParams{}, 8, phi, nullptr, true);
}
BENCHMARK(BM_LevelSetSubstep)->Arg(64)->Unit(benchmark::kMillisecond);

// The substep's first extrapolation (after P2G; the one after the projection starts from other
// valid faces), from P2G's velocity and flags, which each iteration restores (the copies are
// timed too, about 3 MB at 64^3).
static void BM_Extrapolate(benchmark::State& st) {
    Simulation& sim = state(int(st.range(0)));
    Binned b(sim);
    MacVelocity vel0, vel;
    FaceFlags valid0, valid;
    FaceFlags scratch;
    particles_to_grid(b.p, b.bins, sim.grid(), vel0, valid0);
    const int layers = sim.scene().solver.resolved_extrapolation_layers();
    for (auto _ : st) {
        vel = vel0;
        valid = valid0;
        extrapolate_velocity(layers, sim.grid(), valid, vel, scratch);
    }
    st.counters["layers"] = layers;
}
BENCHMARK(BM_Extrapolate)->Arg(64)->Unit(benchmark::kMillisecond);

static void BM_G2P(benchmark::State& st) {
    Simulation& sim = state(int(st.range(0)));
    Particles p = sim.particles();
    for (auto _ : st) grid_to_particles(sim.velocity(), sim.velocity(), 0.95, sim.grid(), p);
}
BENCHMARK(BM_G2P)->Arg(64)->Unit(benchmark::kMillisecond);

static void BM_AdvectRK2(benchmark::State& st) {
    Simulation& sim = state(int(st.range(0)));
    Particles p = sim.particles();
    for (auto _ : st) advect_particles(sim.velocity(), 1e-6, AdvectionScheme::RK2, sim.grid(), p);
}
BENCHMARK(BM_AdvectRK2)->Arg(64)->Unit(benchmark::kMillisecond);

// The substep's fused G2P and RK2 advection (FLIP 0.95, start positions kept), from the same
// particles every iteration.
static void BM_G2PAdvect(benchmark::State& st) {
    Simulation& sim = state(int(st.range(0)));
    const Particles p0 = sim.particles();
    Particles p = p0, start;
    for (auto _ : st) {
        st.PauseTiming();
        p = p0;
        st.ResumeTiming();
        grid_to_particles_and_advect(sim.velocity(), sim.velocity(), 0.95, 1.0 / 200, AdvectionScheme::RK2,
                                     sim.grid(), p, &start);
    }
}
BENCHMARK(BM_G2PAdvect)->Arg(64)->Unit(benchmark::kMillisecond);

// One multigrid V-cycle (the MGPCG preconditioner) on the substep's pressure system, and
// building its hierarchy, which MGPCG does once per solve. `in_team`: inside one team region
// (with_team), as the pressure stage runs it, its phases in place of the TBB loops' fork-joins.
static void vcycle_bench(benchmark::State& st, bool in_team) {
    Simulation& sim = state(int(st.range(0)));
    const PoissonSystem& A = sim.projection().system;
    MultigridPreconditioner mg;
    mg.build(A);
    std::vector<double> r(A.size(), 1.0), z(A.size());
    auto run = [&] {
        for (auto _ : st) mg.apply(A, r, z);
    };
    if (in_team) with_team(run);
    else run();
    st.counters["unknowns"] = double(A.size());
    st.counters["levels"] = double(mg.levels());
}
static void BM_VCycle(benchmark::State& st) { vcycle_bench(st, false); }
static void BM_VCycleInTeam(benchmark::State& st) { vcycle_bench(st, true); }
BENCHMARK(BM_VCycle)->Arg(64)->Arg(128)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_VCycleInTeam)->Arg(64)->Arg(128)->Unit(benchmark::kMillisecond);

static void BM_MultigridBuild(benchmark::State& st) {
    Simulation& sim = state(int(st.range(0)));
    const PoissonSystem& A = sim.projection().system;
    MultigridPreconditioner mg;
    for (auto _ : st) mg.build(A);
}
BENCHMARK(BM_MultigridBuild)->Arg(64)->Arg(128)->Unit(benchmark::kMillisecond);

// Building the pressure system (unknown numbering, coefficients, air-free regions) and one
// whole MGPCG solve of it from zero.
static void BM_BuildPoisson(benchmark::State& st) {
    Simulation& sim = state(int(st.range(0)));
    PoissonSystem A;
    const ProjectParams pp = sim.project_params(1.0 / 200);
    for (auto _ : st)
        build_poisson(sim.labels(), sim.liquid_phi(), sim.solid_grid().weights, pp.poisson, A);
    st.counters["unknowns"] = double(A.size());
}
BENCHMARK(BM_BuildPoisson)->Arg(64)->Arg(128)->Unit(benchmark::kMillisecond);

// One whole MGPCG solve from zero; `in_team` as in vcycle_bench.
static void mgpcg_bench(benchmark::State& st, bool in_team) {
    Simulation& sim = state(int(st.range(0)));
    const PoissonSystem& A = sim.projection().system;
    const std::vector<double>& b = sim.projection().rhs;
    std::vector<double> x(A.size());
    PcgScratch sc;
    MultigridPreconditioner mg;
    int its = 0;
    auto run = [&] {
        for (auto _ : st) its = solve_mgpcg(A, b, x, 1e-6, 1000, sc, mg).iterations;
    };
    if (in_team) with_team(run);
    else run();
    st.counters["iterations"] = its;
}
static void BM_MgpcgSolve(benchmark::State& st) { mgpcg_bench(st, false); }
static void BM_MgpcgSolveInTeam(benchmark::State& st) { mgpcg_bench(st, true); }
BENCHMARK(BM_MgpcgSolve)->Arg(64)->Arg(128)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_MgpcgSolveInTeam)->Arg(64)->Arg(128)->Unit(benchmark::kMillisecond);

static void BM_Substep(benchmark::State& st) {
    Simulation& sim = state(int(st.range(0)));
    for (auto _ : st) sim.substep(1.0 / 200);
}
BENCHMARK(BM_Substep)->Arg(64)->Unit(benchmark::kMillisecond);
