#include "flipsim/stages/project.h"

#include <algorithm>
#include <cmath>

#include "flipsim/core/heap.h"
#include "flipsim/core/parallel.h"
#include "flipsim/grid/operators.h"

namespace flipsim {

namespace {
ProjectStats project_body(const CellLabels& labels, const Array3<float>& liquid_phi,
                          const FaceWeights& weights, const GridSpec& g, const ProjectParams& prm,
                          ProjectScratch& s, MacVelocity& vel, const MacVelocity* solid_velocity,
                          ProjectBodies* bodies);
}  // namespace

ProjectStats project(const CellLabels& labels, const Array3<float>& liquid_phi,
                     const FaceWeights& weights, const GridSpec& g, const ProjectParams& prm,
                     ProjectScratch& s, MacVelocity& vel,
                     const MacVelocity* solid_velocity, ProjectBodies* bodies) {
    // The build, the solve and the update are a few hundred short loops, one after another:
    // one team for all of them (with_team, core/parallel.h).
    ProjectStats st;
    with_team([&] { st = project_body(labels, liquid_phi, weights, g, prm, s, vel, solid_velocity, bodies); });
    return st;
}

namespace {
ProjectStats project_body(const CellLabels& labels, const Array3<float>& liquid_phi,
                          const FaceWeights& weights, const GridSpec& g, const ProjectParams& prm,
                          ProjectScratch& s, MacVelocity& vel, const MacVelocity* solid_velocity,
                          ProjectBodies* bodies) {
    PoissonOptions po = prm.poisson;
    po.dx = g.dx;
    build_poisson(labels, liquid_phi, weights, po, s.system);
    poisson_rhs(s.system, vel, weights, s.rhs, solid_velocity);
    if (prm.solid_source && prm.solid_source->size() == g.n) {
        const float* src = prm.solid_source->data();
        parallel_for_each(s.system.size(), [&](size_t u) { s.rhs[u] -= double(src[s.system.cell_of_unknown[u]]); }, 8192);
        make_compatible(s.system, s.rhs);
    }
    if (bodies && bodies->bodies && !bodies->bodies->empty()) {
        couple_bodies(*bodies->bodies, *bodies->solids, weights, g, prm.density, s.system, s.rhs);
        make_compatible(s.system, s.rhs);
    }
    const size_t m = s.system.size();
    resize_tight(s.pressure, m);
    // q = p·dt/(ρ·dx) scales with dt, so the guess is stored as q/dt. Cells that were not FLUID
    // last time hold 0. Where a cell was FLUID in the last two solves, the guess extrapolates
    // linearly in time (one iteration fewer on the dam break than the last value alone).
    if (s.history_n != g.n) {  // another grid: the per-cell history means nothing here
        s.last_q_per_dt.clear();
        s.prev_q_per_dt.clear();
    }
    // (A non-empty history belongs to this grid: it is cleared above otherwise.)
    const bool guess = prm.warm_start && prm.dt > 0 && !s.last_q_per_dt.empty();
    const bool two = guess && !s.prev_q_per_dt.empty();
    if (guess)
        parallel_for_each(m, [&](size_t u) {
            const size_t c = s.system.cell_of_unknown[u];
            double q = s.last_q_per_dt[c];
            if (two && q != 0.0 && s.prev_q_per_dt[c] != 0.0) q = 2.0 * q - double(s.prev_q_per_dt[c]);
            s.pressure[u] = q * prm.dt;
        }, 8192);
    const bool mg = prm.solver == PressureSolverKind::Mgpcg && multigrid_applicable(s.system);
    const double bmax = max_abs(s.rhs);
    const double tol = prm.residual_floor > 0 && bmax > 0 ? std::max(prm.tolerance, prm.residual_floor / bmax) : prm.tolerance;
    const SolveResult r = mg ? solve_mgpcg(s.system, s.rhs, s.pressure, tol,
                                           prm.max_iterations, s.pcg, s.multigrid, guess)
                             : solve_mic0_pcg(s.system, s.rhs, s.pressure, tol,
                                              prm.max_iterations, s.pcg, guess);
    subtract_pressure_gradient(s.system, s.pressure, weights, vel);
    if (bodies) bodies->changes = body_velocity_changes(s.system, s.pressure);
    if (prm.warm_start && prm.dt > 0) {
        if (!s.last_q_per_dt.empty()) s.prev_q_per_dt.swap(s.last_q_per_dt);
        else s.prev_q_per_dt.clear();
        s.last_q_per_dt.resize(g.cell_count());
        s.history_n = g.n;
        parallel_for_each(g.cell_count(), [&](size_t c) { s.last_q_per_dt[c] = 0.0f; }, 16384);
        parallel_for_each(m, [&](size_t u) {
            s.last_q_per_dt[s.system.cell_of_unknown[u]] = float(s.pressure[u] / prm.dt);
        }, 8192);
    }
    ProjectStats st;
    st.iterations = r.iterations;
    st.residual = r.residual;
    st.converged = r.converged;
    st.unknowns = s.system.size();
    st.rhs_max = bmax;
    return st;
}
}  // namespace

double max_fluid_divergence(const MacVelocity& vel, const CellLabels& labels, const GridSpec& g,
                            const FaceWeights* weights, const MacVelocity* solid) {
    // By rows (no index divisions); the max does not depend on the order.
    const Index3 n = g.n;
    const size_t rows = size_t(n.y) * size_t(n.z);
    return parallel_reduce_chunks(
        rows, 64, 0.0,
        [&](size_t b, size_t e) {
            double m = 0.0;
            for (size_t r = b; r < e; ++r) {
                const int j = int(r % size_t(n.y)), k = int(r / size_t(n.y));
                const uint8_t* lab = &labels(0, j, k);
                if (weights && solid) {
                    for (int i = 0; i < n.x; ++i)
                        if (lab[i] == kFluid) m = std::max(m, std::abs(net_flux(vel, *weights, solid, i, j, k)) / g.dx);
                    continue;
                }
                // divergence()'s terms in its order (each weight 1: exact), from the row's faces.
                const float* u = &vel.u(0, j, k);
                const float* v0 = &vel.v(0, j, k);
                const float* v1 = &vel.v(0, j + 1, k);
                const float* w0 = &vel.w(0, j, k);
                const float* w1 = &vel.w(0, j, k + 1);
                for (int i = 0; i < n.x; ++i) {
                    if (lab[i] != kFluid) continue;
                    const double d = double(u[i + 1]) - double(u[i]) + double(v1[i]) - double(v0[i]) + double(w1[i]) -
                                     double(w0[i]);
                    m = std::max(m, std::abs(d / g.dx));
                }
            }
            return m;
        },
        [](double a, double b2) { return a > b2 ? a : b2; });
}

double pressure_scale(const GridSpec& g, const ProjectParams& prm) {
    return prm.dt > 0 ? prm.density * g.dx / prm.dt : 0.0;
}

Array3<float> pressure_field(const ProjectScratch& s, const GridSpec& g, const ProjectParams& prm) {
    Array3<float> p(g.n, 0.0f);
    const double scale = pressure_scale(g, prm);
    for (size_t u = 0; u < s.system.size(); ++u)
        p[s.system.cell_of_unknown[u]] = float(s.pressure[u] * scale);
    return p;
}

}  // namespace flipsim
