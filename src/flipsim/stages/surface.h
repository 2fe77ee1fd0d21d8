/// @file stages/surface.h
/// The tracked liquid surface: the level set the pressure's ghost-fluid boundary reads.
///
/// Why not the particle level set alone (level_set.h): jittered particles give a particle level
/// set whose zero crossing wobbles by about 0.03 dx (up to 0.15 dx where the top particle layer
/// is sparse) over a flat surface, and a surface height error of a dx drives a gravity wave of
/// about √(g k)·a. For a still pool to stay below 1e-3 m/s the surface must be flat to ~1e-3 dx,
/// far below what any kernel over jittered particles can give. So the surface is tracked:
///   1. it starts as the exact signed distance of the liquid sources (flat where they are flat);
///   2. each substep it is advected semi-Lagrangian through the divergence-free grid velocity
///      the particles moved in (at rest it does not change at all);
///   3. each substep, where it is more than `tolerance` τ (default ½ dx, the particle spacing at 8
///      per cell) from the particle level set φ_p, it is reset to φ_p. The particles stay the
///      truth about where the liquid is; the tracked field only refines it below their sampling
///      resolution, and it cannot drift from them by more than τ;
///   4. with the volume correction, each substep it is moved along its normal to hold its own
///      volume (hold_tracked_volume): within τ it would otherwise lose what the advection smooths.
/// This is the particle-level-set idea (Enright et al. 2002) turned around: the grid level set
/// carries the sub-particle detail, the particles correct it when they disagree by more than
/// their spacing. The pressure's FLUID cells are then the cells with φ < -θ_min·dx, and those
/// holding a full cell's worth of particles (pressure_labels), so θ = φ_i / (φ_i - φ_j) by one
/// rule everywhere.
#pragma once
#include <vector>

#include "flipsim/grid/array3.h"
#include "flipsim/grid/mac_grid.h"
#include "flipsim/particles/seeding.h"
#include "flipsim/stages/boundary.h"
#include "flipsim/stages/labels.h"

namespace flipsim {

/// φ at every cell centre: the signed distance to the union of the sources, clamped to ±kFar·dx.
void source_surface_phi(const std::vector<LiquidSource>& sources, const GridSpec& g, Array3<float>& phi);

/// Semi-Lagrangian advection of φ (cell centres) over dt through `vel`, midpoint back-trace:
/// out(x) = φ(x - dt·u(x - ½dt·u(x))). Cells with |φ| >= kFar·dx - dx (far from any surface)
/// are copied; with `inside` only those on the air side: the narrow band's deep liquid moves
/// with the flow (stages/narrow_band.h). `out` must not alias `phi`.
void advect_surface_phi(const Array3<float>& phi, const MacVelocity& vel, double dt, const GridSpec& g,
                        Array3<float>& out, bool inside = false);

/// φ = φ_p where |φ - φ_p| > τ and the particle level set φ_p was evaluated (τ =
/// tolerance_cells·dx); off its band (φ_p = ∓kFar·dx) only φ's sign is made φ_p's, with |φ| at
/// least `depth` (give more than pressure_labels' snap, so such a cell is FLUID there). With
/// `phi` still empty it becomes φ_p. Returns how many cells changed (a resting pool: none).
/// `solid_phi` (optional: the obstacles' SDF at cell centres, solids.h): within `solid_reach` of
/// an obstacle the particle level set reads the liquid as thinner than it is (its kernel sees
/// the solid as empty, by up to about a cell), so there the tolerance is τ + dx; `seeded` (the
/// particles as seeding left them, φ the sources' own): there a deep φ (−kFar·dx) is kept where
/// φ_p says liquid, since seeding keeps the particles off the solids (later calls reset it as
/// usual; this only keeps the first, which the volume targets are measured after, exact).
size_t constrain_surface_to_particles(const Array3<float>& particle_phi, double tolerance_cells,
                                      double depth, const GridSpec& g, Array3<float>& phi,
                                      const Array3<float>* solid_phi = nullptr, double solid_reach = 0.0,
                                      bool seeded = false);

/// The liquid volume φ encloses (m³): Σ geometric_fraction(φ)·dx³ (level_set.h: the geometric
/// half of the particles' estimate, which blends in their mass where their kernel is short of a
/// bulk surface's); with `open`, at most each cell's open fraction (a growing solid takes its
/// room).
double tracked_volume(const Array3<float>& phi, const GridSpec& g, const Array3<float>* open = nullptr);

/// Moves φ's surface along its normal by one uniform distance s (φ −= s in the band, |φ| <
/// kFar·dx; the far values stay exactly ±kFar·dx) so that tracked_volume(φ) becomes `target`:
/// s = (target − V) / (dx² · the cells whose estimate the move changes), one Newton step of a
/// piecewise-linear sum, so exact for a plane and within a ramp cell's change elsewhere, and at
/// most ¼ dx; what is left is taken at the next call. Returns s (m); φ keeps its bits when V is
/// the target.
///
/// Why: semi-Lagrangian advection with trilinear interpolation smooths crests and troughs, and
/// a field it smooths loses volume: a 32³ tank sloshing for 3 s at 0.45 m/s lowered the tracked
/// level by 0.27-0.38 dx while the particles' volume correction held theirs (τ keeps the two
/// within ½ dx, so nothing reset it). The pressure reads this field, so that was liquid lost
/// to the flow (docs/method.md "Volume").
double hold_tracked_volume(Array3<float>& phi, double target, const GridSpec& g, const Array3<float>* open = nullptr);

/// The cells the pressure solves for: FLUID where φ < -snap and the cell is not SOLID (whether
/// it holds particles or not), AIR elsewhere; SOLID stays SOLID. `snap` = θ_min·dx: a surface
/// that close to a centre counts as just above it (PoissonOptions::dx says why).
/// With `fill` (label_cells: particles over particles_per_cell and open volume), a cell holding
/// a full cell's worth of particles is FLUID whatever φ says: particles left outside the
/// pressure solve move with extrapolated velocities that need not be divergence-free, and where
/// those converge (into a corner, against a wall) nothing would stop them piling up. At rest
/// this never applies: a cell is only full when the surface lies above its centre.
void pressure_labels(const CellLabels& occupied, const Array3<float>& phi, double snap,
                     const Array3<float>* fill, CellLabels& out);

/// Cells that get gravity: FLUID where either labelling says FLUID.
void wet_labels(const CellLabels& occupied, const CellLabels& pressure, CellLabels& out);

/// After mark_fluid_faces(pressure labels): also flags the faces of particle-holding cells with
/// no pressure FLUID cell in their 3x3x3 neighbourhood. Those particles (splashes, droplets
/// away from the resolved liquid) move ballistically with their own P2G velocity plus gravity;
/// the thin layer right above the resolved surface instead takes the extrapolated velocity of
/// the liquid below it, so a resting pool's top particles stay at rest.
/// Unflags the faces between a pressure FLUID and an AIR cell that an obstacle closes by more
/// than half (open fraction in (0, ½)), so the extrapolation overwrites them. Such a face carries
/// almost no flux, so the projection barely constrains it, yet the ghost-fluid gradient p/θ
/// across it can be huge where the surface meets the solid (a θ near θ_min beside a cell under
/// pressure): particles sampling it were flung off obstacles at 100 m/s. At rest its velocity
/// and its neighbours' are 0 alike.
void release_cut_surface_faces(const CellLabels& pressure, const FaceWeights& weights, const GridSpec& g,
                               FaceFlags& valid);

/// `near` and `tmp` are scratch (resized as needed).
void mark_ballistic_faces(const CellLabels& occupied, const CellLabels& pressure,
                          const FaceWeights& weights, const GridSpec& g, FaceFlags& valid,
                          Array3<uint8_t>& near, Array3<uint8_t>& tmp);

}  // namespace flipsim
