/// @file stages/g2p.h
/// Grid -> particle transfer (DESIGN.md §1 step 9; Zhu & Bridson 2005 §3):
///     v_p = flip_ratio · (v_p + I(u_new - u_old)) + (1 - flip_ratio) · I(u_new),
/// flip_ratio = 1 is pure FLIP, 0 is pure PIC. (The report writes the same blend with θ as the
/// PIC share: θ = 1 - flip_ratio.) I is trilinear interpolation of the staggered grid.
#pragma once
#include "flipsim/grid/mac_grid.h"
#include "flipsim/particles/particles.h"

namespace flipsim {

void grid_to_particles(const MacVelocity& vel_new, const MacVelocity& vel_old, double flip_ratio,
                       const GridSpec& g, Particles& p);

}  // namespace flipsim
