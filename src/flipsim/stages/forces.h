/// @file stages/forces.h
/// External forces (DESIGN.md §1 step 5): u += dt·g on open faces next to at least one FLUID cell.
#pragma once
#include "flipsim/stages/boundary.h"
#include "flipsim/stages/labels.h"

namespace flipsim {

void add_body_force(const Vec3d& accel, double dt, const CellLabels& labels,
                    const FaceWeights& weights, const GridSpec& g, MacVelocity& vel);

}  // namespace flipsim
