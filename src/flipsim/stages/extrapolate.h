/// @file stages/extrapolate.h
/// Velocity extrapolation (docs/architecture.md §1 step 8; Bridson 2nd ed. §4.4): breadth-first layers
/// outward from valid faces; each new face takes the mean of its valid same-component
/// neighbours. Each layer reads only the previous layer's flags (Jacobi style), so the result
/// is independent of traversal order and thread count. Needed because G2P and advection
/// interpolate near the surface, where stencils reach faces no particle touched.
#pragma once
#include "flipsim/stages/boundary.h"
#include "flipsim/stages/labels.h"
#include "flipsim/stages/p2g.h"

namespace flipsim {

/// With `linear_first_layer` the first layer extends linearly instead: along each direction
/// whose next two faces are valid, 2u_1 - u_2 (else u_1), averaged; any linear field is then
/// extended exactly by one face. APIC uses it after the projection, so the particles just above
/// the resolved surface see the liquid's gradient (a rotating ball keeps its angular momentum:
/// the constant layer cost it 0.07 % a substep at 32^3).
/// `scratch` holds each component's snapshot of the flags (the components run at once).
void extrapolate_velocity(int layers, const GridSpec& g, FaceFlags& valid, MacVelocity& vel,
                          FaceFlags& scratch, bool linear_first_layer = false);

/// Flags the faces whose velocity the projection determined: open faces next to a FLUID cell,
/// and closed faces (which hold the solid velocity).
void mark_fluid_faces(const CellLabels& labels, const FaceWeights& weights, const GridSpec& g,
                      FaceFlags& valid);

}  // namespace flipsim
