/// @file stages/solids.h
/// Solid boundaries on the grid for one substep (docs/architecture.md §1 step 6): the domain walls (or
/// open sides) and the obstacles, as
///   - face open fractions w ∈ [0,1]: with cut cells (Batty, Bertails & Bridson 2007) the area
///     fraction of each face outside the solids, from the solid SDF at the face's four corner
///     nodes; as a staircase, 0 for faces next to a cell whose centre is inside a solid;
///   - the solids' normal velocity on every face (0 on walls), which closed faces take and the
///     pressure right-hand side weights by (1 - w);
///   - each cell's open volume fraction and the solid SDF at its centre.
/// Obstacles are placed at mid-substep, where the pressure solve acts.
#pragma once
#include "flipsim/geometry/obstacle.h"
#include "flipsim/grid/mac_grid.h"
#include "flipsim/stages/boundary.h"
#include "flipsim/stages/labels.h"
#include "flipsim/stages/p2g.h"


namespace flipsim {


struct SolidGrid {
    FaceWeights weights;          ///< open fraction per face, walls included
    MacVelocity velocity;         ///< solid velocity component normal to each face (empty without has_solid_velocity)
    Array3<float> open;           ///< open volume fraction per cell (obstacles only, not walls; empty without)
    Array3<float> center_phi;     ///< mean of the obstacle SDF at the cell's 8 corners (+large where far; empty without obstacles)
    Array3<float> node_phi;       ///< obstacle SDF at the grid nodes, (n+1)³ (+large where far; empty without obstacles)
    /// Deforming obstacles (geometry/mesh_sequence.h): per cell dx·Δopen/Δt over the substep,
    /// the rate their solid takes the cell's room, which the pressure's right-hand side takes
    /// in place of their faces' velocities (empty without one). A surface velocity on the cut
    /// faces would not do: inside a growing solid it diverges, and a cell it nearly fills
    /// would have to let that out through a sliver of face.
    Array3<float> source;
    bool has_obstacles = false;
    /// Some closed face moves: an obstacle's, or an inflow side's (`velocity` is then in use).
    bool has_solid_velocity = false;
};

/// Face open fraction of a square from its corner SDF values (bottom-left, bottom-right,
/// top-left, top-right): the area fraction where φ > 0, with φ linear along the edges.
double open_area_fraction(double bl, double br, double tl, double tr);

void build_solid_grid(const SolidStep& solids, const DomainSides& sides, bool cut_cells,
                      const GridSpec& g, SolidGrid& out, const InflowClips* clips = nullptr);

}  // namespace flipsim

namespace flipsim {

/// The particle level set and the labels know nothing inside solids: a cell whose centre is in
/// a solid holds few or no particles even when its open part is wet, and leaving it AIR would
/// put a false free surface (p = 0) against the solid that pulls resting liquid toward it.
/// Like Bridson (2nd ed. §5.3) and Batty et al. 2007 we extend the liquid into the solid, but by
/// extrapolation rather than wholesale, so a solid that rises out of the liquid is not wetted
/// above the surface. In two Jacobi layers, each cell with its centre in a solid takes
///     φ = min over neighbours q across open faces of  φ_q + dx (up · (x - x_q))/dx,
/// where q is outside the solid, holds particles, or was reached in the first layer: the level
/// of resting liquid is level, so a cell beside a wet one is wet and a cell above it is not.
/// `up` is the unit vector against gravity (zero without gravity). An empty cell becomes FLUID
/// where that φ < 0.
void extend_liquid_into_solids(const SolidGrid& solid, const Vec3d& up, double dx, CellLabels& labels,
                               Array3<float>& phi);

}  // namespace flipsim

namespace flipsim {

/// Closed faces beside an obstacle (w = 0) take the velocity interpolated from the field
/// around them with its normal component (along the obstacle's SDF gradient) replaced by the
/// obstacle's (Batty et al. 2007's constrain step). Without it a closed face holds only the
/// solid's axis component, 0 at rest, which brakes liquid sliding along a sloped or curved
/// wall and tilts the interpolated velocity near it into the wall, so particles pile up
/// against it. The pressure solve never reads these faces (it uses the solid velocity).
/// `before` is scratch (a copy of the field the faces read).
void constrain_velocity_at_solids(const SolidStep& solids, const SolidGrid& solid, const GridSpec& g,
                                  MacVelocity& vel, MacVelocity& before);

/// Clears the valid flag of closed faces inside obstacles (not of the domain walls), so the
/// extrapolation carries the liquid's velocity into them before constrain_velocity_at_solids.
void release_obstacle_faces(const SolidGrid& solid, const GridSpec& g, FaceFlags& valid);

}  // namespace flipsim
