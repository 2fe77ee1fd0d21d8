/// @file stages/push_out.h
/// Keeps particles out of solids (docs/architecture.md §1 step 11).
///  1. Sweep (moving and thin obstacles): each particle's straight path from its start-of-step
///     position to its new one is checked against the obstacles at SolidStep::kSamples
///     sub-times; at the first sample inside a solid the particle is put back at the last free
///     sample, carried along with the solid to the end of the step. So a particle can neither
///     cross a thin obstacle in one step nor be passed over by a fast one.
///  2. Push-out: a particle closer than `margin` to an obstacle (or inside it) moves out along
///     the SDF gradient, and its velocity into the obstacle, relative to the obstacle's, is
///     removed (free slip).
///  3. Domain walls are planes: particles are moved back inside them the same way. Particles
///     that leave through an open side are removed.
#pragma once
#include <vector>

#include "flipsim/geometry/obstacle.h"
#include "flipsim/grid/grid_spec.h"
#include "flipsim/particles/particles.h"
#include "flipsim/stages/solids.h"

namespace flipsim {

struct PushOutStats {
    size_t pushed = 0;   ///< particles moved this substep
    size_t removed = 0;  ///< particles that left through an open side
};

/// `start` holds the particles' positions at the start of the step (x, y, z; the same order as
/// `p`), or is null to skip the sweep. `solids` may be null (walls only). With `impulses`, it
/// is resized to the obstacles and holds, per obstacle, the velocity changes Σ Δv its push-out
/// gave the particles, each counted at the obstacle nearest to where it ends (times the
/// particle mass: the impulse); the same sums for any thread count.
PushOutStats push_out_of_solids(const GridSpec& g, double margin, Particles& p,
                                const DomainSides& sides = {}, const SolidStep* solids = nullptr,
                                const Particles* start = nullptr,
                                std::vector<Vec3d>* impulses = nullptr);

/// Particles with the obstacle SDF below zero (at the end of the step): should always be 0.
size_t count_inside_solids(const Particles& p, const SolidStep& solids);

}  // namespace flipsim
