/// @file stages/project.h
/// Pressure projection (docs/architecture.md §1 step 7): solve A q = -dx·∇·u* over FLUID cells
/// (pressure/poisson.h; q = p·dt/(ρ·dx)) with PCG (multigrid-preconditioned by default, MIC(0) as the
/// option and for regions without air), then u = u* - (q_j - q_i) across each
/// face. The residual of the solve is exactly -dx·∇·u of the projected field, so max|∇·u| after
/// projection is at solver tolerance.
/// Preconditions: labels, liquid_phi and weights current; closed faces hold the solid velocity;
/// `solid_velocity` (optional) holds the solids' normal velocity on faces that are part solid.
#pragma once
#include <string>
#include <vector>

#include "flipsim/pressure/mic0_pcg.h"
#include "flipsim/pressure/multigrid.h"
#include "flipsim/stages/bodies.h"
#include "flipsim/stages/boundary.h"

namespace flipsim {

/// mic0pcg: MIC(0)-preconditioned CG (Bridson). mgpcg: multigrid-preconditioned CG (McAdams et
/// al. 2010); regions with no air fall back to MIC(0).
enum class PressureSolverKind { Mic0Pcg, Mgpcg };

struct ProjectParams {
    PressureSolverKind solver = PressureSolverKind::Mic0Pcg;
    double tolerance = 1e-6;
    int max_iterations = 2000;
    PoissonOptions poisson;
    double dt = 0.0;
    double density = 1000.0;
    /// Start CG from the last projection's pressure (per cell, rescaled to this dt) instead of
    /// zero. Pressure changes little between substeps, so fewer iterations reach the tolerance.
    bool warm_start = true;
    /// An absolute bound on max|r| (the rhs's units, dx·|∇·u|) that also ends the solve: a
    /// correcting projection needs only the divergence an earlier one reached, not a relative
    /// reduction of its own small right-hand side. 0: none.
    double residual_floor = 0.0;
    /// Per cell, a source the right-hand side loses (SolidGrid::source: deforming obstacles).
    const Array3<float>* solid_source = nullptr;
};

struct ProjectStats {
    int iterations = 0;
    double residual = 0.0;
    bool converged = true;
    size_t unknowns = 0;
    double rhs_max = 0.0;  ///< max|b| of the solve
};

struct ProjectScratch {
    PoissonSystem system;
    std::vector<double> rhs, pressure;  ///< pressure holds p·dt/(ρ·dx) after the solve
    PcgScratch pcg;
    MultigridPreconditioner multigrid;
    /// The last two solutions per cell as q/dt (0 outside their FLUID cells), for the warm start.
    std::vector<float> last_q_per_dt, prev_q_per_dt;
    Index3 history_n{};  ///< the grid the history belongs to
};

/// Rigid bodies coupled into a projection (stages/bodies.h): in, the bodies and the placement
/// the solid grid was built from; out, each body's velocity change (dv, dw).
struct ProjectBodies {
    const std::vector<CoupledBody>* bodies = nullptr;
    const SolidStep* solids = nullptr;
    std::vector<std::array<double, 6>> changes;
};

ProjectStats project(const CellLabels& labels, const Array3<float>& liquid_phi,
                     const FaceWeights& weights, const GridSpec& g, const ProjectParams& params,
                     ProjectScratch& scratch, MacVelocity& vel,
                     const MacVelocity* solid_velocity = nullptr, ProjectBodies* bodies = nullptr);

/// max |∇·u| (1/s) over FLUID cells; with weights and solid velocities, of the cut-cell flux
/// (poisson.h face_flux), the quantity the projection makes zero.
double max_fluid_divergence(const MacVelocity& vel, const CellLabels& labels, const GridSpec& g,
                            const FaceWeights* weights = nullptr,
                            const MacVelocity* solid_velocity = nullptr);

/// Pressure in Pa at every cell (0 outside FLUID) from the last projection.
Array3<float> pressure_field(const ProjectScratch& s, const GridSpec& g, const ProjectParams& prm);
/// Pa per unit of the solution: the dx²-scaled system solves for p·dt/(ρ·dx) (poisson.h); 0
/// before any projection (dt 0).
double pressure_scale(const GridSpec& g, const ProjectParams& prm);

}  // namespace flipsim
