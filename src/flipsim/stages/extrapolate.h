/// @file stages/extrapolate.h
/// Velocity extrapolation (DESIGN.md §1 step 8; Bridson 2nd ed. §4.4): breadth-first layers
/// outward from valid faces; each new face takes the mean of its valid same-component
/// neighbours. Each layer reads only the previous layer's flags (Jacobi style), so the result
/// is independent of traversal order and thread count. Needed because G2P and advection
/// interpolate near the surface, where stencils reach faces no particle touched.
#pragma once
#include "flipsim/stages/boundary.h"
#include "flipsim/stages/labels.h"
#include "flipsim/stages/p2g.h"

namespace flipsim {

void extrapolate_velocity(int layers, const GridSpec& g, FaceFlags& valid, MacVelocity& vel,
                          Array3<uint8_t>& scratch);

/// Flags the faces whose velocity the projection determined: open faces next to a FLUID cell,
/// and closed faces (which hold the solid velocity).
void mark_fluid_faces(const CellLabels& labels, const FaceWeights& weights, const GridSpec& g,
                      FaceFlags& valid);

}  // namespace flipsim
