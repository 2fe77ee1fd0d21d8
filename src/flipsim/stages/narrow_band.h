/// @file stages/narrow_band.h
/// Narrow-band FLIP (Ferstl, Ando, Wojtan, Westermann & Thuerey 2016, "Narrow band FLIP for
/// liquid simulations"; docs/method.md "Narrow-band FLIP"): particles only within a band of
/// cells below the surface, the deep interior carried by the grid. Three parts, all decided per
/// cell from the tracked surface φ (stages/surface.h) and the binned order, so the result is
/// the same for any thread count:
///   - band_cells: which cells are *grid liquid* (φ ≤ -kGridLiquidDepth·dx: the pressure,
///     labels and level set count them as liquid whether they hold particles or not) and which
///     are *deep* (grid liquid farther than `width` - kGridLiquidDepth cells, chessboard, from
///     any cell that is not, from obstacles and from sources and sinks): no particle lives there;
///   - maintain_band: removes the particles of deep cells and fills the cells the band moved
///     into (deep before, in the band now) that hold fewer than the minimum, with
///     the grid's velocity (and gradient, APIC) and a donor's attributes;
///   - carry_grid_velocity / use_carried_velocity: the deep faces' velocity, advected
///     semi-Lagrangian through itself at the end of each substep (midpoint back-trace), replaces
///     what P2G (which sees no particle there) leaves on them at the next.
#pragma once
#include <cstdint>
#include <vector>

#include "flipsim/core/types.h"
#include "flipsim/grid/array3.h"
#include "flipsim/grid/mac_grid.h"
#include "flipsim/particles/binning.h"
#include "flipsim/particles/seeding.h"
#include "flipsim/stages/p2g.h"
#include "flipsim/stages/reseed.h"

namespace flipsim {

/// Where the tracked surface's φ is at most -kGridLiquidDepth·dx the cell is liquid by the grid.
/// Two cells: the tracked surface is held within ½ dx of the particles' (surface.h), so such a
/// cell lies at least 1.5 dx inside the particles' surface: a particle-free cell there is a
/// hole in the particles, not air.
inline constexpr double kGridLiquidDepth = 2.0;

/// The narrow band's view of the liquid: the tracked surface `surface` where it is above
/// -kGridLiquidDepth·dx (near the surface, where the pressure reads it), `deep` (a copy of it
/// advected all through the liquid, so the grid's liquid moves with the flow) below. The tracked
/// surface itself keeps its interior as it always has (stages/surface.h), so the band changes
/// nothing the pressure sees near the surface.
void band_surface(const Array3<float>& surface, const Array3<float>& deep, const GridSpec& g, Array3<float>& out);

/// Bits of band_cells' output per cell.
enum BandBits : uint8_t {
    kBandGridLiquid = 1,  ///< liquid by the grid (φ ≤ -2 dx, not solid)
    kBandDeep = 2,        ///< carried by the grid alone: no particles
    kBandWasDeep = 4,     ///< deep at the call before: where the band has moved to, the cells to fill
    kBandCarried = 8,     ///< deep, or grid liquid next to a deep cell: its faces' velocity is the grid's
};

/// A box (world, m) whose cells keep their particles (a source, a sink).
struct BandKeep {
    Vec3d lo, hi;
};

/// `width` in cells (≥ 3): particles are kept down to about `width` cells below the surface.
/// `solid_phi` (optional): the obstacles' SDF at cell centres; cells within 2 dx of an
/// obstacle keep their particles (the cut cells and the push-out work on particles).
/// `band` holds the last call's bits (or is empty), `tmp` and `near` are scratch.
void band_cells(const Array3<float>& surface, const GridSpec& g, double width, const Array3<float>* solid_phi,
                const std::vector<BandKeep>& keep, Array3<uint8_t>& band, Array3<uint8_t>& tmp, Array3<uint8_t>& near);

struct BandStats {
    size_t removed = 0;  ///< particles of deep cells
    size_t seeded = 0;   ///< particles added in grid-liquid band cells below the minimum
};

struct BandScratch {
    std::vector<CellCount> add;  ///< the band's cells to fill, in cell order (stages/reseed.h)
    std::vector<uint32_t> add_offset, donor, kept_before;  ///< per entry of add (kept_before: per particle)
    std::vector<uint8_t> keep;
};

/// The particle attributes the deep liquid carries on the grid, so they survive a plunge: per
/// cell, the age (s), the source (as a float: exact below 2^24) and the colour of the first
/// particle removed there, moved with the flow (nearest-cell semi-Lagrangian, so values do not blend
/// and a source stays a whole number) and handed to the particles seeded where the band moves
/// back. NaN where a cell has none. Ids are not carried: a particle seeded there gets a new one.
struct BandAttributes {
    uint32_t mask = 0;                ///< which of kAttrAge, kAttrSource, kAttrColor (particles.h)
    std::vector<Array3<float>> field;  ///< age, source, r, g, b: those in mask, in that order
    int channels() const;
};

/// `bins` must bin `p` as it is. Grid-liquid band cells (not deep) that were deep at the band's
/// last update (the band moved there: the grid carried that liquid), wholly open (`open`,
/// optional), with fewer than `min_particles` get `particles_per_cell` - count new particles at
/// hashed positions (hash key `key`), with `vel`'s velocity there. New particles are appended
/// after the kept ones (the caller bins again and numbers their ids).
/// With `attributes` (the particles carry some), the removed particles leave theirs in their
/// cells' fields, and new particles take the field's where it has them (else a neighbour's).
BandStats maintain_band(const GridSpec& g, const Array3<uint8_t>& band, const ParticleBins& bins, const MacVelocity& vel,
                        int particles_per_cell, int min_particles, uint64_t key, Particles& p, BandScratch& s,
                        const Array3<float>* open = nullptr, BandAttributes* attributes = nullptr);

/// Moves the attribute fields with the flow over dt (out(x) = in(cell of x - dt·u(x - ½dt·u(x))))
/// in the grid-liquid cells and those deep at the last update (kBandWasDeep), ages them by dt,
/// and clears the others. `tmp` is scratch.
void carry_band_attributes(BandAttributes& attributes, const MacVelocity& vel, double dt, const Array3<uint8_t>& band,
                           const GridSpec& g, Array3<float>& tmp);

/// Marks FLUID every grid-liquid cell of `labels` that is not SOLID.
void label_grid_liquid(const Array3<uint8_t>& band, Array3<uint8_t>& labels);

/// carried = vel(x - dt·vel(x - ½dt·vel(x))) at every face between two grid-liquid cells of which
/// one is kBandCarried (deep, or next to a deep cell: P2G would see particles on one side of its
/// kernel only, a first-order bias at the band's lower edge), NaN at the others (not carried). Also returns the largest |component| over the carried faces per axis.
Vec3d carry_grid_velocity(const MacVelocity& vel, double dt, const Array3<uint8_t>& band, const GridSpec& g,
                          MacVelocity& carried);

/// The liquids' own velocity (LiquidSource::velocity_at of the first one holding the face's
/// centre) on every face between two grid-liquid cells that is kBandCarried on a side or that
/// P2G found no particle for (valid 0): what P2G of the particles the band did not seed there
/// (SeedParams::skip) would have made of them, as the run starts.
void liquid_velocity_on_grid_faces(const std::vector<LiquidSource>& liquids, const Array3<uint8_t>& band,
                                   const GridSpec& g, MacVelocity& vel, FaceFlags& valid);

/// The attributes the deep cells' particles would have had as the run starts, had the band
/// seeded them (SeedParams::skip): age 0, the index and colour of the first liquid holding the
/// cell's centre; for the particles seeded when the band moves there.
void liquid_attributes_in_deep_cells(const std::vector<LiquidSource>& liquids, const Array3<uint8_t>& band,
                                     const GridSpec& g, BandAttributes& attributes);

/// Sets vel to `carried` and flags it valid on every such face where carried is a number (what P2G made of the few particles in deep cells, if any, is replaced).
void use_carried_velocity(const Array3<uint8_t>& band, const MacVelocity& carried, const GridSpec& g, MacVelocity& vel,
                          FaceFlags& valid);

/// The largest |component| of `carried` per axis (NaN faces skipped): what carry_grid_velocity
/// returned, again (after a restore).
Vec3d carried_speed(const MacVelocity& carried);

/// ½ ρ Σ |u|² dx³ over the deep cells, u the cell's face average (J): the kinetic energy the
/// grid carries with no particle to count it.
double deep_kinetic_energy(const Array3<uint8_t>& band, const MacVelocity& vel, const GridSpec& g, double density);

}  // namespace flipsim
