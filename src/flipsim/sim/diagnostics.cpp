#include "flipsim/sim/diagnostics.h"

#include <cmath>

#include "flipsim/core/parallel.h"

namespace flipsim {

double kinetic_energy(const Particles& p, double m) {
    return 0.5 * m * parallel_sum(p.size(), [&](size_t i) {
        const double x = p.vx[i], y = p.vy[i], z = p.vz[i];
        return x * x + y * y + z * z;
    });
}

double max_speed(const Particles& p) {
    return std::sqrt(parallel_max(p.size(), [&](size_t i) {
        const double x = p.vx[i], y = p.vy[i], z = p.vz[i];
        return x * x + y * y + z * z;
    }));
}

size_t count_non_finite(const Particles& p) {
    return size_t(parallel_sum(p.size(), [&](size_t i) { return particle_is_finite(p, i) ? 0.0 : 1.0; }));
}

}  // namespace flipsim
