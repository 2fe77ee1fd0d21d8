#include "flipsim/stages/density_correction.h"

#include <algorithm>
#include <cmath>

#include "flipsim/core/heap.h"
#include "flipsim/core/parallel.h"
#include "flipsim/grid/axis_pass.h"
#include "flipsim/grid/sample.h"
#include "flipsim/simd/simd.h"
#if FLIPSIM_HAVE_HWY
#include "flipsim/simd/particle_kernels.h"
#endif
#include "flipsim/stages/level_set.h"
#include "flipsim/stages/narrow_band.h"

namespace flipsim {

void DensityScratch::release() {
    labels = {};
    density = {};
    error = {};
    zero_phi = {};
    room = {};
    tmp = {};
    reach = {};
    surface = {};
    rhs = {};
    lambda = {};
}


void particle_density(const ParticleBins& bins, const GridSpec& g, int ppc, Array3<float>& rho,
                      const Array3<float>* open, Array3<float>* room_scratch, Array3<float>* tmp_scratch,
                      const Array3<uint8_t>* band) {
    Array3<float> own_room, own_tmp;
    Array3<float>& room = room_scratch ? *room_scratch : own_room;
    Array3<float>& tmp = tmp_scratch ? *tmp_scratch : own_tmp;
    if (rho.size() != g.n) rho.resize(g.n);
    if (room.size() != g.n) room.resize(g.n);
    // Narrow band: the deep cells, and the band's grid-liquid cells it has not filled yet, count
    // as seeded, so the band's particles beside them read the density they have.
    auto as_seeded = [&](size_t c) {
        return band && (((*band)[c] & kBandDeep) || (((*band)[c] & kBandGridLiquid) && bins.count(c) == 0));
    };
    parallel_for_each(g.cell_count(), [&](size_t c) {
        rho[c] = as_seeded(c) ? float(ppc) : float(bins.count(c));
        room[c] = open ? (*open)[c] : 1.0f;
    }, 16384);
    // The trilinear kernel's weights at the cell centres around: (⅛, ¾, ⅛) per axis.
    auto smooth = [](float c, const float* lo, const float* hi) {
        double v = 0.75 * c;
        if (lo) v += 0.125 * *lo;
        if (hi) v += 0.125 * *hi;
        return float(v);
    };
    axis_passes(rho, tmp, smooth);
    axis_passes(room, tmp, smooth);
    const float inv = 1.0f / float(std::max(ppc, 1));
    parallel_for_each(g.cell_count(), [&](size_t c) {
        rho[c] = bins.count(c) == 0 && !as_seeded(c) ? 0.0f : rho[c] * inv / std::max(room[c], 0.1f);
    }, 16384);
}

DensityCorrectionStats correct_particle_density(const GridSpec& g, const FaceWeights& weights,
                                                const DensityCorrectionParams& prm,
                                                const ParticleBins& bins, DensityScratch& s, Particles& p,
                                                const Array3<float>* open, const SolidStep* solids,
                                                const Array3<uint8_t>* band) {
    DensityCorrectionStats st;
    if (p.empty()) return st;
    label_cells(bins, g, s.labels);
    if (open) {
        // Empty cells touching a solid are no free surface: were they AIR (λ = 0), the
        // displacement would carry particles into the solid, where the push-out stacks them.
        parallel_for_each(g.cell_count(), [&](size_t c) {
            if (s.labels[c] == kAir && (*open)[c] < 1.0f) s.labels[c] = kSolid;
        }, 16384);
    }
    // The grid's liquid is liquid (λ is not 0 there, and the band's lower edge is no surface).
    if (band) label_grid_liquid(*band, s.labels);
    particle_density(bins, g, prm.particles_per_cell, s.density, open, &s.room, &s.tmp, band);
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
        const double rho = s.density[c];
        // Next to an obstacle the density is measured against the open room the kernel sees
        // (particle_density). That room is only known roughly, so there only compression is
        // corrected, beyond a wider dead zone; particles do pile up against obstacles, and left
        // alone the pile grows.
        bool by_solid = false;
        if (open)
            for (int dk = -1; dk <= 1 && !by_solid; ++dk)
                for (int dj = -1; dj <= 1; ++dj)
                    for (int di = -1; di <= 1; ++di)
                        if (open->in_bounds(i + di, j + dj, k + dk) && (*open)(i + di, j + dj, k + dk) < 1.0f)
                            by_solid = true;
        double e = rho - 1.0;
        if (!deep || by_solid) e = std::max(e, 0.0);
        // The narrow band's deep cells are the grid's: nothing to correct there.
        if (band && ((*band)[c] & kBandDeep)) e = 0.0;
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
    SolveResult r;
    PoissonSystem& system = s.shared_system ? *s.shared_system : s.system;
    with_team([&] {  // short loops one after another, as the pressure's (project.cpp)
        build_poisson(s.labels, s.zero_phi, weights, opt, system);
        const size_t m = system.size();
        resize_tight(s.rhs, m);
        for (size_t u = 0; u < m; ++u) s.rhs[u] = double(s.error[system.cell_of_unknown[u]]) * g.dx;  // Σ±d = dx ∇·d
        make_compatible(system, s.rhs);
        resize_tight(s.lambda, m);
        // The pressure's multigrid-preconditioned CG where it applies (every region touches air).
        PcgScratch& pcg = s.shared_pcg ? *s.shared_pcg : s.pcg;
        MultigridPreconditioner& mg = s.shared_multigrid ? *s.shared_multigrid : s.multigrid;
        r = multigrid_applicable(system)
                ? solve_mgpcg(system, s.rhs, s.lambda, prm.tolerance, prm.max_iterations, pcg, mg)
                : solve_mic0_pcg(system, s.rhs, s.lambda, prm.tolerance, prm.max_iterations, pcg);
    });
    st.iterations = r.iterations;
    if (r.iterations == 0) return st;
    // d = -∇λ on faces (closed faces stay 0); subtract_pressure_gradient does exactly that.
    MacVelocity& disp = s.shared_disp ? *s.shared_disp : s.disp;
    if (disp.u.size() != g.face_size(0)) disp.resize(g);
    disp.fill(0.0f);
    subtract_pressure_gradient(system, s.lambda, weights, disp);
    const double dmax = prm.max_displacement * g.dx;
    // Deep in the liquid the displacement is a smooth, nearly uniform drift with no divergence:
    // particles in cells whose whole trilinear stencil moves less than 1e-4 dx stay put.
    if (s.reach.size() != g.n) s.reach.resize(g.n);
    parallel_rows(n.y, n.z, [&](int j, int k) {
        for (int i = 0; i < n.x; ++i) {
            const float most = std::max({std::abs(disp.u(i, j, k)), std::abs(disp.u(i + 1, j, k)),
                                         std::abs(disp.v(i, j, k)), std::abs(disp.v(i, j + 1, k)),
                                         std::abs(disp.w(i, j, k)), std::abs(disp.w(i, j, k + 1))});
            s.reach(i, j, k) = most;
        }
    });
    axis_passes(s.reach, s.tmp, [](float c, const float* lo, const float* hi) {
        return std::max({c, lo ? *lo : 0.0f, hi ? *hi : 0.0f});
    });
    const float still = float(1e-4 * g.dx);
    // Particle q moves by d, less its part into a solid nearby, at most dmax.
    auto move = [&](uint32_t q, Vec3d d) {
        const Vec3d x = p.position(q);
        if (solids && solids->may_touch(x, x, 2 * g.dx) && solids->phi(x) < 2 * g.dx) {
            const Vec3d nrm = solids->normal(x, 0.05 * g.dx);
            const double dn = dot(d, nrm);
            if (dn < 0) d -= nrm * dn;
        }
        const double len = length(d);
        if (len > dmax) d *= dmax / len;
        p.x[q] += float(d.x);
        p.y[q] += float(d.y);
        p.z[q] += float(d.z);
    };
    auto moves = [&](size_t c) { return bins.count(c) > 0 && s.reach[c] >= still; };
#if FLIPSIM_HAVE_HWY
    if (simd_enabled()) {
        // The displacements of each run of moving cells' particles (consecutive in the arrays)
        // sampled as G2P samples, vectorized, then moved one by one.
        simd::G2PArgs a;
        simd::set_velocity(a, disp, g, 0.0);
        a.x = p.x.data(); a.y = p.y.data(); a.z = p.z.data();
        parallel_chunks(g.cell_count(), 512, [&](size_t c0, size_t c1) {
            thread_local std::vector<float> buf;
            for (size_t c = c0; c < c1;) {
                if (!moves(c)) { ++c; continue; }
                size_t e = c + 1;
                while (e < c1 && moves(e)) ++e;
                const uint32_t qb = bins.begin(c), qe = bins.end(e - 1), count = qe - qb;
                if (buf.size() < 3 * size_t(count)) buf.resize(3 * size_t(count));
                float* const out[3] = {buf.data(), buf.data() + count, buf.data() + 2 * size_t(count)};
                simd::sample_mac(a, qb, qe, out);
                for (uint32_t q = qb; q < qe; ++q)
                    move(q, Vec3d(out[0][q - qb], out[1][q - qb], out[2][q - qb]));
                c = e;
            }
        });
        return st;
    }
#endif
    parallel_for_each(g.cell_count(), [&](size_t c) {
        if (!moves(c)) return;
        for (uint32_t q = bins.begin(c); q < bins.end(c); ++q) move(q, sample_velocity(disp, g, p.position(q)));
    }, 512);
    return st;
}

}  // namespace flipsim
