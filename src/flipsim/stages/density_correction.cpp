#include "flipsim/stages/density_correction.h"

#include <algorithm>
#include <cmath>

#include "flipsim/core/parallel.h"
#include "flipsim/grid/sample.h"
#include "flipsim/stages/level_set.h"

namespace flipsim {

void particle_density(const Particles& p, const ParticleBins& bins, const GridSpec& g, int ppc,
                      Array3<float>& rho) {
    if (rho.size() != g.n) rho.resize(g.n);
    const Index3 n = g.n;
    const double inv = 1.0 / g.dx;
    parallel_rows(n.y, n.z, [&](int j, int k) {
        for (int i = 0; i < n.x; ++i) {
            if (bins.count(g.cell_index(i, j, k)) == 0) { rho(i, j, k) = 0.0f; continue; }
            const Vec3d c = g.cell_center(i, j, k);
            double s = 0;
            for (int c2 = std::max(k - 1, 0); c2 <= std::min(k + 1, n.z - 1); ++c2)
                for (int b = std::max(j - 1, 0); b <= std::min(j + 1, n.y - 1); ++b) {
                    const uint32_t qb = bins.begin(g.cell_index(std::max(i - 1, 0), b, c2));
                    const uint32_t qe = bins.end(g.cell_index(std::min(i + 1, n.x - 1), b, c2));
                    for (uint32_t q = qb; q < qe; ++q) {
                        const double wx = 1.0 - std::abs(p.x[q] - c.x) * inv;
                        const double wy = 1.0 - std::abs(p.y[q] - c.y) * inv;
                        const double wz = 1.0 - std::abs(p.z[q] - c.z) * inv;
                        if (wx > 0 && wy > 0 && wz > 0) s += wx * wy * wz;
                    }
                }
            rho(i, j, k) = float(s / (ppc * wall_kernel_factor(g, i, j, k)));
        }
    });
}

DensityCorrectionStats correct_particle_density(const GridSpec& g, const FaceWeights& weights,
                                                const DensityCorrectionParams& prm,
                                                DensityScratch& s, Particles& p,
                                                const Array3<float>* open, const SolidStep* solids) {
    DensityCorrectionStats st;
    if (p.empty()) return st;
    bin_particles(p, g, s.bins, s.bin_scratch);
    label_cells(s.bins, g, s.labels);
    if (open) {
        // Empty cells touching a solid are no free surface: were they AIR (λ = 0), the
        // displacement would carry particles into the solid, where the push-out stacks them.
        parallel_for_each(g.cell_count(), [&](size_t c) {
            if (s.labels[c] == kAir && (*open)[c] < 1.0f) s.labels[c] = kSolid;
        }, 16384);
    }
    particle_density(p, s.bins, g, prm.particles_per_cell, s.density);
    // Density error per FLUID cell, on the grid first: most calls find none beyond the dead
    // zone, and then no system needs building.
    const Index3 n = g.n;
    if (s.error.size() != g.n) s.error.resize(g.n);
    if (s.surface.size() != g.n) s.surface.resize(g.n);
    double maxerr = parallel_max(g.cell_count(), [&](size_t c) {
        s.error[c] = 0.0f;
        s.surface[c] = 0;
        if (s.labels[c] != kFluid) return 0.0;
        const auto [i, j, k] = unflat_index(n, c);
        // Deep: every cell of the 3x3x3 neighbourhood is fluid or outside the domain.
        const bool deep = !at_liquid_surface(s.labels, i, j, k);
        s.surface[c] = !deep;
        double rho = s.density[c];
        bool by_solid = false;
        if (open) {
            // Next to an obstacle the trilinear kernel covers some solid: measure against the
            // room it sees, the product of (⅛, ¾, ⅛) per axis weighting each cell's open
            // fraction (walls included, so it replaces wall_kernel_factor). That room is only
            // known roughly, so there only compression is corrected, beyond a wider dead zone;
            // particles do pile up against obstacles, and left alone the pile grows.
            static constexpr double w1[3] = {0.125, 0.75, 0.125};
            double room = 0;
            for (int dk = -1; dk <= 1; ++dk)
                for (int dj = -1; dj <= 1; ++dj)
                    for (int di = -1; di <= 1; ++di) {
                        if (!open->in_bounds(i + di, j + dj, k + dk)) continue;
                        const float o = (*open)(i + di, j + dj, k + dk);
                        by_solid = by_solid || o < 1.0f;
                        room += w1[di + 1] * w1[dj + 1] * w1[dk + 1] * o;
                    }
            if (by_solid) rho *= wall_kernel_factor(g, i, j, k) / std::max(room, 0.1);
        }
        double e = rho - 1.0;
        if (!deep || by_solid) e = std::max(e, 0.0);
        if (by_solid) e = std::max(0.0, e - 0.1);
        // Errors inside the dead zone are the sampling noise of jittered particles, not drift:
        // leaving them alone keeps resting liquid at rest.
        e = e > 0 ? std::max(0.0, e - prm.dead_zone) : std::min(0.0, e + prm.dead_zone);
        s.error[c] = float(e);
        return std::abs(e);
    });
    if (prm.volume_error != 0.0) {
        const double cells = parallel_sum(g.cell_count(), [&](size_t c) { return double(s.surface[c]); });
        if (cells > 0) {
            // e is a density excess: +e·dx³ in a cell pushes that much volume out of it.
            const double add = prm.volume_gain * prm.volume_error / (cells * g.dx * g.dx * g.dx);
            maxerr = std::max(maxerr, parallel_max(g.cell_count(), [&](size_t c) {
                if (!s.surface[c]) return 0.0;
                s.error[c] = float(double(s.error[c]) + add);
                return std::abs(double(s.error[c]));
            }));
        }
    }
    st.max_error = maxerr;
    if (maxerr == 0.0) return st;
    if (s.zero_phi.size() != g.n) s.zero_phi.resize(g.n, 0.0f);
    PoissonOptions opt;
    opt.ghost_fluid = false;  // p = 0 at air centres is enough for a correction
    build_poisson(s.labels, s.zero_phi, weights, opt, s.system);
    const size_t m = s.system.size();
    s.rhs.resize(m);
    for (size_t u = 0; u < m; ++u) s.rhs[u] = double(s.error[s.system.cell_of_unknown[u]]) * g.dx;  // Σ±d = dx ∇·d
    make_compatible(s.system, s.rhs);
    s.lambda.resize(m);
    const SolveResult r = solve_mic0_pcg(s.system, s.rhs, s.lambda, prm.tolerance,
                                         prm.max_iterations, s.pcg);
    st.iterations = r.iterations;
    if (r.iterations == 0) return st;
    // d = -∇λ on faces (closed faces stay 0); subtract_pressure_gradient does exactly that.
    if (s.disp.u.size() != g.face_size(0)) s.disp.resize(g);
    s.disp.fill(0.0f);
    subtract_pressure_gradient(s.system, s.lambda, weights, s.disp);
    const double dmax = prm.max_displacement * g.dx;
    parallel_for_each(p.size(), [&](size_t q) {
        const Vec3d x = p.position(q);
        Vec3d d = sample_velocity(s.disp, g, x);
        if (solids && solids->may_touch(x, x, 2 * g.dx) && solids->phi(x) < 2 * g.dx) {
            const Vec3d n = solids->normal(x, 0.05 * g.dx);
            const double dn = dot(d, n);
            if (dn < 0) d -= n * dn;
        }
        const double len = length(d);
        if (len > dmax) d *= dmax / len;
        p.x[q] += float(d.x);
        p.y[q] += float(d.y);
        p.z[q] += float(d.z);
    }, 4096);
    return st;
}

}  // namespace flipsim
