/// @file stages/bodies.h
/// Rigid bodies coupled both ways with the liquid in the pressure solve (Batty, Bertails &
/// Bridson 2007, pressure/poisson.h BodyCoupling). A body's faces are those that are part solid,
/// inside the domain, and whose nearest obstacle is the body: the same faces whose solid velocity
/// the right-hand side already holds (stages/solids.h), so the divergence the solve removes and
/// the force it puts on the body come from one discretisation and the coupled system stays
/// symmetric: kinetic energy is not made by the coupling, and momentum goes from the liquid to
/// the body and back exactly.
#pragma once
#include <array>
#include <vector>

#include "flipsim/geometry/obstacle.h"
#include "flipsim/grid/grid_spec.h"
#include "flipsim/pressure/poisson.h"
#include "flipsim/stages/boundary.h"

namespace flipsim {

/// One body in a projection.
struct CoupledBody {
    size_t obstacle = 0;  ///< its index among the scene's obstacles (the SolidStep's order)
    Vec3d center;         ///< its centre of mass where the solid grid placed it (mid-substep)
    InverseMass inverse;  ///< at that orientation
    /// Its velocity now less the one the solid grid's face velocities were made with (a second
    /// projection in the same substep): the right-hand side is corrected by −j_i·(dv, dw).
    Vec3d dv, dw;
};

/// Closes the faces (w := 0) whose open fraction is below `min_open` and whose nearest obstacle
/// is a rigid body (`rigid[o]`). A cell that a body nearly fills has its divergence fixed by
/// the body's motion but only a sliver of face to let its liquid out, so the coupled solve
/// drives that sliver's velocity without bound (and G2P hands it to the particles whole).
void close_small_body_faces(const SolidStep& solids, const std::vector<bool>& rigid, const GridSpec& g,
                            double min_open, FaceWeights& weights);

/// For G2P's FLIP change: the saved velocity on the closed faces inside rigid bodies takes the
/// new one (no change there).
void hold_body_faces(const SolidStep& solids, const FaceWeights& weights, const GridSpec& g, const MacVelocity& vel,
                     MacVelocity& old);

/// Builds A.bodies (after build_poisson) and corrects b (after poisson_rhs) for these bodies.
/// `density` is the liquid's. Pinned unknowns (air-free regions) take no part.
void couple_bodies(const std::vector<CoupledBody>& bodies, const SolidStep& solids, const FaceWeights& weights,
                   const GridSpec& g, double density, PoissonSystem& A, std::vector<double>& b);

/// Each body's velocity change from the solved pressure q: (dv, dw) = K Jᵀq.
std::vector<std::array<double, 6>> body_velocity_changes(const PoissonSystem& A, std::span<const double> q);

}  // namespace flipsim
