/// @file sim/diagnostics.h
/// Per-frame numbers for stats.csv, all in SI units.
#pragma once
#include <cmath>
#include "flipsim/particles/particles.h"

namespace flipsim {

/// ½ Σ m |v|², with m = ρ·dx³/particles_per_cell per particle (J).
double kinetic_energy(const Particles& p, double particle_mass);
/// max |v_p| (m/s).
double max_speed(const Particles& p);
/// Whether particle i's position and velocity are all finite.
inline bool particle_is_finite(const Particles& p, size_t i) {
    return std::isfinite(p.x[i]) && std::isfinite(p.y[i]) && std::isfinite(p.z[i]) && std::isfinite(p.vx[i]) &&
           std::isfinite(p.vy[i]) && std::isfinite(p.vz[i]);
}
/// Number of particles whose position or velocity is not finite.
size_t count_non_finite(const Particles& p);

}  // namespace flipsim
