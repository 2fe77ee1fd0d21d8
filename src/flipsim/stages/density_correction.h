/// @file stages/density_correction.h
/// Volume preservation by particle position correction (after Kugelstadt, Longva, Thuerey &
/// Bender 2019, "Implicit density projection for volume conserving liquids"). FLIP particles
/// drift apart or clump over time, so the liquid region slowly gains or loses volume. After
/// advection we measure the particle density ρ_c per FLUID cell (particle_density: counts under
/// the trilinear kernel; walls accounted for), ask for a displacement field d = -∇λ whose
/// divergence removes the density
/// error (∇·d = ρ_c - 1), solve for λ with the pressure machinery (p = 0 at air), and move the
/// particles by d. Only positions change, so no kinetic energy is injected. Near the surface
/// cells are legitimately part-filled, so there only compression (ρ > 1) is corrected, and the
/// volume lost since the start is restored by an even source over the surface cells.
/// The simulation runs it at each particle upkeep time (k / solver.upkeep_rate, docs/architecture.md
/// §2), after binning and measuring the particles again: drift builds up over many substeps.
#pragma once
#include "flipsim/geometry/obstacle.h"
#include "flipsim/particles/binning.h"
#include "flipsim/pressure/mic0_pcg.h"
#include "flipsim/pressure/multigrid.h"
#include "flipsim/stages/boundary.h"
#include "flipsim/stages/labels.h"

namespace flipsim {

struct DensityCorrectionParams {
    int particles_per_cell = 8;
    /// m³ of liquid to restore (target volume minus the measured one; negative: to remove).
    /// Spread as an even source over the surface cells, it moves the surface out (or in) by
    /// volume / surface area, on top of the local density corrections. This is what holds the
    /// volume: FLIP's compression at the surface is too noisy to see cell by cell (a surface
    /// cell's particle count is a coin toss) but exact in sum.
    double volume_error = 0.0;
    double volume_gain = 1.0;  ///< share of volume_error restored per call
    double max_displacement = 0.25;  ///< per call, in cells
    double dead_zone = 0.4;          ///< |ρ - 1| below this is left alone (jitter noise)
    double tolerance = 1e-2;  ///< a correction needs no precision: it runs again next frame
    int max_iterations = 200;
};

struct DensityCorrectionStats {
    double max_error = 0;       ///< largest |ρ - 1| beyond the dead zone (0: nothing to do)
    int iterations = 0;
};

struct DensityScratch {
    CellLabels labels;
    Array3<float> density, error, zero_phi, room, tmp, reach;
    Array3<uint8_t> surface;  ///< FLUID cells at the liquid's surface (the even source's cells)
    PoissonSystem system;
    std::vector<double> rhs, lambda;
    PcgScratch pcg;
    MultigridPreconditioner multigrid;
    MacVelocity disp;
    /// When set, the solve's CG vectors and multigrid hierarchy are these instead of pcg and
    /// multigrid: the simulation lends the pressure projection's, idle at upkeep time (both are
    /// rebuilt every solve), so that a run holds one hierarchy (about 50 B a cell), not two.
    PcgScratch* shared_pcg = nullptr;
    MultigridPreconditioner* shared_multigrid = nullptr;
    /// Likewise the Poisson system (the pressure's: its last solution is then gone, so the
    /// simulation keeps the pressure aside first, Simulation::pressure()).
    PoissonSystem* shared_system = nullptr;
    /// Likewise the displacement's faces, instead of disp: the simulation lends its saved
    /// velocity (Simulation's vel_old_, written whole before each substep reads it, 12 B a cell).
    MacVelocity* shared_disp = nullptr;
    /// Frees the per-cell arrays (labels to surface) and the right-hand side and solution (not
    /// system, pcg, multigrid and disp, which the simulation lends from elsewhere): the
    /// correction runs once a frame, and between its calls their memory serves the rest of the
    /// run (the output thread's surfaces, in the same malloc arena). Each call sizes and fills
    /// them anew.
    void release();
};

/// Per-cell particle density (1 = as seeded): the particle counts smoothed by the trilinear
/// kernel's cell weights (⅛, ¾, ⅛) per axis, over the room that kernel sees (cells inside the
/// domain, times their open fraction `open` if given). Three separable passes over the grid:
/// it reads the bins, not the particles, so it costs a few grid sweeps however many particles.
/// `band` (narrow band): its deep cells, and its grid-liquid cells with no particle, count as
/// seeded.
void particle_density(const ParticleBins& bins, const GridSpec& g, int particles_per_cell,
                      Array3<float>& density, const Array3<float>* open = nullptr,
                      Array3<float>* room_scratch = nullptr, Array3<float>* tmp_scratch = nullptr,
                      const Array3<uint8_t>* band = nullptr);

/// `bins` must bin `p` as it is (the simulation passes the frame statistics' bins).
/// `open` (optional, solids.h) is each cell's open volume fraction: next to an obstacle only
/// compression is corrected; empty part-solid cells are walls, not free surface. With
/// `solids`, a particle near an obstacle is not moved toward it: the displacement's component
/// into the obstacle is dropped, since particles held back at the wall while the liquid behind
/// them moves on would pile up there.
/// `band` (narrow band, stages/narrow_band.h): its grid-liquid cells are liquid as seeded
/// whether they hold particles or not, so the band's lower edge is no surface.
DensityCorrectionStats correct_particle_density(const GridSpec& g, const FaceWeights& weights,
                                                const DensityCorrectionParams& params,
                                                const ParticleBins& bins, DensityScratch& s, Particles& p,
                                                const Array3<float>* open = nullptr,
                                                const SolidStep* solids = nullptr,
                                                const Array3<uint8_t>* band = nullptr);

}  // namespace flipsim
