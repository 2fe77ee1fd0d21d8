/// @file stages/surface_tension.h
/// Surface tension as the pressure jump σκ across the free surface (Laplace), entered in the
/// ghost-fluid pressure solve (pressure/poisson.h) at the interface position θ between a FLUID
/// and an AIR cell centre: p_Γ = σ κ_Γ, κ_Γ = (1 − θ) κ_i + θ κ_j from the curvature at the two
/// centres, so a drop's pressure is not the centre value's (up to 12 % off at 8 cells across).
///
/// κ = ∇·(∇φ/|∇φ|) of the tracked surface, from central differences (positive where the liquid
/// is convex: 2/R inside a drop), on the cells within a few cells of the surface, from φ smoothed
/// twice, then smoothed three times along the surface (the cells within a cell of it, each with
/// its six neighbours, weights 2 : 1): the particle-held surface carries sub-cell ripples whose
/// curvature would otherwise drive parasitic currents.
/// At the domain's sides φ is mirrored (a 90° contact angle), so a flat pool has κ = 0 to its
/// walls.
#pragma once
#include "flipsim/grid/array3.h"
#include "flipsim/grid/grid_spec.h"

namespace flipsim {

/// Passes of the level set's smoothing before its curvature is taken.
inline constexpr int kCurvatureSmoothing = 2;
/// Passes of the curvature's own smoothing along the surface afterwards.
inline constexpr int kCurvatureSmoothingKappa = 3;

/// κ (1/m) at every cell centre within 3 cells of the surface (|φ| < 3 dx), 0 elsewhere;
/// clamped to |κ| ≤ 2/dx (a drop one cell in radius), what the grid can resolve.
/// `smoothing`: passes of a [1 2 1]/4 filter over φ first (each axis).
void surface_curvature(const Array3<float>& phi, const GridSpec& g, Array3<float>& kappa, Array3<float>& tmp,
                       int smoothing = kCurvatureSmoothing);

/// The capillary time-step limit of Brackbill, Kothe & Zemach (1992) with the mean of the two
/// densities, for liquid against void: √(ρ dx³ / (4π σ)) (s); infinite without surface tension.
double capillary_dt(double density, double dx, double sigma);

/// The share of capillary_dt a substep may take (the simulation's substep rule).
inline constexpr double kCapillarySafety = 0.5;

}  // namespace flipsim
