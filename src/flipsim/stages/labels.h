/// @file stages/labels.h
/// Cell classification (docs/architecture.md §1 step 3): FLUID cells hold particles, SOLID cells are inside
/// an obstacle, AIR is the rest. The domain walls are closed faces, not solid cells.
#pragma once
#include <cstdint>

#include "flipsim/grid/array3.h"
#include "flipsim/particles/binning.h"

namespace flipsim {

enum CellLabel : uint8_t { kAir = 0, kFluid = 1, kSolid = 2 };
using CellLabels = Array3<uint8_t>;

/// True when a cell of the 3x3x3 neighbourhood of (i,j,k) inside the grid differs from (i,j,k)
/// in being FLUID: the cell is at the liquid's surface (the level-set band).
bool at_liquid_surface(const CellLabels& labels, int i, int j, int k);

/// at_liquid_surface for every cell of the x-row (j, k) at once, into band[0..nx): the same
/// answer from 9 row reads instead of 27 reads per cell.
void liquid_surface_row(const CellLabels& labels, int j, int k, uint8_t* band);

/// The narrower band of the x-row (j, k): cells with a face neighbour (6-neighbourhood, inside
/// the grid) that differs in being FLUID, the only cells whose level set the ghost-fluid
/// pressure reads.
void liquid_face_band_row(const CellLabels& labels, int j, int k, uint8_t* band);

/// Also fills `fill` (if given) with count / (particles_per_cell · open volume fraction) per
/// cell. With `open` (solids.h) given, an empty cell with no open volume is SOLID.
void label_cells(const ParticleBins& bins, const GridSpec& g, CellLabels& labels,
                 Array3<float>* fill = nullptr, int particles_per_cell = 8,
                 const Array3<float>* open = nullptr);

}  // namespace flipsim
