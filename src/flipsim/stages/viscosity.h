/// @file stages/viscosity.h
/// Implicit variational viscosity with a traction-free surface (Batty & Bridson 2008,
/// "Accurate viscous free surfaces for buckling, coiling, and rotating liquids"). The new face
/// velocities u minimise
///     Σ_f ρ c_f (u_f − u*_f)² / 2  +  Δt Σ_s μ_s c_s ‖D(u)‖²_F
/// over the faces f with liquid, where D = ½(∇u + ∇uᵀ) is sampled as the MAC grid places it
/// (diagonal terms at cell centres, off-diagonal ones at the cell edges) and c are liquid
/// volume fractions of the control volume around each sample. Its stationarity condition is
/// backward Euler for ρ ∂u/∂t = ∇·(2μD), with the stress reaching zero across the free surface
/// by the fractions alone: no boundary condition is imposed there, so a rigid motion (D = 0)
/// costs nothing and is kept exactly (a spinning ball keeps spinning).
///
/// The system (ρC + Δt GᵀWG) δ = −Δt GᵀWG u* is symmetric positive definite on the faces with
/// liquid; it is solved matrix-free by Jacobi-preconditioned CG with fixed-chunk reductions, so
/// the result is the same for any thread count. Walls stay free-slip: the edges on the domain's
/// sides and in obstacles carry no shear stress, and closed faces keep their velocity.
#pragma once
#include <array>
#include <functional>
#include <vector>

#include "flipsim/geometry/transform.h"

#include "flipsim/grid/mac_grid.h"
#include "flipsim/particles/binning.h"
#include "flipsim/stages/boundary.h"

namespace flipsim {

struct ViscosityParams {
    double dt = 0;
    double density = 1000;    ///< kg/m³
    double tolerance = 1e-6;  ///< on max|r| / max(max|b|, ρ max|u*|)
    int max_iterations = 1000;
};

struct ViscosityStats {
    int iterations = 0;
    double residual = 0;
    bool converged = true;
    size_t unknowns = 0;  ///< faces with liquid that the solve moved
};

struct ViscosityScratch {
    MacArrays<float> mass;      ///< ρ c_f w_f per face (at least 1e-6 ρ); 0 where the face is not solved for
    MacArrays<float> inv_diag;  ///< the Jacobi preconditioner (0 off the solved faces)
    Array3<float> cell_w;       ///< 2 μ c at cell centres (the diagonal strain terms)
    Array3<float> edge_w[3];    ///< 4 μ c at the edges along axis c (the off-diagonal terms of the other two axes)
    MacArrays<double> x, r, p, q;
    Array3<double> cell_s[3];   ///< stresses W·D(x) at the cell centres, per axis
    Array3<double> edge_s[3];   ///< and at the edges along each axis
};

/// A rigid body in the viscous solve (stages/bodies.h couples it in the pressure's). Its closed
/// faces (those `ViscousBodies::owner` gives it) move with it rigidly, u_f = e_a·(v + w × r_f),
/// so the stress samples beside them act on it and it on the liquid, in the same minimisation:
/// its kinetic energy ½ yᵀ M y joins the liquid's and its velocity y is solved for with theirs.
/// The system stays symmetric and the momentum it moves between the liquid and the body adds up
/// to zero. Whether the shear acts on it is the caller's choice of `solid_phi`: samples in solid
/// cells carry no stress (free slip); the simulation leaves a body's outer shell out of it, so
/// the liquid sticks to the body.
struct ViscousBody {
    Vec3d center;                    ///< centre of mass (m)
    Mat3 mass_linear, mass_angular;  ///< generalised mass blocks (kg; kg·m², world axes)
    bool fixed[6] = {};              ///< constrained components: linear x y z, then angular
    Vec3d v, w;                      ///< velocity at the solve's start (m/s, rad/s)
    Vec3d dv, dw;                    ///< out: the viscous change
};
struct ViscousBodies {
    std::vector<ViscousBody> bodies;
    /// The body a closed face centred at p belongs to (an index into bodies), or -1.
    std::function<int(const Vec3d&)> owner;
};

/// The liquid's fraction of a cell-sized control volume whose centre lies at level set φ:
/// exact for a surface parallel to a cell face.
inline float liquid_fraction(float phi, float dx) {
    const float c = 0.5f - phi / dx;
    return c <= 0.0f ? 0.0f : (c >= 1.0f ? 1.0f : c);
}

/// Each cell's dynamic viscosity (Pa·s): the mean over its particles of table[source], where
/// `source` is each particle's liquid or source index (Particles::source); cells without
/// particles take the largest of their face neighbours' (twice), so the surface band has one.
void cell_viscosity(const ParticleBins& bins, const Particles& particles, const std::vector<double>& table,
                    const GridSpec& g, Array3<float>& mu, Array3<float>& tmp);

/// Applies viscosity over dt to `vel` (the liquid's faces). `phi` is the liquid level set at
/// cell centres (< 0 inside; the tracked surface), `mu` the cells' viscosity, `weights` the open
/// face fractions (closed faces keep their velocity), `solid_phi` (optional) the obstacles' SDF
/// at cell centres (< 0 inside: no stress there). With `bodies`, their velocities are solved
/// for with the liquid's (ViscousBody) and their changes come back in them.
ViscosityStats apply_viscosity(const Array3<float>& phi, const Array3<float>& mu, const FaceWeights& weights,
                               const Array3<float>* solid_phi, const GridSpec& g, const ViscosityParams& params,
                               ViscosityScratch& scratch, MacVelocity& vel, ViscousBodies* bodies = nullptr);

}  // namespace flipsim
