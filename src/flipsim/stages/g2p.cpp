#include "flipsim/stages/g2p.h"

#include "flipsim/core/parallel.h"
#include "flipsim/grid/sample.h"

namespace flipsim {

namespace {
/// The FLIP/PIC blend for particle i at x: writes its new velocity and returns I(u_new) at x.
inline Vec3d transfer_particle(const MacVelocity& vnew, const MacVelocity& vold, double flip_ratio,
                               const GridSpec& g, Particles& p, size_t i, const Vec3d& x) {
    Vec3d un, uo;
    if (flip_ratio > 0.0) sample_velocity_pair(vnew, vold, g, x, un, uo);
    else un = sample_velocity(vnew, g, x);
    Vec3d v = un * (1.0 - flip_ratio);
    if (flip_ratio > 0.0) v += (p.velocity(i) + un - uo) * flip_ratio;
    p.vx[i] = float(v.x);
    p.vy[i] = float(v.y);
    p.vz[i] = float(v.z);
    return un;
}
}  // namespace

void grid_to_particles(const MacVelocity& vnew, const MacVelocity& vold, double flip_ratio,
                       const GridSpec& g, Particles& p) {
    parallel_for_each(p.size(), [&](size_t i) {
        transfer_particle(vnew, vold, flip_ratio, g, p, i, p.position(i));
    }, 2048);
}

void grid_to_particles_and_advect(const MacVelocity& vnew, const MacVelocity& vold, double flip_ratio,
                                  double dt, AdvectionScheme scheme, const GridSpec& g, Particles& p,
                                  Particles* start) {
    if (start) {
        start->x.resize(p.size());
        start->y.resize(p.size());
        start->z.resize(p.size());
    }
    parallel_for_each(p.size(), [&](size_t i) {
        const Vec3d x = p.position(i);
        const Vec3d un = transfer_particle(vnew, vold, flip_ratio, g, p, i, x);
        if (start) {
            start->x[i] = p.x[i];
            start->y[i] = p.y[i];
            start->z[i] = p.z[i];
        }
        const Vec3d y = advect_point_from(x, un, dt, scheme,
                                          [&](const Vec3d& q) { return sample_velocity(vnew, g, q); });
        p.x[i] = float(y.x);
        p.y[i] = float(y.y);
        p.z[i] = float(y.z);
    }, 2048);
}

}  // namespace flipsim
