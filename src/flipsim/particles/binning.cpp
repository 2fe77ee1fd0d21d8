#include "flipsim/particles/binning.h"

#include <algorithm>
#include <atomic>

#include "flipsim/core/heap.h"
#include "flipsim/core/parallel.h"
#include "flipsim/simd/simd.h"
#if FLIPSIM_HAVE_HWY
#include "flipsim/simd/particle_kernels.h"
#endif

namespace flipsim {

namespace {
constexpr size_t kGrain = 16384;   // particles per chunk of the parallel passes
constexpr size_t kMoverShare = 32; // more than 1 in 32 particles changed cells: the full sort

void cells_of(const Particles& p, const GridSpec& g, std::vector<uint32_t>& cell_of) {
    resize_tight(cell_of, p.size());
#if FLIPSIM_HAVE_HWY
    if (simd_enabled()) {
        const double origin[3] = {g.origin.x, g.origin.y, g.origin.z};
        const int n[3] = {g.n.x, g.n.y, g.n.z};
        parallel_chunks(p.size(), kGrain, [&](size_t b, size_t e) {
            simd::cells_of(p.x.data(), p.y.data(), p.z.data(), b, e, origin, g.dx, n, cell_of.data());
        });
        return;
    }
#endif
    parallel_for_each(p.size(), [&](size_t i) {
        const Index3 c = g.cell_of({p.x[i], p.y[i], p.z[i]});
        cell_of[i] = uint32_t(g.cell_index(c.x, c.y, c.z));
    }, kGrain);
}

/// The stable counting sort of all particles by cell_of: order and cell_start. Serial, but both
/// passes stream: the particles arrive nearly sorted.
void full_sort(size_t cells, ParticleBins& bins, BinScratch& s) {
    const size_t n = s.cell_of.size();
    bins.cell_start.assign(cells + 1, 0);
    for (size_t i = 0; i < n; ++i) ++bins.cell_start[s.cell_of[i] + 1];
    for (size_t c = 0; c < cells; ++c) bins.cell_start[c + 1] += bins.cell_start[c];
    resize_tight(s.order, n);
    std::vector<uint32_t>& offset = s.offset;
    offset.assign(bins.cell_start.begin(), bins.cell_start.end() - 1);
    for (size_t i = 0; i < n; ++i) s.order[offset[s.cell_of[i]]++] = uint32_t(i);
}

/// The full sort's order from the last sort's bins (`bins` on entry, made for these n
/// particles in their order), sorting again only the particles that changed cells. Returns the
/// number of movers, or -1 (nothing written) when so many moved that the full sort is cheaper
/// (its passes stream through nearly sorted particles at memory speed; so does this one, and it
/// only wins by what it leaves out: everything, when no particle moved).
///
/// Why it is exact: slot i belongs to cell slot(i), the cell whose old range [prev[c], prev[c+1])
/// holds i, non-decreasing in i. The stayers (cell_of[i] == slot(i)) are therefore in cell
/// order already, and in index order within a cell. The movers are counting-sorted stably by
/// their new cell, so they too are in index order within a cell. Merging the two by index within
/// each cell gives each cell's particles in index order: the stable sort's order. A cell that
/// no particle left or entered keeps its run, shifted by what the cells before it gained or lost.
long incremental_sort(size_t cells, ParticleBins& bins, BinScratch& s) {
    const size_t n = s.cell_of.size();
    const uint32_t* const cell = s.cell_of.data();
    const uint32_t* const prev = bins.cell_start.data();
    auto stays = [&](size_t i) { return prev[cell[i]] <= i && i < prev[cell[i] + 1]; };
    auto slot_cell = [&](size_t i) {  // the c with prev[c] <= i < prev[c + 1]
        return uint32_t(std::upper_bound(prev, prev + cells + 1, uint32_t(i)) - prev - 1);
    };
    const size_t chunks = (n + kGrain - 1) / kGrain;
    s.chunk_movers.assign(chunks + 1, 0);
    std::atomic<bool> too_many{false};
    parallel_chunks(n, kGrain, [&](size_t b, size_t e) {
        const size_t limit = (e - b) / kMoverShare;
        uint32_t m = 0;
        for (size_t i = b; i < e; ++i) {
            m += !stays(i);
            if (m > limit) {  // the full sort will do; no need to count the rest
                too_many.store(true, std::memory_order_relaxed);
                return;
            }
        }
        s.chunk_movers[b / kGrain + 1] = m;
    });
    if (too_many.load()) return -1;
    for (size_t c = 0; c < chunks; ++c) s.chunk_movers[c + 1] += s.chunk_movers[c];
    const size_t m = s.chunk_movers[chunks];
    if (m == 0) return 0;

    // The movers in index order (each chunk writes its own range), with the cell they left.
    s.movers.resize(m);
    s.left.resize(m);
    parallel_chunks(n, kGrain, [&](size_t b, size_t e) {
        uint32_t o = s.chunk_movers[b / kGrain];
        for (size_t i = b; i < e; ++i)
            if (!stays(i)) {
                s.movers[o] = uint32_t(i);
                s.left[o++] = slot_cell(i);
            }
    });
    // Per cell: the movers entering it (counted in offset), entered minus left, and whether
    // anything changed there.
    s.offset.assign(cells + 1, 0);
    s.touched.assign(cells, 0);
    s.delta.assign(cells, 0);
    for (size_t k = 0; k < m; ++k) {
        const uint32_t to = cell[s.movers[k]], from = s.left[k];
        ++s.offset[to + 1];
        ++s.delta[to];
        --s.delta[from];
        s.touched[to] = s.touched[from] = 1;
    }
    std::vector<uint32_t>& start = s.new_start;
    start.resize(cells + 1);
    start[0] = 0;
    s.touched_cells.clear();
    for (size_t c = 0; c < cells; ++c) {
        start[c + 1] = uint32_t(int64_t(start[c]) + (prev[c + 1] - prev[c]) + s.delta[c]);
        s.offset[c + 1] += s.offset[c];
        if (s.touched[c]) s.touched_cells.push_back(uint32_t(c));
    }
    // The movers by new cell, in index order within one (a stable counting sort of m).
    s.sorted_movers.resize(m);
    {
        std::vector<uint32_t>& next = s.order;  // the running offsets, in the order buffer
        next.assign(s.offset.begin(), s.offset.end() - 1);
        for (const uint32_t i : s.movers) s.sorted_movers[next[cell[i]]++] = i;
    }

    resize_tight(s.order, n);
    // Untouched cells: their particles keep their run, shifted.
    parallel_chunks(n, kGrain, [&](size_t b, size_t e) {
        uint32_t c = slot_cell(b);
        for (size_t i = b; i < e; ++i) {
            while (prev[c + 1] <= i) ++c;
            if (!s.touched[c]) s.order[start[c] + (i - prev[c])] = uint32_t(i);
        }
    });
    // Touched cells: merge the stayers of the cell's old slots with the movers entering it.
    parallel_for_each(s.touched_cells.size(), [&](size_t t) {
        const uint32_t c = s.touched_cells[t];
        uint32_t o = start[c];
        const uint32_t* mv = s.sorted_movers.data() + s.offset[c];
        const uint32_t* const me = s.sorted_movers.data() + s.offset[c + 1];
        for (uint32_t i = prev[c]; i < prev[c + 1]; ++i) {
            if (cell[i] != c) continue;  // left
            while (mv < me && *mv < i) s.order[o++] = *mv++;
            s.order[o++] = i;
        }
        while (mv < me) s.order[o++] = *mv++;
    }, 256);
    bins.cell_start.swap(start);
    return long(m);
}
}  // namespace

void BinScratch::release() {
    const long movers = last_movers;
    *this = BinScratch{};
    last_movers = movers;
}

void bin_particles(Particles& p, const GridSpec& g, ParticleBins& bins, BinScratch& s, BinMode mode) {
    const size_t n = p.size();
    const size_t cells = g.cell_count();
    cells_of(p, g, s.cell_of);
    // The last sort's bins describe n particles in their order: anything that added or removed
    // particles since changes the count; anything that moved them merely makes movers.
    const bool have_last = mode == BinMode::Incremental && n > 0 && bins.cell_start.size() == cells + 1 &&
                           bins.cell_start[cells] == n;
    const long movers = have_last ? incremental_sort(cells, bins, s) : -1;
    s.last_movers = movers;
    if (movers == 0) return;  // no particle changed cells: already in order
    if (movers < 0) full_sort(cells, bins, s);
    p.permute(s.order, s.channel);
}

}  // namespace flipsim
