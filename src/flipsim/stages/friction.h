/// @file stages/friction.h
/// Friction where the liquid touches a wall or an obstacle (`domain.friction`,
/// `obstacles[i].friction`, in [0, 1]): after the projection, on each liquid face within a cell
/// of a closed domain side or of an obstacle, the velocity relative to the solid loses
/// tangential speed, as Coulomb friction would with a coefficient f/(1 − f):
///     |u_t| -= f/(1 − f) · (max(0, −g·n) Δt + |u_n|),   at least to 0,
/// the normal push of the wall over the substep (gravity's part into it, none under a ceiling,
/// and the approach the pressure removed) times the coefficient. f = 0 is free slip (the stage does nothing: the bits
/// of a run without friction), f = 1 stops the tangential motion (no slip).
#pragma once
#include <vector>

#include "flipsim/geometry/obstacle.h"
#include "flipsim/grid/mac_grid.h"
#include "flipsim/stages/boundary.h"
#include "flipsim/stages/p2g.h"

namespace flipsim {

struct FrictionParams {
    double domain = 0;              ///< the closed domain sides' friction
    std::vector<double> obstacles;  ///< per obstacle
    bool any() const;
};

/// `valid` marks the liquid's faces; `before` is scratch (the field the faces read).
void apply_friction(const FrictionParams& f, const SolidStep& solids, const DomainSides& sides, const FaceWeights& weights,
                    const FaceFlags& valid, const GridSpec& g, const Vec3d& gravity, double dt, MacVelocity& vel,
                    MacVelocity& before);

}  // namespace flipsim
