#include "flipsim/stages/density_control.h"

#include <algorithm>
#include <cmath>

#include "flipsim/core/parallel.h"
#include "flipsim/grid/sample.h"
#include "flipsim/particles/seeding.h"

namespace flipsim {

DensityControlStats control_particle_density(const GridSpec& g, const DensityControlParams& prm,
                                             const ParticleBins& bins, const CellLabels& labels,
                                             const Array3<float>& phi, const MacVelocity& vel, Particles& p,
                                             DensityControlScratch& s, const Array3<float>* open) {
    DensityControlStats st;
    const size_t cells = g.cell_count();
    const Index3 n = g.n;
    const float depth = float(prm.interior_depth);
    s.add.assign(cells, 0);
    s.remove.assign(cells, 0);
    // Per cell: how many to add or remove (a gather over the labels; no particle is touched).
    parallel_rows(n.y, n.z, [&](int j, int k) {
        for (int i = 0; i < n.x; ++i) {
            const size_t c = g.cell_index(i, j, k);
            if (labels[c] != kFluid) continue;
            const uint32_t count = bins.count(c);
            const float room = open ? (*open)[c] : 1.0f;
            const uint32_t most = uint32_t(std::max(1.0, std::floor(double(prm.max_particles) * room)));
            if (count > most) s.remove[c] = count - most;
            // Interior: a FLUID cell away from the surface, every cell of its 3x3x3
            // neighbourhood inside the grid holds particles.
            else if (room >= 1.0f && count < uint32_t(prm.min_particles) && phi[c] <= -depth &&
                     !at_liquid_surface(labels, i, j, k))
                s.add[c] = uint32_t(prm.min_particles) - count;
        }
    });
    // Thinning: mark the particles with the smallest hashes of each over-full cell.
    s.keep.assign(p.size(), 1);
    const uint64_t key = prm.seed * 0x9e3779b97f4a7c15ull + prm.step;
    parallel_for_each(cells, [&](size_t c) {
        const uint32_t drop = s.remove[c];
        if (!drop) return;
        const uint32_t b = bins.begin(c), cnt = bins.count(c);
        // Rank by hash (ties by rank in the cell): drop the `drop` smallest.
        thread_local std::vector<uint32_t> idx;
        thread_local std::vector<double> h;
        idx.resize(cnt);
        h.resize(cnt);
        for (uint32_t q = 0; q < cnt; ++q) { idx[q] = q; h[q] = hash_uniform(key, c, q); }
        std::sort(idx.begin(), idx.end(), [&](uint32_t a, uint32_t b2) { return h[a] < h[b2] || (h[a] == h[b2] && a < b2); });
        for (uint32_t q = 0; q < drop; ++q) s.keep[b + idx[q]] = 0;
    }, 1024);
    // With attributes, each reseeded particle carries on the liquid around it: it inherits a
    // donor's (age, source, colour), the first particle kept in its cell or, in an empty one,
    // in the first neighbour that has one (an interior cell's neighbours all hold particles).
    const bool inherit = p.attributes() != 0;
    if (inherit) {
        s.donor.assign(cells, UINT32_MAX);
        parallel_for_each(cells, [&](size_t c) {
            if (!s.add[c]) return;
            const auto [i, j, k] = unflat_index(n, c);
            for (int q = 0; q < 27 && s.donor[c] == UINT32_MAX; ++q) {
                const int o = (q + 13) % 27;  // the cell itself first
                const int ni = i + o % 3 - 1, nj = j + (o / 3) % 3 - 1, nk = k + o / 9 - 1;
                if (ni < 0 || nj < 0 || nk < 0 || ni >= n.x || nj >= n.y || nk >= n.z) continue;
                const size_t c2 = g.cell_index(ni, nj, nk);
                for (uint32_t idx = bins.begin(c2); idx < bins.end(c2); ++idx)
                    if (s.keep[idx]) {
                        s.donor[c] = idx;
                        break;
                    }
            }
        }, 1024);
    }
    // Reseeding: offsets of each cell's new particles, in cell order.
    s.add_offset.resize(cells + 1);
    s.add_offset[0] = 0;
    for (size_t c = 0; c < cells; ++c) s.add_offset[c + 1] = s.add_offset[c] + s.add[c];
    const size_t added = s.add_offset[cells];
    for (size_t c = 0; c < cells; ++c) st.thinned += s.remove[c];
    if (inherit && added && st.thinned) {
        // Donors' indices after the compaction.
        s.kept_before.resize(s.keep.size());
        uint32_t k = 0;
        for (size_t q = 0; q < s.keep.size(); ++q) {
            s.kept_before[q] = k;
            k += s.keep[q];
        }
        for (uint32_t& d : s.donor)
            if (d != UINT32_MAX) d = s.kept_before[d];
    }
    if (st.thinned) p.compact(s.keep);
    if (added) {
        const size_t base = p.size();
        p.resize(base + added);
        parallel_for_each(cells, [&](size_t c) {
            const uint32_t a = s.add[c];
            if (!a) return;
            const auto [i, j, k] = unflat_index(n, c);
            for (uint32_t q = 0; q < a; ++q) {
                // Stream 1 << 32 onward keeps these hashes apart from the thinning's.
                const uint64_t id = (uint64_t(1) << 32) + 3 * uint64_t(q);
                // Kept a little inside the cell, so no new particle starts on a face.
                const Vec3d u(0.02 + 0.96 * hash_uniform(key, c, id), 0.02 + 0.96 * hash_uniform(key, c, id + 1),
                              0.02 + 0.96 * hash_uniform(key, c, id + 2));
                const Vec3d x = g.origin + (Vec3d(i, j, k) + u) * g.dx;
                const Vec3d v = sample_velocity(vel, g, x);
                const size_t o = base + s.add_offset[c] + q;
                p.x[o] = float(x.x); p.y[o] = float(x.y); p.z[o] = float(x.z);
                p.vx[o] = float(v.x); p.vy[o] = float(v.y); p.vz[o] = float(v.z);
                if (inherit && s.donor[c] != UINT32_MAX) p.inherit(o, s.donor[c]);
                if (p.affine_enabled()) {  // APIC: the grid's gradient there, as G2P would give it
                    const VelocityStencil vs = velocity_stencil(g, x);
                    for (int comp = 0; comp < 3; ++comp) {
                        double grad[3];
                        sample_component_gradient(vel[comp], comp, vs, grad);
                        for (int d = 0; d < 3; ++d) p.affine[3 * comp + d][o] = float(grad[d] / g.dx);
                    }
                }
            }
        }, 1024);
    }
    st.reseeded = added;
    return st;
}

}  // namespace flipsim
