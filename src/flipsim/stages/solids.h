/// @file stages/solids.h
/// Solid boundaries on the grid for one substep (DESIGN.md §1 step 6): the domain walls (or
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

namespace flipsim {

/// Which domain sides are open (liquid leaves through them); the rest are free-slip walls.
struct DomainSides {
    bool open[3][2] = {{false, false}, {false, false}, {false, false}};  ///< [axis][min, max]
    bool any_open() const {
        for (const auto& a : open)
            if (a[0] || a[1]) return true;
        return false;
    }
};

struct SolidGrid {
    FaceWeights weights;          ///< open fraction per face, walls included
    MacVelocity velocity;         ///< solid velocity component normal to each face
    Array3<float> open;           ///< open volume fraction per cell (obstacles only, not walls)
    Array3<float> center_phi;     ///< obstacle SDF at cell centres (+large where far)
    bool has_obstacles = false;
    bool moving = false;          ///< some obstacle moves: rebuild every substep
};

/// Face open fraction of a square from its corner SDF values (bottom-left, bottom-right,
/// top-left, top-right): the area fraction where φ > 0, with φ linear along the edges.
double open_area_fraction(double bl, double br, double tl, double tr);

void build_solid_grid(const SolidStep& solids, const DomainSides& sides, bool cut_cells,
                      const GridSpec& g, SolidGrid& out);

}  // namespace flipsim

namespace flipsim {

/// The particle level set and the labels know nothing inside solids: a cell whose centre is in
/// a solid holds few or no particles even when its open part is wet, and leaving it AIR would
/// put a false free surface (p = 0) against the solid that pulls resting liquid toward it.
/// Like Bridson (2nd ed. §5.3) and Batty et al. 2007 we extend the liquid into the solid, but by
/// extrapolation rather than wholesale, so a solid that rises out of the liquid is not wetted
/// above the surface: in two Jacobi layers, each cell with its centre in a solid takes the
/// smallest φ of its neighbours across open faces whose centres lie outside the solid (or that
/// were reached in the first layer); the level set of cells inside a solid is unreliable, as
/// its kernel sees the solid as empty. An empty cell becomes FLUID where that φ < 0.
void extend_liquid_into_solids(const SolidGrid& solid, CellLabels& labels, Array3<float>& phi);

}  // namespace flipsim
