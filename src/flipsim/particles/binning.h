/// @file particles/binning.h
/// Counting sort of particles by cell (DESIGN.md §1 step 1). After binning, the particles of cell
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
};

/// Sorts `p` in place by cell index (x fastest) and fills `bins`. Particles outside the grid are
/// binned in the nearest cell.
void bin_particles(Particles& p, const GridSpec& g, ParticleBins& bins, BinScratch& scratch);

}  // namespace flipsim
