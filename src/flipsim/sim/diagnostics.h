/// @file sim/diagnostics.h
/// Per-frame numbers for stats.csv, all in SI units.
#pragma once
#include <cmath>
#include "flipsim/grid/grid_spec.h"
#include "flipsim/particles/particles.h"

namespace flipsim {

/// ½ Σ m |v|², with m = ρ·dx³/particles_per_cell per particle (J).
double kinetic_energy(const Particles& p, double particle_mass);
/// max |v_p| (m/s).
double max_speed(const Particles& p);
/// Whether particle i's position and velocity (and APIC's affine velocity) are all finite.
inline bool particle_is_finite(const Particles& p, size_t i) {
    if (!(std::isfinite(p.x[i]) && std::isfinite(p.y[i]) && std::isfinite(p.z[i]) && std::isfinite(p.vx[i]) &&
          std::isfinite(p.vy[i]) && std::isfinite(p.vz[i])))
        return false;
    if (p.affine_enabled())
        for (const std::vector<float>& c : p.affine)
            if (!std::isfinite(c[i])) return false;
    return true;
}
/// Angular momentum about c (kg m²/s): Σ m (x_p - c) × v_p, plus with APIC's affine channels
/// the part they carry, Σ m Σ_a (D_p,a C_p,a) × e_a with D_p,a = Σ_f w_fp (x_f - x_p)(x_f - x_p)ᵀ
/// on component a's face lattice (diagonal for the trilinear kernel: f(1 - f)dx² per axis).
/// This is what P2G hands to the grid and G2P back, exactly (Jiang et al. 2015).
Vec3d angular_momentum(const Particles& p, const GridSpec& g, const Vec3d& c, double particle_mass);
/// Number of particles whose position or velocity is not finite.
size_t count_non_finite(const Particles& p);

}  // namespace flipsim
