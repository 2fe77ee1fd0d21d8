/// @file stages/sources.h
/// Liquid that comes and goes: sources, sinks and inflow sides (docs/scene_format.md,
/// "Sources and sinks"). Semantics as FLIP Fluids' inflow and outflow objects:
///   - a source seeds, each substep, every empty sub-cell of its shape (the initial seeding's
///     rule, on sub-cells that move with the source's liquid, each with its own hashed jitter,
///     so bitwise the same at any thread count) and its liquid moves with its velocity: the
///     particles take it before the grid transfer, the grid faces after the projection, and
///     the particles inside move by it exactly. So the inflow rate is the flux out of the shape
///     (a source full of liquid pumps it, adding none);
///   - a sink removes the particles inside it each substep, and its cells are air for the
///     pressure (p = 0 on its surface), so liquid flows into it as into a drain;
///   - an inflow side is a source over the first cells along that side of the domain, below a
///     liquid level, whose wall faces carry the inflow's normal velocity in the pressure solve.
/// Sources and sinks move as obstacles do (geometry/obstacle.h); a source's velocity turns with
/// its motion's rotation, and with add_motion_velocity the motion's own velocity adds to it.
#pragma once
#include <cstdint>
#include <optional>
#include <vector>

#include "flipsim/geometry/obstacle.h"
#include "flipsim/grid/mac_grid.h"
#include "flipsim/particles/binning.h"
#include "flipsim/particles/particles.h"
#include "flipsim/particles/seeding.h"
#include "flipsim/stages/boundary.h"

namespace flipsim {

struct Source {
    Shape shape;
    Vec3d velocity;                 ///< m/s, turned by the motion's rotation
    double start = 0, end = kForever;  ///< active for start <= t < end (s)
    Motion motion;
    Vec3d pivot;
    bool add_motion_velocity = false;
    std::optional<Vec3d> color;     ///< [0, 1]³; unset: the default water blue
    double viscosity = 0;           ///< Pa·s, of the liquid it adds
    std::optional<LevelClip> clip;  ///< inflow sides only
    bool active(double t) const { return t >= start && t < end; }
};

struct Sink {
    Shape shape;
    double start = 0, end = kForever;
    Motion motion;
    Vec3d pivot;
    bool active(double t) const { return t >= start && t < end; }
};

/// A source or sink placed at one time: its world bounds (within the domain), its placement
/// and, for a source, its velocity there.
struct PlacedRegion {
    Shape shape;  ///< a copy (a mesh's SDF is shared), so a placement outlives its list
    RigidTransform at;  ///< reference placement (the scene's, t = 0) to world
    bool moved = false;
    Vec3d lo, hi;       ///< world bounds, clipped to the domain
    std::optional<LevelClip> clip;
    Vec3d velocity;     ///< world, at the placement time
    /// How far the source's liquid has moved in the source's own frame since it started: its
    /// sub-cells for seeding move with it (emit_from_sources).
    Vec3d offset;
    bool add_motion = false;
    RigidTransform next;  ///< the placement dt later, for the motion's velocity
    double dt = 0;
    uint32_t index = 0;   ///< which source or sink of its list

    bool contains(const Vec3d& p) const;
    /// Signed distance to the shape as placed (< 0 inside; the clip is not included).
    double sdf(const Vec3d& p) const { return shape.sdf(moved ? at.inverse_apply(p) : p); }
    Vec3d velocity_at(const Vec3d& p) const;
};

/// The active sources (or sinks, with velocity 0) at time t, for a substep of dt. Regions that
/// miss the domain are left out.
std::vector<PlacedRegion> place_sources(const std::vector<Source>& sources, double t, double dt, const GridSpec& g);
std::vector<PlacedRegion> place_sinks(const std::vector<Sink>& sinks, double t, const GridSpec& g);

/// The largest substep (s) for which no source's liquid leaves its shape within one substep
/// with a gap behind it: the shape's extent along its velocity over its speed (infinite
/// without active sources).
double source_dt_limit(const std::vector<PlacedRegion>& sources);

struct EmitScratch {
    std::vector<uint8_t> occupied;  ///< per sub-cell of a region's cells: particles in it (capped)
};

struct EmitCounts {
    /// Per region: particles added less those removed from its over-full sub-cells (negative
    /// for a source full of liquid that happened to take more than it gave).
    std::vector<int64_t> net;
};

/// For each region in order: every particle inside it takes its velocity (APIC: a zero
/// gradient), and each of its sub-cells is made to hold as many particles as the seeding rule
/// puts there (1 per sub-cell when particles_per_cell = s³, else particles_per_cell per cell):
/// the missing ones are added, inside the region and outside the obstacles (`solids` at its
/// first sub-time), and any beyond that count that lie inside the region are removed. The
/// sub-cells move with the source's liquid (PlacedRegion::offset) and each has its own jittered
/// points, so liquid that moves through the source at its velocity fills it exactly once: it
/// leaves at the density it was seeded with. The new particles are appended to `p`, in region
/// then sub-cell order, their attributes zero (the caller's to set); `from[i]` is the region
/// (its position in `regions`) of each.
EmitCounts emit_from_sources(const std::vector<PlacedRegion>& regions, const GridSpec& g, const SeedParams& params,
                             const SolidStep* solids, Particles& p, std::vector<uint32_t>& from, EmitScratch& scratch);

/// Open faces (weight > 0) whose centre lies inside a source take its velocity and are marked
/// valid, so the extrapolation keeps them and G2P gives the particles there that velocity.
void impose_source_velocity(const std::vector<PlacedRegion>& sources, const GridSpec& g,
                            const MacArrays<float>& weights, MacVelocity& vel, FaceFlags& valid);

/// The particles inside the sources, found through the bins (only the sources' cells are
/// visited), with where they are and the velocity they move with.
struct InSources {
    std::vector<uint32_t> index;
    std::vector<Vec3d> x0, v;
};
/// `bins` must bin `p` as it is; a particle inside several sources counts for the first.
void find_in_sources(const std::vector<PlacedRegion>& sources, const ParticleBins& bins, const GridSpec& g, const Particles& p,
                     InSources& out);
/// The particles `in` found (the same order of `p`, after the transfer and the advection) move
/// with their source's velocity exactly, x = x0 + v dt, and keep it.
void move_with_sources(const InSources& in, double dt, Particles& p);

/// Removes the particles inside any sink; returns how many were.
size_t drain_sinks(const std::vector<PlacedRegion>& sinks, Particles& p);

/// Makes the sinks' cells air for the pressure: each cell whose centre is inside a sink gets
/// φ = max(φ, distance to the sink's surface) in every level set given (so p = 0 on the sink's
/// surface) and is AIR in `pressure` (unless SOLID).
void open_sinks(const std::vector<PlacedRegion>& sinks, const GridSpec& g, std::initializer_list<Array3<float>*> phis,
                Array3<uint8_t>& pressure);

}  // namespace flipsim
