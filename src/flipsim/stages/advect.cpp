#include "flipsim/stages/advect.h"

#include "flipsim/core/parallel.h"
#include "flipsim/grid/sample.h"

namespace flipsim {

void advect_particles(const MacVelocity& vel, double dt, AdvectionScheme scheme,
                      const GridSpec& g, Particles& p) {
    parallel_for_each(p.size(), [&](size_t i) {
        const Vec3d x = advect_point(p.position(i), dt, scheme,
                                     [&](const Vec3d& q) { return sample_velocity(vel, g, q); });
        p.x[i] = float(x.x);
        p.y[i] = float(x.y);
        p.z[i] = float(x.z);
    }, 2048);
}

}  // namespace flipsim
