#include "flipsim/stages/g2p.h"

#include "flipsim/core/parallel.h"
#include "flipsim/grid/sample.h"

namespace flipsim {

void grid_to_particles(const MacVelocity& vnew, const MacVelocity& vold, double flip_ratio,
                       const GridSpec& g, Particles& p) {
    const double pic = 1.0 - flip_ratio;
    parallel_for_each(p.size(), [&](size_t i) {
        const Vec3d x = p.position(i);
        Vec3d un, uo;
        if (flip_ratio > 0.0) sample_velocity_pair(vnew, vold, g, x, un, uo);
        else un = sample_velocity(vnew, g, x);
        Vec3d v = un * pic;
        if (flip_ratio > 0.0) v += (p.velocity(i) + un - uo) * flip_ratio;
        p.vx[i] = float(v.x);
        p.vy[i] = float(v.y);
        p.vz[i] = float(v.z);
    }, 2048);
}

}  // namespace flipsim
