/// @file particles/binning.h
/// Counting sort of particles by cell (docs/architecture.md §1 step 1). After binning, the particles of cell
/// c are [cell_start[c], cell_start[c+1]) in every channel, in a stable order. Grid stages then
/// gather from neighbouring bins, so their results do not depend on the thread count.
#pragma once
#include <cstdint>
#include <vector>

#include "flipsim/grid/grid_spec.h"
#include "flipsim/particles/particles.h"

namespace flipsim {

struct ParticleBins {
    std::vector<uint32_t> cell_start;  ///< size cell_count + 1
    uint32_t begin(size_t cell) const { return cell_start[cell]; }
    uint32_t end(size_t cell) const { return cell_start[cell + 1]; }
    uint32_t count(size_t cell) const { return cell_start[cell + 1] - cell_start[cell]; }
};

/// Reused buffers so binning allocates nothing once sizes are stable.
struct BinScratch {
    std::vector<uint32_t> cell_of, order, offset;
    std::vector<float> channel;
    // The incremental sort's: movers per chunk (then their offsets), the movers by index, the
    // cells they left, the movers by new cell, per cell whether any particle left or entered and
    // how many more entered than left, the new bins.
    std::vector<uint32_t> chunk_movers, movers, left, sorted_movers, new_start, touched_cells;
    std::vector<uint8_t> touched;
    std::vector<int32_t> delta;
    long last_movers = -1;  ///< what the last call did: particles re-sorted incrementally, or -1 for a full sort
    /// Frees every buffer (12 B a particle and 13 B a cell): no call reads what the last one
    /// left here, only `bins`, so a caller idle between bins may hand the memory to others.
    void release();
};

enum class BinMode {
    Incremental,  ///< from the last sort's bins where they fit (the same order, less work)
    Full,         ///< a counting sort of every particle
};

/// Sorts `p` in place by cell index (x fastest), stably, and fills `bins`. Particles outside the
/// grid are binned in the nearest cell. Incremental (the default) starts from `bins` as the last
/// call left them for these particles (same count, in that call's order): if few particles
/// changed cells, only those are sorted again, and if none did, nothing moves. The order is
/// exactly the full sort's either way.
void bin_particles(Particles& p, const GridSpec& g, ParticleBins& bins, BinScratch& scratch,
                   BinMode mode = BinMode::Incremental);

}  // namespace flipsim
