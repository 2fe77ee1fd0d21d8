/// @file stages/forces.h
/// External forces (docs/architecture.md §1 step 5), on the open faces next to at least one FLUID cell:
/// gravity, u += dt·g, and the scene's force fields (docs/scene_format.md, "Force fields"):
///   point   a = strength · (centre - x) / |centre - x| · f(r), toward the centre (strength < 0:
///           away), r = |x - centre|
///   vortex  a = strength · (axis × (x - centre)) / |axis × (x - centre)| · f(r), about the axis
///           through the centre (right-handed), r the distance from that axis
///   drag    du/dt = rate · (wind - u), integrated exactly over the substep,
///           u ← wind + (u - wind)·exp(-rate·dt), so it is stable at any rate
/// with f(r) = 1 without a falloff radius R, else max(0, 1 - r / R). Each field acts from its
/// start to its end time, inside its region (a box or a sphere) or everywhere.
#pragma once
#include <optional>
#include <vector>

#include "flipsim/geometry/shapes.h"
#include "flipsim/stages/boundary.h"
#include "flipsim/stages/labels.h"

namespace flipsim {

void add_body_force(const Vec3d& accel, double dt, const CellLabels& labels,
                    const FaceWeights& weights, const GridSpec& g, MacVelocity& vel);

enum class ForceKind { Point, Vortex, Drag };

struct ForceField {
    ForceKind kind = ForceKind::Point;
    Vec3d center;
    Vec3d axis{0, 1, 0};  ///< vortex, unit length
    double strength = 0;  ///< m/s² (point, vortex)
    double falloff = 0;   ///< m; 0: the same strength at any distance
    Vec3d wind;           ///< m/s (drag)
    double rate = 0;      ///< 1/s (drag)
    double start = 0, end = kForever;
    std::optional<Shape> region;  ///< unset: everywhere

    bool active(double t) const { return t >= start && t < end; }
    /// The acceleration at x of a point or vortex field (0 outside its region).
    Vec3d acceleration(const Vec3d& x) const;
    bool acts_at(const Vec3d& x) const { return !region || region->contains(x); }
};

/// Applies the fields active at time t over a substep of dt to the faces add_body_force acts on.
void apply_force_fields(const std::vector<ForceField>& fields, double t, double dt, const CellLabels& labels,
                        const FaceWeights& weights, const GridSpec& g, MacVelocity& vel);

}  // namespace flipsim
