/// @file stages/boundary.h
/// Solid boundary condition (docs/architecture.md §1 step 6): on faces closed by a solid, u·n = u_solid·n.
/// Face weights are the open fraction of each face (1 open, 0 closed; fractional values are the
/// cut-cell areas of Batty, Bertails & Bridson 2007). The six domain sides are closed, free-slip
/// walls: only the normal component is constrained.
#pragma once
#include <optional>

#include "flipsim/grid/mac_grid.h"
#include "flipsim/stages/p2g.h"

namespace flipsim {

using FaceWeights = MacArrays<float>;

/// A side that liquid enters through (stages/sources.h): a wall whose faces below the level
/// carry `velocity`'s normal component, with a source along it inside the domain.
struct InflowSide {
    bool on = false;
    Vec3d velocity;               ///< m/s
    std::optional<double> level;  ///< m above the domain's lowest point, against gravity; unset: the whole side
    double viscosity = 0;         ///< Pa·s, of the liquid it brings
};

/// Which domain sides are open (liquid leaves through them: the outflow) or inflows; the rest
/// are free-slip walls.
struct DomainSides {
    bool open[3][2] = {{false, false}, {false, false}, {false, false}};  ///< [axis][min, max]
    InflowSide inflow[3][2];
    bool any_open() const {
        for (const auto& a : open)
            if (a[0] || a[1]) return true;
        return false;
    }
    bool any_inflow() const {
        for (const auto& a : inflow)
            if (a[0].on || a[1].on) return true;
        return false;
    }
};

/// Keeps the points p with dot(p, up) <= level: an inflow side's liquid level.
struct LevelClip {
    Vec3d up;
    double level = 0;
};
/// The inflow sides' levels in world coordinates, per [axis][min, max]: `up` against gravity,
/// the level measured from the domain's lowest point along it (unset without an inflow, a level
/// or gravity).
struct InflowClips {
    std::optional<LevelClip> side[3][2];
};
InflowClips inflow_clips(const DomainSides& sides, const Vec3d& gravity, const Vec3d& domain_min, const Vec3d& domain_max);

/// Closes the domain sides that are walls: weight 0 on their outermost faces and, with `vel`
/// given, velocity 0 there (walls at rest) or, on an inflow side below its level (`clips`, per
/// side; unset: the whole side), the inflow's normal velocity. Open sides are left as they are.
void close_domain_walls(const DomainSides& sides, FaceWeights& weights, MacVelocity* vel = nullptr,
                        const GridSpec* g = nullptr, const InflowClips* clips = nullptr);

/// Open fractions for a box domain with solid walls: 0 on the outermost faces, 1 elsewhere.
FaceWeights domain_face_weights(const GridSpec& g);

/// Sets closed faces (weight 0) to the solid's velocity (0 without `solid_velocity`: walls at
/// rest) and marks them valid.
void apply_solid_boundary(const FaceWeights& weights, MacVelocity& vel, FaceFlags* valid = nullptr,
                          const MacVelocity* solid_velocity = nullptr);

}  // namespace flipsim
