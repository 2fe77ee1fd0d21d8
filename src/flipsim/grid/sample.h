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
Stencil make_stencil(const GridSpec& g, Index3 size, const Lattice& l, const Vec3d& p);

double sample(const Array3<float>& a, const GridSpec& g, const Lattice& l, const Vec3d& p);
Vec3d sample_velocity(const MacVelocity& vel, const GridSpec& g, const Vec3d& p);

}  // namespace flipsim
