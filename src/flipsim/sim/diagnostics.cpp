#include "flipsim/sim/diagnostics.h"

#include <cmath>

#include "flipsim/core/parallel.h"
#include "flipsim/geometry/transform.h"  // cross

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

Vec3d angular_momentum(const Particles& p, const GridSpec& g, const Vec3d& c, double m) {
    // Per component in fixed chunks, so the sum does not depend on the thread count.
    Vec3d L;
    for (int k = 0; k < 3; ++k)
        L[k] = m * parallel_sum(p.size(), [&](size_t i) {
            const Vec3d x = p.position(i);
            Vec3d l = cross(x - c, p.velocity(i));
            if (p.affine_enabled())
                for (int a = 0; a < 3; ++a) {
                    Vec3d Dc, e;
                    for (int d = 0; d < 3; ++d) {
                        const double X = (x[d] - g.origin[d]) / g.dx - (d == a ? 0.0 : 0.5);
                        const double f = X - std::floor(X);
                        Dc[d] = f * (1 - f) * g.dx * g.dx * p.affine[3 * a + d][i];
                    }
                    e[a] = 1;
                    l += cross(Dc, e);
                }
            return l[k];
        });
    return L;
}

size_t count_non_finite(const Particles& p) {
    return size_t(parallel_sum(p.size(), [&](size_t i) { return particle_is_finite(p, i) ? 0.0 : 1.0; }));
}

}  // namespace flipsim
