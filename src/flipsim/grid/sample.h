/// @file grid/sample.h
/// Trilinear interpolation of staggered face arrays and cell-centred arrays at world points.
/// Points outside the sample lattice are clamped to it (constant extension), so sampling never
/// reads out of bounds. Trilinear interpolation reproduces any linear field exactly.
#pragma once
#include "flipsim/grid/array3.h"
#include "flipsim/grid/grid_spec.h"
#include "flipsim/grid/mac_grid.h"

namespace flipsim {

/// Position of a sample lattice in grid units: sample (i,j,k) sits at origin + (i+o)·dx.
struct Lattice {
    Vec3d offset;  ///< o, e.g. (0, ½, ½) for u faces
};
inline Lattice face_lattice(int axis) {
    Vec3d o(0.5, 0.5, 0.5);
    o[axis] = 0.0;
    return {o};
}
inline Lattice cell_lattice() { return {Vec3d(0.5, 0.5, 0.5)}; }

/// Trilinear stencil: 8 base-corner offsets and weights for world point p on a lattice.
struct Stencil {
    Index3 base;        ///< lower corner index
    Vec3d frac;         ///< fractional position in [0,1] per axis
    Index3 step;        ///< 1, or 0 on an axis with a single sample
};


// Defined inline: the particle stages call these millions of times per substep.

inline Stencil make_stencil(const GridSpec& g, Index3 size, const Lattice& l, const Vec3d& p) {
    Stencil s;
    const double inv_dx = 1.0 / g.dx;  // one division, not three
    for (int a = 0; a < 3; ++a) {
        double x = (p[a] - g.origin[a]) * inv_dx - l.offset[a];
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


/// The trilinear value of `a` for a stencil made for an array of the same size.
inline double sample_at(const Array3<float>& a, const Stencil& s) {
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

inline double sample(const Array3<float>& a, const GridSpec& g, const Lattice& l, const Vec3d& p) {
    return sample_at(a, make_stencil(g, a.size(), l, p));
}

/// Both fields at p with one stencil per component (they share the layout): G2P's new and
/// old velocities. Bitwise the same as two sample_velocity calls.
inline void sample_velocity_pair(const MacVelocity& a, const MacVelocity& b, const GridSpec& g, const Vec3d& p,
                          Vec3d& va, Vec3d& vb) {
    for (int c = 0; c < 3; ++c) {
        const Stencil s = make_stencil(g, a[c].size(), face_lattice(c), p);
        va[c] = sample_at(a[c], s);
        vb[c] = sample_at(b[c], s);
    }
}

inline Vec3d sample_velocity(const MacVelocity& vel, const GridSpec& g, const Vec3d& p) {
    return {sample(vel.u, g, face_lattice(0), p), sample(vel.v, g, face_lattice(1), p),
            sample(vel.w, g, face_lattice(2), p)};
}

}  // namespace flipsim
