/// @file stages/color_diffusion.h
/// Colours that mix (solver.color_diffusion, D in m²/s): ∂c/∂t = D ∇²c within the liquid, each
/// channel alike. Each substep the particles' colours are averaged per cell, the cell colours
/// diffuse implicitly over the substep (backward Euler, (I - D dt ∇²) c' = c, the 7-point
/// Laplacian between cells that both hold particles, so nothing leaves the liquid: a zero-flux
/// boundary at its surface and the walls), solved by conjugate gradients to a relative residual
/// of 1e-6, and each particle takes its cell's change, c_p += c'_cell - c_cell, clamped to
/// [0, 1]. Taking the change rather than the cell value keeps each particle's own colour where
/// D is 0 and adds no smoothing beyond the physical one (as FLIP does for velocity). Implicit,
/// so stable for any D dt / dx². Validated
/// against the erf profile of a diffusing step (docs/validation.md, color_diffusion).
#pragma once
#include <vector>

#include "flipsim/particles/binning.h"
#include "flipsim/particles/particles.h"

namespace flipsim {

struct ColorDiffusionScratch {
    std::vector<double> c, rhs, r, z, q, d;
    std::vector<uint8_t> wet, neighbours;
};

/// `bins` must bin `p` as it is. Returns the most conjugate-gradient iterations a channel took.
int diffuse_colors(const GridSpec& g, double diffusion, double dt, const ParticleBins& bins, Particles& p,
                   ColorDiffusionScratch& scratch);

}  // namespace flipsim
