/// @file pressure/mic0_pcg.h
/// Conjugate gradients preconditioned with modified incomplete Cholesky, MIC(0)
/// (Bridson 2nd ed. §5.4, Fig. 5.6-5.8; tuning τ = 0.97, safety σ = 0.25). Converged when
/// max|r| <= tolerance · max|b|. The triangular solves are sequential; everything else runs in
/// parallel with fixed-chunk reductions, so results are identical for any thread count.
#pragma once
#include <functional>
#include <span>
#include <vector>

#include "flipsim/pressure/poisson.h"

namespace flipsim {

struct SolveResult {
    int iterations = 0;
    double residual = 0.0;  ///< final max|r| / max|b| (0 when b = 0)
    bool converged = true;
};

struct PcgScratch {
    std::vector<double> precon, r, z, s, q;
};

/// Computes the MIC(0) factor of A into `precon`.
void mic0_factor(const PoissonSystem& A, std::vector<double>& precon);

/// Solves A x = b. x starts from 0, or with `use_guess` from the values it holds (a warm
/// start: CG then only removes the guess's residual; the stopping test is the same).
SolveResult solve_mic0_pcg(const PoissonSystem& A, std::span<const double> b, std::span<double> x,
                           double tolerance, int max_iterations, PcgScratch& scratch,
                           bool use_guess = false);

/// Preconditioned CG with any symmetric positive definite preconditioner z = M⁻¹ r, which
/// returns z·r (summed as dot() does, so a preconditioner may fuse it into its last pass).
using Preconditioner = std::function<double(std::span<const double> r, std::span<double> z)>;
SolveResult solve_pcg(const PoissonSystem& A, std::span<const double> b, std::span<double> x,
                      double tolerance, int max_iterations, PcgScratch& scratch,
                      const Preconditioner& precondition, bool use_guess = false);

/// max |v_i|, parallel and exact.
double max_abs(std::span<const double> v);
/// Σ a_i b_i with fixed-chunk partials (deterministic for any thread count).
double dot(std::span<const double> a, std::span<const double> b);

}  // namespace flipsim
