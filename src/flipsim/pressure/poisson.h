/// @file pressure/poisson.h
/// The pressure Poisson system over FLUID cells (DESIGN.md §1 step 7; Bridson 2nd ed. §5),
/// scaled so the coefficients are face open fractions:
///     A_ii = Σ_f w_f c_f,  A_ij = -w_f (j FLUID),   c_f = 1 (FLUID neighbour) or 1/θ (AIR),
///     b_i  = -Σ_f ±(w_f u_f + (1 - w_f) u_solid,f) = -dx (∇·u)_i,
/// for q = p·dt/(ρ·dx); the velocity update is u_f -= q_j - q_i. The free surface uses the ghost-fluid method of Gibou, Fedkiw, Cheng & Kang
/// 2002: across a FLUID/AIR face, θ = φ_i/(φ_i - φ_j) ∈ [θ_min, 1] is where p = 0 lies between
/// the two centres, which makes the surface condition second order. With ghost_fluid = false
/// θ = 1 (p = 0 at the air cell centre), the first-order reference. The operator is applied
/// matrix-free from the 7-point stencil coefficients. A fluid region touching no air (a closed,
/// full container) has a singular system; its right-hand side is made compatible by removing its
/// mean, and one cell is pinned to p = 0. An open face on the domain side leads to air
/// outside the domain (p = 0 there). A FLUID cell with no open face is its own air-free region.
#pragma once
#include <cstdint>
#include <span>
#include <vector>

#include "flipsim/grid/array3.h"
#include "flipsim/grid/mac_grid.h"
#include "flipsim/stages/labels.h"

namespace flipsim {

struct PoissonOptions {
    bool ghost_fluid = true;
    double theta_min = 0.01;
};

struct PoissonSystem {
    Index3 n;                               ///< grid cells
    std::vector<int32_t> unknown_of_cell;   ///< cell -> unknown, -1 if not FLUID
    std::vector<uint32_t> cell_of_unknown;  ///< unknown -> cell, ascending
    std::vector<double> diag;               ///< A_ii
    /// A_ij to the +axis neighbour (≤ 0; 0 if none): minus a face fraction, so exact in float
    /// (less memory traffic in the matrix-free product).
    std::vector<float> plus[3];
    std::vector<int32_t> nbr_plus[3], nbr_minus[3];  ///< neighbour unknowns, -1 if none
    std::vector<float> theta[3][2];         ///< θ at the -/+ face along each axis; 0 if not AIR
    std::vector<int32_t> neumann_region;    ///< per unknown: its region's pinned unknown, or -1
    size_t size() const { return cell_of_unknown.size(); }
    // build_poisson's scratch, kept so a rebuild allocates nothing once sizes are stable.
    std::vector<uint32_t> build_row_start;
    std::vector<uint8_t> build_touches_air, build_root_has_air;
    std::vector<int32_t> build_parent;
};

/// Builds A (and the unknown numbering) from the labels, the liquid level set and face weights.
/// `fill` (optional) is each cell's particle count over particles_per_cell: a FLUID cell with
/// fill >= 1 next to an AIR cell (which holds no particle) has its surface at the shared face,
/// θ = ½. That reading does not depend on where inside the cell the particles were jittered,
/// which is what keeps still water still; elsewhere θ comes from the level set.
/// `near_solid` (optional, stages/solids.h) flags cells that are part solid or within a cell of
/// a solid. Where the FLUID or the AIR cell is near a solid, θ = ½ as well: there the level
/// set's kernel sees the solid as empty and reads the liquid as thinner than it is (a θ near
/// θ_min from that error is a huge spurious pressure gradient along the solid), and particle
/// counts are too noisy to tell a full cell from a part-filled one.
void build_poisson(const CellLabels& labels, const Array3<float>& liquid_phi,
                   const MacArrays<float>& weights, const PoissonOptions& opt, PoissonSystem& A,
                   const Array3<float>* fill = nullptr, const Array3<uint8_t>* near_solid = nullptr);

/// Flux through face (a; i,j,k): the stored velocity, or with `solid` velocities given the
/// cut-cell blend w·u + (1 - w)·u_solid (Batty et al. 2007), the part of the face that is solid
/// moving with the solid.
double face_flux(const MacVelocity& vel, const MacArrays<float>& weights, const MacVelocity* solid,
                 int a, int i, int j, int k);
/// Σ± face_flux over the six faces of cell (i,j,k): dx·∇·u.
double net_flux(const MacVelocity& vel, const MacArrays<float>& weights, const MacVelocity* solid,
                int i, int j, int k);

/// b = -dx ∇·u (minus the net face flux) over the unknowns, made compatible on air-free regions.
/// Without `solid`, closed faces must already hold the solid velocity (apply_solid_boundary).
void poisson_rhs(const PoissonSystem& A, const MacVelocity& vel, const MacArrays<float>& weights,
                 std::vector<double>& b, const MacVelocity* solid = nullptr);

/// Makes b solvable on air-free (pure Neumann) regions: removes each region's mean and zeroes
/// its pinned row. A no-op when every region touches air.
void make_compatible(const PoissonSystem& A, std::vector<double>& b);

/// y = A x (matrix-free stencil application).
void apply_poisson(const PoissonSystem& A, std::span<const double> x, std::span<double> y);
/// y_u = (A x)_u for the unknowns u in [begin, end) only (one chunk of apply_poisson).
void apply_poisson_range(const PoissonSystem& A, std::span<const double> x, std::span<double> y,
                         size_t begin, size_t end);

/// u_f -= q_j - q_i on faces next to FLUID cells (ghost values across the free surface).
void subtract_pressure_gradient(const PoissonSystem& A, std::span<const double> p,
                                const MacArrays<float>& weights, MacVelocity& vel);

}  // namespace flipsim
