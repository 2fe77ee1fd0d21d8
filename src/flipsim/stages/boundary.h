/// @file stages/boundary.h
/// Solid boundary condition (DESIGN.md §1 step 6): on faces closed by a solid, u·n = u_solid·n.
/// Face weights are the open fraction of each face (1 open, 0 closed; fractional values are the
/// cut-cell areas of Batty, Bertails & Bridson 2007). The six domain sides are closed, free-slip
/// walls: only the normal component is constrained.
#pragma once
#include "flipsim/grid/mac_grid.h"
#include "flipsim/stages/p2g.h"

namespace flipsim {

using FaceWeights = MacArrays<float>;

/// Which domain sides are open (liquid leaves through them); the rest are free-slip walls.
struct DomainSides {
    bool open[3][2] = {{false, false}, {false, false}, {false, false}};  ///< [axis][min, max]
    bool any_open() const {
        for (const auto& a : open)
            if (a[0] || a[1]) return true;
        return false;
    }
};

/// Closes the domain sides that are walls: weight 0 on their outermost faces and, with `vel`
/// given, velocity 0 there (walls at rest). Open sides are left as they are.
void close_domain_walls(const DomainSides& sides, FaceWeights& weights, MacVelocity* vel = nullptr);

/// Open fractions for a box domain with solid walls: 0 on the outermost faces, 1 elsewhere.
FaceWeights domain_face_weights(const GridSpec& g);

/// Sets closed faces (weight 0) to the solid's velocity (0 without `solid_velocity`: walls at
/// rest) and marks them valid.
void apply_solid_boundary(const FaceWeights& weights, MacVelocity& vel, FaceFlags* valid = nullptr,
                          const MacVelocity* solid_velocity = nullptr);

}  // namespace flipsim
