/// @file stages/reseed.h
/// New particles in a cell, as density control (density_control.h) and the narrow band
/// (narrow_band.h) seed them: at hashed positions, with the grid's velocity, and the attributes
/// of a particle kept beside them. Everything per cell from counter hashes and the binned order,
/// so the same bits for any thread count.
#pragma once
#include <cstdint>
#include <vector>

#include "flipsim/grid/mac_grid.h"
#include "flipsim/particles/binning.h"

namespace flipsim {

/// For every cell c with add[c] > 0: the first particle kept (keep[q] != 0) in c or, failing
/// that, in its 3x3x3 neighbourhood (the cell itself first), as an index into the particles as
/// `bins` binned them; UINT32_MAX where there is none.
void find_donors(const GridSpec& g, const ParticleBins& bins, const std::vector<uint32_t>& add,
                 const std::vector<uint8_t>& keep, std::vector<uint32_t>& donor);

/// The donors' indices after Particles::compact(keep). `scratch` is reused.
void remap_donors(const std::vector<uint8_t>& keep, std::vector<uint32_t>& scratch, std::vector<uint32_t>& donor);

/// offset[c] = where cell c's new particles start among all the new ones (add[c] each, in cell
/// order); offset has one entry more, the total, which it returns.
size_t new_particle_offsets(const std::vector<uint32_t>& add, std::vector<uint32_t>& offset);

/// Makes particle o new particle q of cell c: at the hashed position (key, c, stream + 3q ..
/// stream + 3q + 2), kept 2 % of a cell inside it so that none starts on a face, with `vel`'s
/// velocity there and, with APIC, its gradient (as G2P would give it).
void place_new_particle(const GridSpec& g, const MacVelocity& vel, uint64_t key, size_t c, uint64_t stream, uint32_t q,
                        size_t o, Particles& p);

}  // namespace flipsim
