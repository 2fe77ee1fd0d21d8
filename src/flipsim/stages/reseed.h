/// @file stages/reseed.h
/// New particles in a cell, as density control (density_control.h) and the narrow band
/// (narrow_band.h) seed them: at hashed positions, with the grid's velocity, and the attributes
/// of a particle kept beside them. Everything per cell from counter hashes and the binned order,
/// so the same bits for any thread count.
#pragma once
#include <algorithm>
#include <array>
#include <cstdint>
#include <vector>

#include "flipsim/core/parallel.h"

#include "flipsim/grid/mac_grid.h"
#include "flipsim/particles/binning.h"

namespace flipsim {

/// A cell and a particle count for it (to add, to remove). Lists of them, in cell order, hold
/// the few cells that need new or fewer particles: a dense count per cell cost 4 B a cell of
/// the whole grid for each list, air included.
struct CellCount {
    uint32_t cell, count;
};

/// Rows of cells a task of gather_cells: its own list each, joined in row order.
inline constexpr int kGatherRows = 16;

/// Calls f(i, j, k, c, lists) for every cell, row by row along x; f appends CellCounts to
/// lists[0 .. N) (an array of N vectors). The lists come out in cell order, the same for any
/// thread count. Templated in the header: f runs on every cell of the grid.
template <size_t N, class F>
void gather_cells(const Index3& n, F&& f, const std::array<std::vector<CellCount>*, N>& out) {
    const size_t rows = size_t(n.y) * size_t(n.z), blocks = (rows + kGatherRows - 1) / kGatherRows;
    std::vector<std::array<std::vector<CellCount>, N>> part(blocks);
    parallel_for_each(blocks, [&](size_t b) {
        std::array<std::vector<CellCount>, N>& lists = part[b];
        for (size_t r = b * kGatherRows; r < std::min(rows, (b + 1) * kGatherRows); ++r) {
            const int j = int(r % size_t(n.y)), k = int(r / size_t(n.y));
            for (int i = 0; i < n.x; ++i) f(i, j, k, r * size_t(n.x) + size_t(i), lists);
        }
    }, 1);
    for (size_t l = 0; l < N; ++l) {
        size_t total = 0;
        for (const auto& p : part) total += p[l].size();
        out[l]->clear();
        out[l]->reserve(total);
        for (const auto& p : part) out[l]->insert(out[l]->end(), p[l].begin(), p[l].end());
    }
}

/// For every entry of `add`: the first particle kept (keep[q] != 0) in its cell or, failing
/// that, in its 3x3x3 neighbourhood (the cell itself first), as an index into the particles as
/// `bins` binned them; UINT32_MAX where there is none. One donor per entry.
void find_donors(const GridSpec& g, const ParticleBins& bins, const std::vector<CellCount>& add,
                 const std::vector<uint8_t>& keep, std::vector<uint32_t>& donor);

/// The donors' indices after Particles::compact(keep). `scratch` is reused.
void remap_donors(const std::vector<uint8_t>& keep, std::vector<uint32_t>& scratch, std::vector<uint32_t>& donor);

/// offset[e] = where entry e's new particles start among all the new ones (in the list's, that
/// is cell, order); offset has one entry more, the total, which it returns.
size_t new_particle_offsets(const std::vector<CellCount>& add, std::vector<uint32_t>& offset);

/// Makes particle o new particle q of cell c: at the hashed position (key, c, stream + 3q ..
/// stream + 3q + 2), kept 2 % of a cell inside it so that none starts on a face, with `vel`'s
/// velocity there and, with APIC, its gradient (as G2P would give it).
void place_new_particle(const GridSpec& g, const MacVelocity& vel, uint64_t key, size_t c, uint64_t stream, uint32_t q,
                        size_t o, Particles& p);

}  // namespace flipsim
