#include "flipsim/grid/sample.h"

namespace flipsim {

Stencil make_stencil(const GridSpec& g, Index3 size, const Lattice& l, const Vec3d& p) {
    Stencil s;
    for (int a = 0; a < 3; ++a) {
        double x = (p[a] - g.origin[a]) / g.dx - l.offset[a];
        const int n = size[a];
        if (n <= 1) {
            s.base[a] = 0; s.frac[a] = 0.0; s.step[a] = 0;
            continue;
        }
        if (x < 0.0) x = 0.0;
        if (x > double(n - 1)) x = double(n - 1);
        int b = int(x);
        if (b > n - 2) b = n - 2;
        s.base[a] = b;
        s.frac[a] = x - b;
        s.step[a] = 1;
    }
    return s;
}

double sample(const Array3<float>& a, const GridSpec& g, const Lattice& l, const Vec3d& p) {
    const Stencil s = make_stencil(g, a.size(), l, p);
    const int i = s.base.x, j = s.base.y, k = s.base.z;
    const int di = s.step.x, dj = s.step.y, dk = s.step.z;
    const double fx = s.frac.x, fy = s.frac.y, fz = s.frac.z;
    auto lerp = [](double x0, double x1, double t) { return x0 + (x1 - x0) * t; };
    const double c00 = lerp(a(i, j, k), a(i + di, j, k), fx);
    const double c10 = lerp(a(i, j + dj, k), a(i + di, j + dj, k), fx);
    const double c01 = lerp(a(i, j, k + dk), a(i + di, j, k + dk), fx);
    const double c11 = lerp(a(i, j + dj, k + dk), a(i + di, j + dj, k + dk), fx);
    return lerp(lerp(c00, c10, fy), lerp(c01, c11, fy), fz);
}

Vec3d sample_velocity(const MacVelocity& vel, const GridSpec& g, const Vec3d& p) {
    return {sample(vel.u, g, face_lattice(0), p), sample(vel.v, g, face_lattice(1), p),
            sample(vel.w, g, face_lattice(2), p)};
}

}  // namespace flipsim
