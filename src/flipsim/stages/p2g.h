/// @file stages/p2g.h
/// Particle -> grid transfer (docs/architecture.md §1 step 2; Bridson 2nd ed. §7.6): each face takes the
/// trilinear-kernel weighted average of nearby particle velocities,
///     u_f = sum_p w_fp v_p / sum_p w_fp,   w_fp = prod_a max(0, 1 - |x_p,a - x_f,a| / dx).
/// Implemented as a gather over tiles of face rows: each tile reads the particles of its
/// neighbouring bins in a fixed order and keeps only its own faces, so no atomics are needed and
/// the sums do not depend on the thread count. Sums are in single precision. Faces with zero
/// weight are marked invalid. Particles with affine channels (APIC) add
///     u_f = sum_p w_fp (v_p + C_p,a · (x_f - x_p)) / sum_p w_fp
/// instead (Jiang et al. 2015, §5.3), C_p,a the gradient of component a that G2P measured.
#pragma once
#include <cstdint>

#include "flipsim/grid/mac_grid.h"
#include "flipsim/particles/binning.h"

namespace flipsim {

using FaceFlags = MacArrays<uint8_t>;

/// With `weight_sums`, each face's Σ_p w_fp goes there too (times the particle mass, the
/// face's P2G mass: stages/body_ledger.h).
void particles_to_grid(const Particles& p, const ParticleBins& bins, const GridSpec& g,
                       MacVelocity& vel, FaceFlags& valid, MacArrays<float>* weight_sums = nullptr);

}  // namespace flipsim
