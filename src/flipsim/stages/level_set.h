/// @file stages/level_set.h
/// Liquid level set from particles (Zhu & Bridson 2005, §4): at a point x,
///     phi(x) = |x - x̄| - r̄,   x̄ = Σ k_i x_i / Σ k_i,   k_i = max(0, 1 - |x - x_i|²/R²)³,
/// with one radius r for all particles, so r̄ = r. phi < 0 in the liquid. An isolated particle
/// gives a sphere of radius r, so single-particle splashes still count.
/// phi is evaluated exactly in a band of cells next to a FLUID/AIR label change; deeper cells
/// get ∓kFar·dx. The band is all that the ghost-fluid pressure and the volume estimate read.
#pragma once
#include "flipsim/grid/array3.h"
#include "flipsim/particles/binning.h"
#include "flipsim/stages/labels.h"

namespace flipsim {

struct LevelSetParams {
    double kernel_radius = 2.0;    ///< R / dx
    double particle_radius = 0.6;  ///< r / dx; calibrated so a seeded flat slab has phi = 0 at its face
};
inline constexpr double kFar = 3.0;  ///< |phi| / dx assigned outside the band

void build_liquid_phi(const Particles& p, const ParticleBins& bins, const CellLabels& labels,
                      const GridSpec& g, const LevelSetParams& params, Array3<float>& phi);

/// Liquid volume (m³) from cell-centred phi: each cell counts clamp(½ - phi/dx, 0, 1) of its
/// volume (exact for a grid-aligned plane, second order for smooth surfaces).
double liquid_volume(const Array3<float>& phi, const GridSpec& g);

}  // namespace flipsim
