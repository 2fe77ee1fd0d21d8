/// @file pressure/poisson.h
/// The pressure Poisson system over FLUID cells (docs/architecture.md §1 step 7; Bridson 2nd ed. §5),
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
#include <array>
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
    /// Cell size. With dx > 0 a surface within θ_min·dx of a cell centre is moved to θ_min·dx
    /// above it: φ_i := min(φ_i, -θ_min·dx) for FLUID cells, φ_j := max(φ_j, θ_min·dx) for
    /// AIR ones (stages/surface.h labels exactly the cells with φ < -θ_min·dx FLUID). So θ needs
    /// no clamp and every face of a cell sees one surface position. Clamping each face's θ
    /// instead breaks rest where the surface passes through centres: the cell's pressure comes
    /// out θ_min/θ times too large, and its sideways faces, whose true θ is far larger, push the
    /// liquid sideways with up to the full weight of gravity.
    double dx = 0.0;
    /// Surface tension (stages/surface_tension.h): the curvature at cell centres and σ·dt/(ρ·dx),
    /// the jump in q per unit of curvature. With them, the free surface's pressure across each
    /// FLUID/AIR face is q_Γ = jump_per_curvature · ((1 − θ) κ_i + θ κ_j) instead of 0.
    const Array3<float>* curvature = nullptr;
    double jump_per_curvature = 0.0;
};

/// A rigid body coupled into the solve (Batty, Bertails & Bridson 2007). Its velocity
/// y = (v, w) enters each cell's divergence as j_i·y, with j_i = Σ_f ±s_f (e_a, r_f × e_a) over
/// the cell's faces (s_f the face's part solid by this body, r_f from the body's centre of mass
/// to the face centre, + on the cell's upper faces). By the divergence theorem Σ_i p_i dx² j_i is
/// the force and torque the pressure puts on the body, so after the solve y gains K Jᵀq with
/// K = ρ dx³ M⁻¹, and eliminating y adds the symmetric low-rank J K Jᵀ to A.
struct BodyCoupling {
    std::vector<int32_t> unknowns;          ///< ascending
    std::vector<std::array<double, 6>> j;   ///< per unknown
    double K[6][6] = {};
};
/// Per body: K Jᵀx, the velocity change the pressure x gives it.
using BodyLoads = std::vector<std::array<double, 6>>;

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
    /// With surface tension only (else empty): q_Γ at the -/+ face (0 if not AIR), and each
    /// row's Σ w q_Γ / θ, which the right-hand side gains.
    std::vector<float> jump[3][2];
    std::vector<double> jump_rhs;
    std::vector<int32_t> neumann_region;    ///< per unknown: its region's pinned unknown, or -1
    bool neumann_free = true;               ///< no unknown has a region (every region touches air)
    std::vector<BodyCoupling> bodies;       ///< rigid bodies in the solve (stages/bodies.h); build_poisson clears it
    size_t size() const { return cell_of_unknown.size(); }
    // build_poisson's scratch, kept so a rebuild allocates nothing once sizes are stable.
    std::vector<uint32_t> build_row_start;
    std::vector<uint8_t> build_touches_air, build_root_has_air;
    std::vector<int32_t> build_parent;
    std::vector<std::vector<std::pair<int32_t, int32_t>>> build_joins;  // per chunk of unknowns
};

/// Builds A (and the unknown numbering) from the labels, the liquid level set and face weights.
/// θ comes from the level set by one rule for every cell (the simulation passes the tracked
/// surface, stages/surface.h, whose FLUID cells are those with φ < -θ_min·dx and those holding
/// a full cell's worth of particles).
/// Beside obstacles θ follows the same rule: the tracked surface is exact there too, where the
/// particle level set is not (stages/surface.h).
void build_poisson(const CellLabels& labels, const Array3<float>& liquid_phi,
                   const MacArrays<float>& weights, const PoissonOptions& opt, PoissonSystem& A);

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

/// y = A x (matrix-free stencil application, plus the bodies' J K Jᵀ x).
void apply_poisson(const PoissonSystem& A, std::span<const double> x, std::span<double> y);
/// K Jᵀx for every body (serial sums in a fixed order, so the same bits for any thread count).
void body_loads(const PoissonSystem& A, std::span<const double> x, BodyLoads& out);
/// y_u = (A x)_u for the unknowns u in [begin, end) only (one chunk of apply_poisson); with
/// bodies, `loads` must hold body_loads(A, x).
void apply_poisson_range(const PoissonSystem& A, std::span<const double> x, std::span<double> y,
                         size_t begin, size_t end, const BodyLoads* loads = nullptr);

/// u_f -= q_j - q_i on faces next to FLUID cells (ghost values across the free surface).
void subtract_pressure_gradient(const PoissonSystem& A, std::span<const double> p,
                                const MacArrays<float>& weights, MacVelocity& vel);

}  // namespace flipsim
