/// @file stages/g2p.h
/// Grid -> particle transfer (docs/architecture.md §1 step 9; Zhu & Bridson 2005 §3):
///     v_p = flip_ratio · (v_p + I(u_new - u_old)) + (1 - flip_ratio) · I(u_new),
/// flip_ratio = 1 is pure FLIP, 0 is pure PIC. (The report writes the same blend with θ as the
/// PIC share: θ = 1 - flip_ratio.) I is trilinear interpolation of the staggered grid.
/// Particles with affine channels (APIC, Jiang et al. 2015; Particles::set_affine) also take
/// C_a = ∇I(u_new,a), the exact gradient of the interpolant: with the trilinear kernel it equals
/// the paper's B_p D_p⁻¹, so P2G (stages/p2g.h) and G2P together conserve angular momentum and
/// carry any affine velocity field unchanged.
#pragma once
#include "flipsim/grid/mac_grid.h"
#include "flipsim/particles/particles.h"
#include "flipsim/stages/advect.h"

namespace flipsim {

void grid_to_particles(const MacVelocity& vel_new, const MacVelocity& vel_old, double flip_ratio,
                       const GridSpec& g, Particles& p);

/// G2P and then advection by `dt` through `vel_new` in one pass over the particles: the
/// velocity G2P samples at each particle is the first stage of the advection scheme, so it is
/// sampled once, not twice. Bitwise the same as grid_to_particles followed by
/// advect_particles. With `start`, the positions before the move are stored in its x, y, z (for the sweep
/// against tunnelling, push_out.h).
void grid_to_particles_and_advect(const MacVelocity& vel_new, const MacVelocity& vel_old,
                                  double flip_ratio, double dt, AdvectionScheme scheme,
                                  const GridSpec& g, Particles& p, Particles* start = nullptr);

}  // namespace flipsim
