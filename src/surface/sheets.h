/// @file surface/sheets.h
/// Thin sheets in the output surface's particle level set (`output.surface.thin_sheets`;
/// docs/method.md "The output surface"). Zhu & Bridson's φ = |x − x̄| − r̄ tears a sheet one or
/// two particle layers thick: across it x̄ sits in the sheet, but along it x̄ wanders by a fraction
/// of the spacing between the sheet's particles, and where that sideways offset passes r̄ (about
/// 0.31 dx in a sheet, whose kernel support t is low) the middle of the sheet reads φ > 0.
/// Where the particles around a cell lie in a plane (their kernel-weighted covariance has one
/// small eigenvalue and two comparable large ones), the offset along the plane counts β times.
/// This is Yu & Turk's idea (2013: kernels stretched along the covariance's eigenvectors) inside
/// Zhu & Bridson's φ, kept to sheets; no OpenVDB here, so it is tested on its own.
#pragma once
#include <cstddef>

#include "flipsim/core/types.h"
#include "flipsim/stages/level_set.h"

namespace flipsim::surface {

/// The eigenvalues lo ≤ mid ≤ hi of the symmetric 3×3 matrix (a00 a11 a22 a01 a02 a12) and the
/// unit eigenvector of lo (Smith 1961's closed form). False where lo is not a simple eigenvalue
/// (a multiple of the identity, or lo ≈ mid: no single direction belongs to it).
bool smallest_eigen(const double a[6], double& lo, double& mid, double& hi, Vec3d& v);

/// How a cell's particles lie: their plane's normal and the weight β of offsets along it.
struct SheetFrame {
    Vec3d normal;
    double beta = 1.0;  ///< 1: not a sheet (round, a half-space, a line, too few particles)
};

/// β falls from 1 to kSheetBeta as lo / mid of the covariance falls from kSheetHi to kSheetLo:
/// 1/3 on a flat half-space (a bulk surface), about 0.05 for a jittered single layer, 0.16 for
/// two layers half a cell apart, 0 on a plane. A plane needs mid ≥ kSheetMid · hi (a line's
/// two small eigenvalues are both round-off) and kSheetMinParticles within the kernel.
inline constexpr double kSheetBeta = 0.35, kSheetLo = 0.15, kSheetHi = 0.28, kSheetMid = 0.1;
inline constexpr int kSheetMinParticles = 4;

/// The frame of the particles at offsets (ex, ey, ez) from a cell's centre (mirror images
/// included), weighted by the level set's kernel k = max(0, 1 − |e|²/R²)³, inv_R2 = 1/R²: from
/// their moments (stages/level_set.h kernel_moments_at; n padded as kernel_sums_at's lists).
SheetFrame sheet_frame(const float* ex, const float* ey, const float* ez, size_t n, float inv_R2);
/// The same from the moments themselves.
SheetFrame sheet_frame(const float moments[11]);

/// φ at x from its kernel sum, with the frame of x's cell. Offsets of x̄ along the sheet count
/// β times up to r_sparse and in full beyond it, so a sheet's edge moves out by at most
/// (1 − β)·r_sparse (0.2 dx); the effect fades out as the support t goes from 0.6 to 1, so φ
/// meets Zhu & Bridson's own where the kernel sees a bulk surface (t = 1). At most `far`.
double sheet_phi(const ParticlePhi& kernel, const KernelSum& ks, const Vec3d& x, const SheetFrame& f, double far);

}  // namespace flipsim::surface
