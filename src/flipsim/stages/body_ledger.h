/// @file stages/body_ledger.h
/// What the particles beside a rigid body really received, so that the body takes the opposite
/// (docs/method.md, "The body pays what the particles received").
///
/// The coupled projection (stages/bodies.h) conserves momentum with its own face masses
/// ρ·w·θ·dx³ (w the open fraction, θ the ghost-fluid liquid fraction). The particles take its
/// change through the P2G/G2P weights instead, whose face masses m_f = m·Σ_p w_fp are lower
/// beside a body (no particle lies inside it, but the kernel reaches in) and differ at the free
/// surface; and G2P hands them the body's own velocity on the closed faces their kernels reach.
/// So a body set moving in still liquid lost 1.3 % of the momentum in its first substep. The
/// ledger lists the faces within `kLedgerReach` cells of each body and sums, per body,
///     D = Σ_f ρ w θ dx³ (u_f − u_f^saved)                      (what the projection charged)
///       − Σ_f m_f (u_f^G2P − α u_f^saved − (1 − α) u_f^P2G)    (what G2P hands the particles)
/// (α the FLIP share; the second sum is exactly the particles' momentum change that G2P makes
/// through those faces), and the push-out's velocity change of the particles it moves off the
/// body (stages/push_out.h). The body takes D and minus the push-out's impulse at the end of
/// the substep, as a force through its centre: their moments, taken at the faces rather than at
/// the particles, spun a flat box over (docs/method.md). In still water every term is zero.
#pragma once
#include <cstdint>
#include <vector>

#include "flipsim/geometry/obstacle.h"
#include "flipsim/grid/mac_grid.h"
#include "flipsim/pressure/poisson.h"
#include "flipsim/stages/boundary.h"
#include "flipsim/stages/labels.h"

namespace flipsim {

/// Cells from a body's surface within which the ledger counts faces.
inline constexpr double kLedgerReach = 3.0;

struct BodyLedger {
    struct Face {
        size_t index;    ///< flat index in its axis' face array
        uint32_t body;   ///< index into `bodies` (the scene's rigid obstacles, in order)
        uint8_t axis;
        float p2g;       ///< the P2G velocity there, before any boundary touched it
        double mass;     ///< m·Σ_p w_fp
    };
    std::vector<size_t> bodies;  ///< the obstacle index of each body
    std::vector<Face> faces;
    std::vector<Vec3d> owed;     ///< per body: the impulse it is owed, kg·m/s
};

/// After P2G: the faces within reach of each rigid body (each face to its nearest body) that
/// some particle reaches, with their P2G velocity and mass (`weight_sums` from P2G, times the
/// particle mass).
void open_body_ledger(const SolidStep& solids, const std::vector<size_t>& bodies, const GridSpec& g,
                      const MacVelocity& p2g, const MacArrays<float>& weight_sums, double particle_mass, BodyLedger& L);

/// After the projections: adds what they charged the liquid on the ledger's faces.
void charge_projection(const FaceWeights& weights, const CellLabels& labels, const PoissonSystem& A,
                       const MacVelocity& vel, const MacVelocity& saved, const GridSpec& g, double density,
                       BodyLedger& L);

/// Right before G2P: takes away what G2P will hand the particles through the ledger's faces.
void charge_transfer(const MacVelocity& vel, const MacVelocity& saved, double flip_ratio, BodyLedger& L);

/// After the push-out: takes away the impulses it gave the particles off each body
/// (`impulses` per obstacle, as push_out_of_solids returns them, times the particle mass).
void charge_push_out(const std::vector<Vec3d>& impulses, BodyLedger& L);

}  // namespace flipsim
