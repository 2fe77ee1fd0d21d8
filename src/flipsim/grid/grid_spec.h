/// @file grid/grid_spec.h
/// Staggered (MAC) layout, Bridson 2nd ed. §2.4. Cell (i,j,k) covers
/// origin + [i,i+1)x[j,j+1)x[k,k+1)·dx.
///   p, labels, liquid_phi : cell centres  (nx,   ny,   nz)    at origin + (i+½, j+½, k+½)·dx
///   u                     : x-faces       (nx+1, ny,   nz)    at origin + (i,   j+½, k+½)·dx
///   v                     : y-faces       (nx,   ny+1, nz)    at origin + (i+½, j,   k+½)·dx
///   w                     : z-faces       (nx,   ny,   nz+1)  at origin + (i+½, j+½, k  )·dx
/// The domain's six sides are the outermost faces (u at i = 0 and i = nx, etc.).
#pragma once
#include "flipsim/core/types.h"

namespace flipsim {

struct GridSpec {
    Index3 n;            ///< cells per axis
    double dx = 1.0;     ///< cell size (m), the same on every axis
    Vec3d origin;        ///< world position of the domain's min corner

    size_t cell_count() const { return n.count(); }
    /// Face array size of velocity component `axis` (0 = u, 1 = v, 2 = w).
    Index3 face_size(int axis) const {
        Index3 s = n;
        s[axis] += 1;
        return s;
    }
    Vec3d max_corner() const { return origin + Vec3d(n.x, n.y, n.z) * dx; }
    Vec3d cell_center(int i, int j, int k) const {
        return origin + Vec3d(i + 0.5, j + 0.5, k + 0.5) * dx;
    }
    /// World position of face (i,j,k) of component `axis`: the only place the ½ offsets live.
    Vec3d face_center(int axis, int i, int j, int k) const {
        Vec3d p(i + 0.5, j + 0.5, k + 0.5);
        p[axis] -= 0.5;
        return origin + p * dx;
    }
    /// Cell containing world point p, clamped into the grid.
    Index3 cell_of(const Vec3d& p) const {
        Index3 c;
        for (int a = 0; a < 3; ++a) {
            // Clamped before the conversion, so NaN (cell 0) and points far outside are defined.
            const double f = std::floor((p[a] - origin[a]) / dx);
            c[a] = !(f >= 0.0) ? 0 : (f >= double(n[a]) ? n[a] - 1 : int(f));
        }
        return c;
    }
    size_t cell_index(int i, int j, int k) const { return flat_index(n, i, j, k); }
};

}  // namespace flipsim
