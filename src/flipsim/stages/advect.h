/// @file stages/advect.h
/// Particle advection through the (divergence-free, extrapolated) grid velocity
/// (docs/architecture.md §1 step 10): forward Euler, RK2 (midpoint), RK3 (Ralston) or RK4 (classic).
#pragma once
#include "flipsim/grid/mac_grid.h"
#include "flipsim/particles/particles.h"

namespace flipsim {

enum class AdvectionScheme { Euler, RK2, RK3, RK4 };

/// One step of the scheme for a single point whose velocity k1 = vel(x) is already known (G2P
/// has just sampled it); `vel(x)` returns the velocity at x.
template <class F>
Vec3d advect_point_from(const Vec3d& x, const Vec3d& k1, double dt, AdvectionScheme s, F&& vel) {
    switch (s) {
        case AdvectionScheme::Euler: return x + k1 * dt;
        case AdvectionScheme::RK2: return x + vel(x + k1 * (0.5 * dt)) * dt;
        case AdvectionScheme::RK3: {
            const Vec3d k2 = vel(x + k1 * (0.5 * dt));
            const Vec3d k3 = vel(x + k2 * (0.75 * dt));
            return x + (k1 * 2.0 + k2 * 3.0 + k3 * 4.0) * (dt / 9.0);
        }
        case AdvectionScheme::RK4: {
            const Vec3d k2 = vel(x + k1 * (0.5 * dt));
            const Vec3d k3 = vel(x + k2 * (0.5 * dt));
            const Vec3d k4 = vel(x + k3 * dt);
            return x + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (dt / 6.0);
        }
    }
    return x;
}

/// One step of the scheme for a single point; `vel(x)` returns the velocity at x.
template <class F>
Vec3d advect_point(const Vec3d& x, double dt, AdvectionScheme s, F&& vel) {
    return advect_point_from(x, vel(x), dt, s, vel);
}

void advect_particles(const MacVelocity& vel, double dt, AdvectionScheme scheme,
                      const GridSpec& g, Particles& p);

}  // namespace flipsim
