/// @file sim/diagnostics.h
/// Per-frame numbers for stats.csv, all in SI units.
#pragma once
#include "flipsim/particles/particles.h"

namespace flipsim {

/// ½ Σ m |v|², with m = ρ·dx³/particles_per_cell per particle (J).
double kinetic_energy(const Particles& p, double particle_mass);
/// max |v_p| (m/s).
double max_speed(const Particles& p);
/// Number of particles whose position is not finite.
size_t count_non_finite(const Particles& p);

}  // namespace flipsim
