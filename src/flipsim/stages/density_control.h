/// @file stages/density_control.h
/// Particle density control (docs/architecture.md §2): keeps every FLUID cell between a minimum and a
/// maximum particle count. FLIP particles follow the flow, so some regions drain (a jet pulls
/// particles out of a corner, leaving cells too sparse for P2G and the level set to see the
/// liquid there) and others crowd. At each particle upkeep time (k / solver.upkeep_rate):
///   - an under-filled *interior* cell (wholly open, at least `interior_depth` inside the liquid's
///     surface φ, and every cell of its 3x3x3 neighbourhood inside the domain holds particles)
///     gets new particles up to the minimum, at hashed
///     positions inside it and with the grid velocity there (the divergence-free field the
///     particles were last moved by), so it changes neither the flow nor where the surface is;
///   - an over-full cell (any FLUID cell) loses particles down to the maximum, those with the
///     smallest hash of (seed, upkeep number, cell, rank in the cell).
/// Surface cells are legitimately part-filled and are never reseeded. Everything is decided per
/// cell from the binned order (itself thread-count independent) and counter hashes, so the
/// result is bitwise the same for any thread count.
#pragma once
#include <cstdint>
#include <vector>

#include "flipsim/grid/array3.h"
#include "flipsim/grid/mac_grid.h"
#include "flipsim/particles/binning.h"
#include "flipsim/stages/labels.h"
#include "flipsim/stages/reseed.h"

namespace flipsim {

struct DensityControlParams {
    int min_particles = 4;   ///< per wholly open interior cell
    int max_particles = 16;  ///< per cell (scaled by the open fraction where part solid)
    uint64_t seed = 1;
    uint64_t step = 0;       ///< e.g. the frame number: new hashes each call
    /// How far inside the surface (φ ≤ -interior_depth) a cell must be to be reseeded: near the
    /// surface sparse cells are spray and thin sheets, whose volume their particles carry.
    double interior_depth = 0.0;
};

struct DensityControlStats {
    size_t reseeded = 0;
    size_t thinned = 0;
};

struct DensityControlScratch {
    std::vector<CellCount> add, remove;  ///< the cells to fill and to thin, in cell order
    std::vector<uint32_t> add_offset;    ///< per entry of add: where its new particles start
    std::vector<uint8_t> keep;
    std::vector<uint32_t> donor, kept_before;  ///< per entry of add: its donor particle (with attributes)
};

/// `bins` and `labels` must describe `p` as it is (label_cells over `bins`); `phi` is the
/// liquid's surface (the tracked one, surface.h); `open` (optional, solids.h) each cell's open
/// volume fraction; `vel` the grid velocity new particles take.
DensityControlStats control_particle_density(const GridSpec& g, const DensityControlParams& params,
                                             const ParticleBins& bins, const CellLabels& labels,
                                             const Array3<float>& phi, const MacVelocity& vel, Particles& p,
                                             DensityControlScratch& scratch,
                                             const Array3<float>* open = nullptr);

}  // namespace flipsim
