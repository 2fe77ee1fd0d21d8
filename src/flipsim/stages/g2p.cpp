#include "flipsim/stages/g2p.h"

#include "flipsim/core/heap.h"
#include "flipsim/core/parallel.h"
#include "flipsim/grid/sample.h"
#include "flipsim/simd/simd.h"
#if FLIPSIM_HAVE_HWY
#include "flipsim/simd/particle_kernels.h"
#endif

namespace flipsim {

namespace {
/// The FLIP/PIC blend for particle i at x: writes its new velocity and returns I(u_new) at x.
/// Particles with affine channels (APIC) also take the gradient of I(u_new) (Jiang et al. 2015:
/// C_a = Σ_f u_f ∇w_f, which P2G spreads back as v + C_a·(x_f - x_p)).
inline Vec3d transfer_particle(const MacVelocity& vnew, const MacVelocity& vold, double flip_ratio,
                               const GridSpec& g, Particles& p, size_t i, const Vec3d& x) {
    const VelocityStencil s = velocity_stencil(g, x);
    const bool apic = p.affine_enabled();
    const double inv_dx = 1.0 / g.dx;
    Vec3d un, uo;
    for (int c = 0; c < 3; ++c) {
        if (apic) {
            double grad[3];
            un[c] = sample_component_gradient(vnew[c], c, s, grad);
            for (int d = 0; d < 3; ++d) p.affine[3 * c + d][i] = float(grad[d] * inv_dx);
        } else {
            un[c] = sample_component(vnew[c], c, s);
        }
        if (flip_ratio > 0.0) uo[c] = sample_component(vold[c], c, s);
    }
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
        resize_tight(start->x, p.size());
        resize_tight(start->y, p.size());
        resize_tight(start->z, p.size());
    }
#if FLIPSIM_HAVE_HWY
    if (simd_enabled()) {
        simd::G2PArgs a;
        simd::set_velocity(a, vnew, g, dt);
        for (int c = 0; c < 3; ++c) {
            a.old[c].data = vold[c].data();
            for (int k = 0; k < 3; ++k) a.old[c].n[k] = vold[c].size()[k];
        }
        a.flip = float(flip_ratio);
        a.scheme = int(scheme);
        a.x = p.x.data(); a.y = p.y.data(); a.z = p.z.data();
        a.vx = p.vx.data(); a.vy = p.vy.data(); a.vz = p.vz.data();
        if (p.affine_enabled())
            for (int c = 0; c < 9; ++c) a.affine[c] = p.affine[c].data();
        if (start) {
            a.sx = start->x.data(); a.sy = start->y.data(); a.sz = start->z.data();
        }
        parallel_chunks(p.size(), 2048, [&](size_t b, size_t e) { simd::g2p_advect(a, b, e); });
        return;
    }
#endif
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
