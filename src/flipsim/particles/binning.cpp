#include "flipsim/particles/binning.h"

#include "flipsim/core/parallel.h"

namespace flipsim {

// The counting sort's histogram and scatter are serial: a two-pass parallel version (by z-slab,
// then by cell within each slab) was measured slower, because the particles arrive nearly
// sorted from the last substep and the serial passes stream through memory.
void bin_particles(Particles& p, const GridSpec& g, ParticleBins& bins, BinScratch& s) {
    const size_t n = p.size();
    const size_t cells = g.cell_count();
    s.cell_of.resize(n);
    parallel_for_each(n, [&](size_t i) {
        const Index3 c = g.cell_of({p.x[i], p.y[i], p.z[i]});
        s.cell_of[i] = uint32_t(g.cell_index(c.x, c.y, c.z));
    }, 16384);

    bins.cell_start.assign(cells + 1, 0);
    for (size_t i = 0; i < n; ++i) ++bins.cell_start[s.cell_of[i] + 1];
    for (size_t c = 0; c < cells; ++c) bins.cell_start[c + 1] += bins.cell_start[c];

    // Stable scatter into sorted order; the running offsets reuse the order buffer's slots.
    s.order.resize(n);
    std::vector<uint32_t>& next = s.cell_of;  // reuse: cell ids are consumed in the same pass
    std::vector<uint32_t>& offset = s.offset;
    offset.assign(bins.cell_start.begin(), bins.cell_start.end() - 1);
    for (size_t i = 0; i < n; ++i) s.order[offset[next[i]]++] = uint32_t(i);
    p.permute(s.order, s.channel);
}

}  // namespace flipsim
