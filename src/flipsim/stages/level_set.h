/// @file stages/level_set.h
/// Liquid level set from particles (Zhu & Bridson 2005, §4): at a point x,
///     phi(x) = |x - x̄| - r̄,   x̄ = Σ k_i x_i / Σ k_i,   k_i = max(0, 1 - |x - x_i|²/R²)³,
/// phi < 0 in the liquid. The radius adapts to the local particle density: where the kernel sees
/// a full half-space of particles (a bulk surface) r̄ is the calibrated bulk radius; where it sees
/// a single particle r̄ is that particle's volume-equivalent radius (3/(4π ppc))^⅓ dx, blending
/// with the square of the kernel sum's fraction t of the bulk-surface sum between. So single-particle splashes and thin sheets still count,
/// but with the volume their particles carry, not a cell-sized blob each.
/// phi is evaluated exactly in a band of cells next to a FLUID/AIR label change; deeper cells
/// get ∓kFar·dx. The band is all that the ghost-fluid pressure and the volume estimate read.
#pragma once
#include "flipsim/grid/array3.h"
#include "flipsim/particles/binning.h"
#include "flipsim/stages/labels.h"

namespace flipsim {

struct LevelSetParams {
    double kernel_radius = 2.0;    ///< R / dx
    double particle_radius = 0.6;  ///< bulk r / dx; calibrated so a seeded slab has phi = 0 at its face
    /// τ / dx of the tracked surface (stages/surface.h): how far it may stay from the particle
    /// level set. 0: the pressure reads the particle level set itself.
    double surface_tolerance = 0.5;
};
inline constexpr double kFar = 3.0;  ///< |phi| / dx assigned outside the band

/// The kernel sums of the formula above at one point: Σk and Σk·x.
struct KernelSum {
    double w = 0, x = 0, y = 0, z = 0;
};

/// The particle level set's formula at any point, not only at cell centres (the surface meshes
/// of src/surface sample it finer than the grid). `g` is the grid the particles are binned on;
/// R and r are in its cells.
class ParticlePhi {
  public:
    ParticlePhi(const GridSpec& g, const LevelSetParams& params, int particles_per_cell);
    /// Σk, Σk·x over the particles within R of x; the domain walls are mirrors (a particle
    /// reflected across a wall within R counts too), so a surface next to a wall sits where it
    /// does in the middle.
    KernelSum sum(const Particles& p, const ParticleBins& bins, const Vec3d& x) const;
    /// phi at x from its kernel sum, at most kFar·dx; `support` gets t = min(1, Σk / Σk_bulk-surface).
    double phi(const KernelSum& s, const Vec3d& x, double* support = nullptr) const;

  private:
    GridSpec g_;
    double R_, R2_, inv_R2_, kr2_, r_bulk_, r_sparse_, k_surface_;
    int reach_;
};

/// Also fills `fraction` (if given) with each cell's liquid volume fraction: 1 / 0 away from the
/// band; in the band a blend, by the kernel support t = min(1, Σk / Σk_bulk-surface), of the
/// geometric estimate clamp(½ - φ/dx, 0, 1) (exact for a plane, used where the liquid is bulk)
/// and the mass estimate min(1, ρ) with ρ the trilinear particle density (exact for droplets and
/// thin sheets, where one sample of φ per cell cannot resolve the shape).
/// `particles_per_cell` is the seeding density (it sets the sparse radius and the bulk kernel sum).
/// `face_band`: evaluate phi only where a face neighbour differs in being FLUID (what the
/// ghost-fluid pressure reads); the rest of the band gets ∓kFar·dx too. Not with `fraction`.
void build_liquid_phi(const Particles& p, const ParticleBins& bins, const CellLabels& labels,
                      const GridSpec& g, const LevelSetParams& params, int particles_per_cell,
                      Array3<float>& phi, Array3<float>* fraction = nullptr, bool face_band = false);

/// Liquid volume (m³): Σ fraction · dx³ (fraction from build_liquid_phi).
double liquid_volume(const Array3<float>& fraction, const GridSpec& g);

/// Expected Σ of trilinear weights at a cell centre for liquid filling the domain uniformly:
/// a closed wall cuts 1/8 of the kernel off each wall-adjacent cell.
double wall_kernel_factor(const GridSpec& g, int i, int j, int k);

}  // namespace flipsim
