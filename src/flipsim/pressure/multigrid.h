/// @file pressure/multigrid.h
/// Geometric multigrid V-cycle as a CG preconditioner (MGPCG; McAdams, Sifakis & Teran 2010).
/// Level 0 is the exact fine operator (ghost-fluid and face-weight terms included), stored over
/// the unknowns' bounding box (MultigridParams::crop: a drop in a large domain pays for the
/// drop's box, not for the air around it); coarser
/// levels halve the grid: a coarse cell with any non-unknown (AIR) child is p = 0, otherwise it
/// is an unknown if any child is (McAdams et al.), and its operator is the plain 7-point stencil at twice the spacing (1/4 per level in the dx²-scaled
/// units of poisson.h) with AIR neighbours as p = 0 and domain sides closed. Smoothing is
/// red-black Gauss-Seidel, red then black before the coarse correction and black then red
/// after it, with extra sweeps over the cells beside a non-unknown (boundary smoothing,
/// MultigridParams::boundary_sweeps) (or damped Jacobi, each sweep one fused pass x' = x + ω (b - A x) / A_ii into a
/// second buffer; the coarsest level always uses Jacobi), restriction is the
/// transpose of trilinear prolongation over 8, so the V-cycle is a fixed symmetric positive
/// definite operator, as CG needs. Every loop is a gather: the result does not depend on the
/// thread count.
#pragma once
#include <span>
#include <vector>

#include "flipsim/pressure/mic0_pcg.h"

namespace flipsim {

struct MultigridLevel {
    Index3 n;
    std::vector<uint8_t> unknown;  ///< 1 where the cell is an unknown
    std::vector<float> diag;       ///< A_ii (1 where the cell is not an unknown)
    std::vector<float> inv_diag;   ///< 1 / A_ii
    std::vector<float> plus[3];    ///< coupling to the +axis neighbour (<= 0; 0 unless both are unknowns)
    /// With uniform_links, plus[] is empty: every coupling is link_value or 0, and bit a of
    /// links[c] says whether c is coupled to its +a neighbour (coarse levels always; level 0
    /// when no face is part solid).
    bool uniform_links = false;
    float link_value = 0.0f;
    std::vector<uint8_t> links;
    // Single precision is enough inside a preconditioner (CG itself runs in double) and halves
    // the memory traffic of every sweep.
    std::vector<float> x, b, r, x2;
    /// Per x-row (j + ny·k) the first and one-past-last i holding an unknown (equal: none).
    /// Sweeps visit only these spans; cells outside hold 0 in every vector.
    std::vector<int32_t> row_begin, row_end;
    /// Colour-split storage (each level but the coarsest, when its red-black sweeps are
    /// vectorized): x, b,
    /// diag and inv_diag hold cell (i, j, k) of colour c = (i + j + k) % 2 at
    /// lead + c·half + (j + ny·k)·hx + i/2 (half: a colour's slots and the padding after them,
    /// lead the padding before colour 0; each at least a slab, so any row's stencil stays on
    /// padding or the other colour's slots), so a half sweep reads one colour's array and writes the
    /// other's with unit-stride vectors and no masks, half the memory traffic of a sweep over
    /// both colours. links6 (same slots) has bits +x, -x, +y, -y, +z, -z of its couplings
    /// (uniform levels only) and bit 6 set on unknowns; r, unknown and the spans stay in
    /// natural order.
    bool split = false;
    size_t hx = 0, half = 0;
    size_t lead = 0;  ///< padding slots before colour 0 (a slab and a vector); the slots above start there
    std::vector<uint8_t> links6;
    std::vector<uint32_t> unknown_slot;  ///< the slot of each of A's unknowns (split level 0)
    /// A split level below the fine one: x in natural order, for the prolongation that reads it.
    std::vector<float> x_natural;
    /// The natural-order arrays the split ones replaced, kept so that the next build (once per
    /// solve) allocates nothing.
    std::vector<float> spare_diag, spare_inv;
    /// The boundary band's unknowns of each colour ((i + j + k) % 2) in cell order: those with
    /// a face neighbour that is no unknown (or beyond the domain's side), which the boundary
    /// sweeps visit. Natural cell indices, or on a split level slot·2 + (i & 1).
    std::vector<uint32_t> boundary[2];
    std::vector<uint32_t> boundary_count;  ///< find_boundary's per-row counts (kept: no allocation)
};

struct MultigridParams {
    int smoothing_sweeps = 2;   ///< sweeps before and after the coarse correction
    /// Red-black Gauss-Seidel (2 sweeps reach the iteration count of 4 damped-Jacobi sweeps,
    /// for less work) instead of damped Jacobi.
    bool red_black = true;
    double jacobi_omega = 0.8;
    int coarsest_sweeps = 30;
    /// Extra red-black sweeps over each level's boundary band only (MultigridLevel::boundary),
    /// after the pre-smoothing and, in the mirrored order, before the post-smoothing, so the
    /// V-cycle stays symmetric: McAdams et al. 2010's boundary smoothing. The error the
    /// interior sweeps leave is largest beside the walls and the free surface, and the band is
    /// a small part of the unknowns (7 % in the 128³ dam break, 28 % in the 64³ splash). MGPCG
    /// iterations in the 128³ column: 17 -> 9 (docs/performance.md).
    int boundary_sweeps = 3;
    int coarsest_size = 4;      ///< stop coarsening when an axis would go below this
    /// Store the levels over the unknowns' bounding box only (MultigridPreconditioner::build):
    /// the same V-cycle, bit for bit, as over the whole grid (false: the whole grid, the
    /// reference the tests compare with).
    bool crop = true;
};

class MultigridPreconditioner {
  public:
    /// Builds the hierarchy for A (call again whenever A changes).
    void build(const PoissonSystem& A, const MultigridParams& p = {});
    /// z = V-cycle(r) on A's unknowns; returns z·r, summed in dot()'s fixed chunks.
    double apply(const PoissonSystem& A, std::span<const double> r, std::span<double> z);
    size_t levels() const { return levels_.size(); }
    /// Whether the fine level is stored colour-split (MultigridLevel::split).
    bool colour_split() const { return !levels_.empty() && levels_[0].split; }
    /// The cells the levels store, finest first (what they cost: about 40 B a level-0 cell).
    size_t stored_cells() const;
    /// The fine cell the level-0 box starts at (0 without MultigridParams::crop).
    Index3 origin() const { return origin_; }

  private:
    void vcycle(size_t l);
    std::vector<MultigridLevel> levels_;
    std::vector<Index3> sizes_;  // build scratch
    MultigridParams params_;
    Index3 origin_{};
    /// With a box smaller than the grid: each unknown's cell in level 0's box (else A's own
    /// cell_of_unknown serves).
    std::vector<uint32_t> box_cell_;
    bool cropped_ = false;
};

/// True when MGPCG handles A (it needs at least one AIR cell in every region; regions without
/// air, such as a full closed tank, fall back to MIC(0)-PCG).
bool multigrid_applicable(const PoissonSystem& A);

SolveResult solve_mgpcg(const PoissonSystem& A, std::span<const double> b, std::span<double> x,
                        double tolerance, int max_iterations, PcgScratch& scratch,
                        MultigridPreconditioner& mg, bool use_guess = false);

}  // namespace flipsim
