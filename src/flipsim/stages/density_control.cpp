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
    const Index3 n = g.n;
    const float depth = float(prm.interior_depth);
    // Per cell: how many to add or remove (a gather over the labels; no particle is touched),
    // as lists of the cells that need either.
    gather_cells<2>(n, [&](int i, int j, int k, size_t c, std::array<std::vector<CellCount>, 2>& lists) {
        if (labels[c] != kFluid) return;
        const uint32_t count = bins.count(c);
        const float room = open ? (*open)[c] : 1.0f;
        const uint32_t most = uint32_t(std::max(1.0, std::floor(double(prm.max_particles) * room)));
        if (count > most) lists[0].push_back({uint32_t(c), count - most});
        // Interior: a FLUID cell away from the surface, every cell of its 3x3x3
        // neighbourhood inside the grid holds particles.
        else if (room >= 1.0f && count < uint32_t(prm.min_particles) && phi[c] <= -depth &&
                 !at_liquid_surface(labels, i, j, k))
            lists[1].push_back({uint32_t(c), uint32_t(prm.min_particles) - count});
    }, {&s.remove, &s.add});
    // Thinning: mark the particles with the smallest hashes of each over-full cell.
    s.keep.assign(p.size(), 1);
    const uint64_t key = prm.seed * 0x9e3779b97f4a7c15ull + prm.step;
    parallel_for_each(s.remove.size(), [&](size_t e) {
        const size_t c = s.remove[e].cell;
        const uint32_t drop = s.remove[e].count;
        const uint32_t b = bins.begin(c), cnt = bins.count(c);
        // Rank by hash (ties by rank in the cell): drop the `drop` smallest.
        thread_local std::vector<uint32_t> idx;
        thread_local std::vector<double> h;
        idx.resize(cnt);
        h.resize(cnt);
        for (uint32_t q = 0; q < cnt; ++q) { idx[q] = q; h[q] = hash_uniform(key, c, q); }
        std::sort(idx.begin(), idx.end(), [&](uint32_t a, uint32_t b2) { return h[a] < h[b2] || (h[a] == h[b2] && a < b2); });
        for (uint32_t q = 0; q < drop; ++q) s.keep[b + idx[q]] = 0;
    }, 16);
    // With attributes, each reseeded particle carries on the liquid around it: it inherits a
    // donor's (age, source, colour), the first particle kept in its cell or, in an empty one,
    // in the first neighbour that has one (an interior cell's neighbours all hold particles).
    const bool inherit = p.attributes() != 0;
    if (inherit) find_donors(g, bins, s.add, s.keep, s.donor);
    // Reseeding: offsets of each cell's new particles, in cell order.
    const size_t added = new_particle_offsets(s.add, s.add_offset);
    for (const CellCount& r : s.remove) st.thinned += r.count;
    if (inherit && added && st.thinned) remap_donors(s.keep, s.kept_before, s.donor);  // after the compaction
    if (st.thinned) p.compact(s.keep);
    if (added) {
        const size_t base = p.size();
        p.resize(base + added);
        parallel_for_each(s.add.size(), [&](size_t e) {
            const size_t c = s.add[e].cell;
            for (uint32_t q = 0; q < s.add[e].count; ++q) {
                // Stream 1 << 32 onward keeps these hashes apart from the thinning's.
                const size_t o = base + s.add_offset[e] + q;
                place_new_particle(g, vel, key, c, uint64_t(1) << 32, q, o, p);
                if (inherit && s.donor[e] != UINT32_MAX) p.inherit(o, s.donor[e]);
            }
        }, 16);
    }
    st.reseeded = added;
    return st;
}

}  // namespace flipsim
