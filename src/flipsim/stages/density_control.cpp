#include "flipsim/stages/density_control.h"

#include <algorithm>
#include <cmath>

#include "flipsim/core/parallel.h"
#include "flipsim/particles/seeding.h"
#include "flipsim/stages/reseed.h"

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
    if (inherit) find_donors(g, bins, s.add, s.keep, s.donor);
    // Reseeding: offsets of each cell's new particles, in cell order.
    const size_t added = new_particle_offsets(s.add, s.add_offset);
    for (size_t c = 0; c < cells; ++c) st.thinned += s.remove[c];
    if (inherit && added && st.thinned) remap_donors(s.keep, s.kept_before, s.donor);  // after the compaction
    if (st.thinned) p.compact(s.keep);
    if (added) {
        const size_t base = p.size();
        p.resize(base + added);
        parallel_for_each(cells, [&](size_t c) {
            for (uint32_t q = 0; q < s.add[c]; ++q) {
                // Stream 1 << 32 onward keeps these hashes apart from the thinning's.
                const size_t o = base + s.add_offset[c] + q;
                place_new_particle(g, vel, key, c, uint64_t(1) << 32, q, o, p);
                if (inherit && s.donor[c] != UINT32_MAX) p.inherit(o, s.donor[c]);
            }
        }, 1024);
    }
    st.reseeded = added;
    return st;
}

}  // namespace flipsim
