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
        if (!(x >= 0.0)) x = 0.0;  // also NaN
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

/// One axis of a stencil: make_stencil's arithmetic for a lattice of n samples at offset o.
struct AxisStencil {
    int base;
    double frac;
    int step;
};
inline AxisStencil axis_stencil(double p, double origin, double inv_dx, double offset, int n) {
    if (n <= 1) return {0, 0.0, 0};
    double x = (p - origin) * inv_dx - offset;
    if (!(x >= 0.0)) x = 0.0;  // also NaN: a blown-up position samples the boundary, never out of bounds
    if (x > double(n - 1)) x = double(n - 1);
    int b = int(x);
    if (b > n - 2) b = n - 2;
    return {b, x - b, 1};
}

/// The stencils of all three MAC components at one point: per axis, one on the face lattice
/// (offset 0, n + 1 samples) and one on the cell-centre lattice (offset ½, n samples);
/// component a uses the face one along a. Six axis stencils instead of nine.
struct VelocityStencil {
    AxisStencil face[3], centre[3];
};
inline VelocityStencil velocity_stencil(const GridSpec& g, const Vec3d& p) {
    VelocityStencil s;
    const double inv_dx = 1.0 / g.dx;
    for (int a = 0; a < 3; ++a) {
        s.face[a] = axis_stencil(p[a], g.origin[a], inv_dx, 0.0, g.n[a] + 1);
        s.centre[a] = axis_stencil(p[a], g.origin[a], inv_dx, 0.5, g.n[a]);
    }
    return s;
}

/// Component c's eight stencil corners in its array `a` (the first, and the strides to the
/// others along x, y, z) and fractions: what sample_component and its gradient read.
struct ComponentCorners {
    const float* p0;
    size_t di, dj, dk;
    double fx, fy, fz;
};
inline ComponentCorners component_corners(const Array3<float>& a, int c, const VelocityStencil& s) {
    const AxisStencil& X = c == 0 ? s.face[0] : s.centre[0];
    const AxisStencil& Y = c == 1 ? s.face[1] : s.centre[1];
    const AxisStencil& Z = c == 2 ? s.face[2] : s.centre[2];
    const Index3 n = a.size();
    const size_t sy = size_t(n.x), sz = size_t(n.x) * size_t(n.y);
    return {a.data() + size_t(X.base) + sy * size_t(Y.base) + sz * size_t(Z.base),
            size_t(X.step), sy * size_t(Y.step), sz * size_t(Z.step), X.frac, Y.frac, Z.frac};
}
inline double stencil_lerp(double x0, double x1, double t) { return x0 + (x1 - x0) * t; }

/// Trilinear value of component c (its array `a`) from a velocity stencil; bitwise the same as
/// sample_at with make_stencil.
inline double sample_component(const Array3<float>& a, int c, const VelocityStencil& s) {
    const auto [p0, di, dj, dk, fx, fy, fz] = component_corners(a, c, s);
    const auto lerp = stencil_lerp;
    const double c00 = lerp(p0[0], p0[di], fx);
    const double c10 = lerp(p0[dj], p0[dj + di], fx);
    const double c01 = lerp(p0[dk], p0[dk + di], fx);
    const double c11 = lerp(p0[dj + dk], p0[dj + dk + di], fx);
    return lerp(lerp(c00, c10, fy), lerp(c01, c11, fy), fz);
}

/// sample_component and its gradient (per grid unit: multiply by 1/dx), the exact derivative of
/// the trilinear interpolant (0 along an axis of one sample). APIC's G2P (stages/g2p.h).
inline double sample_component_gradient(const Array3<float>& a, int c, const VelocityStencil& s, double grad[3]) {
    const auto [p0, di, dj, dk, fx, fy, fz] = component_corners(a, c, s);
    const auto lerp = stencil_lerp;
    const double p000 = p0[0], p100 = p0[di], p010 = p0[dj], p110 = p0[dj + di];
    const double p001 = p0[dk], p101 = p0[dk + di], p011 = p0[dj + dk], p111 = p0[dj + dk + di];
    const double c00 = lerp(p000, p100, fx), c10 = lerp(p010, p110, fx);
    const double c01 = lerp(p001, p101, fx), c11 = lerp(p011, p111, fx);
    const double e0 = lerp(c00, c10, fy), e1 = lerp(c01, c11, fy);
    grad[0] = lerp(lerp(p100 - p000, p110 - p010, fy), lerp(p101 - p001, p111 - p011, fy), fz);
    grad[1] = lerp(c10 - c00, c11 - c01, fz);
    grad[2] = e1 - e0;
    return lerp(e0, e1, fz);
}

inline Vec3d sample_velocity(const MacVelocity& vel, const GridSpec& g, const Vec3d& p) {
    const VelocityStencil s = velocity_stencil(g, p);
    return {sample_component(vel.u, 0, s), sample_component(vel.v, 1, s), sample_component(vel.w, 2, s)};
}

}  // namespace flipsim
