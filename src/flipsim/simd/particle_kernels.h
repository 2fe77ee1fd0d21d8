/// @file simd/particle_kernels.h
/// Vectorized particle kernels (and the multigrid smoother's row sweep) (Google Highway, run-time dispatch), SIMD across particles. Each
/// has a scalar reference in stages/ that simd_enabled() selects instead; tests check the two
/// agree to float round-off. Only the stage files include this header.
#pragma once
#include <cstddef>
#include <cstdint>

#include "flipsim/grid/mac_grid.h"

namespace flipsim::simd {

/// One MAC component's face array: data, sizes and strides (x fastest).
struct FaceArray {
    const float* data = nullptr;
    int n[3] = {0, 0, 0};
};

/// G2P with the FLIP/PIC blend, then one advection step through `vel` (stages/g2p.h).
struct G2PArgs {
    FaceArray vel[3], old[3];
    float origin[3] = {0, 0, 0};
    float inv_dx = 1;
    float flip = 0;  ///< FLIP ratio; 0 samples only the new velocity
    float dt = 0;
    int scheme = 1;  ///< AdvectionScheme: 0 Euler, 1 RK2, 2 RK3, 3 RK4
    float *x, *y, *z, *vx, *vy, *vz;
    float *sx = nullptr, *sy = nullptr, *sz = nullptr;  ///< start positions, if kept
    float* affine[9] = {};  ///< APIC: receives ∂u_a/∂x_d at [3a + d]; null for FLIP/PIC
};
/// The fields every G2PArgs user sets the same way: `vel` from a MAC velocity on grid g (the
/// origin and 1/dx in float) and the time step.
inline void set_velocity(G2PArgs& a, const MacVelocity& vel, const GridSpec& g, double dt) {
    for (int c = 0; c < 3; ++c) {
        a.vel[c].data = vel[c].data();
        for (int d = 0; d < 3; ++d) a.vel[c].n[d] = vel[c].size()[d];
        a.origin[c] = float(g.origin[c]);
    }
    a.inv_dx = float(1.0 / g.dx);
    a.dt = float(dt);
}
/// Particles [begin, end).
void g2p_advect(const G2PArgs& a, size_t begin, size_t end);
/// I(vel) at the particles [begin, end) of a.x, a.y, a.z, sampled as G2P samples (only a.vel,
/// a.origin, a.inv_dx and the positions are read): component c of particle q to out[c][q - begin].
void sample_mac(const G2PArgs& a, size_t begin, size_t end, float* const out[3]);

/// Σw and Σw·(p - x) over the particles of the ranges [spans[2s], spans[2s+1]) that lie within
/// R of x, w = (1 - d²/R²)³: the level set's kernel sum (stages/level_set.h). Returns
/// {Σw, Σw·ex, Σw·ey, Σw·ez}. `count`: the arrays' length (a tail's vector may read past its
/// span but not past the arrays).
void kernel_sum(const float* px, const float* py, const float* pz, size_t count, const uint32_t* spans, int nspans,
                const double x[3], double R2, double inv_R2, double out[4]);

/// stages/surface.h's advect_surface_phi along the row (j, k) of an n[0] x n[1] x n[2] grid, in
/// whole vectors from its first cell: out = phi at the RK2 departure point of each cell centre
/// through a.vel in a.dt (grid units by a.inv_dx) where |phi| < skip, phi elsewhere. Returns
/// the cells done; the caller does the rest of the row.
size_t advect_surface_row(const G2PArgs& a, const float* phi, const int n[3], int j, int k, float skip, bool inside, float* out);

/// stages/level_set.h's kernel_sums_at: nv points, n (a multiple of 16) particle offsets.
void kernel_sums_at(const float* ex, const float* ey, const float* ez, size_t n, const float* o, int nv,
                    float inv_R2, float* out);
/// stages/level_set.h's kernel_moments_at.
void kernel_moments_at(const float* ex, const float* ey, const float* ez, size_t n, float inv_R2, float* out);

/// P2G's scatter into one tile's padded buffers (stages/p2g.cpp): component a's faces
/// [y0, ya[a]) x [z0, za[a]) of rows px[a] faces long (interleaved w·v, w), py[a] rows per slab.
struct P2GTile {
    const float *x, *y, *z, *vx, *vy, *vz;
    /// APIC: the particles' affine channels (Particles::affine), or all null for FLIP/PIC.
    const float* affine[9] = {};
    float origin[3];
    float inv_dx;
    float dx;  ///< 1 / inv_dx as the scene has it (APIC's offsets x_f - x_p)
    int n[3];  ///< cells
    int y0, z0;
    int ya[3], za[3], px[3], py[3];
    float* acc[3];

    /// Whether the tile holds any face of component a.
    bool has(int a) const { return ya[a] > y0 && za[a] > z0; }
    /// The buffer entry of component a's stencil corner `bi` (lower sample per axis), or null
    /// when the 2x2x2 stencil reaches none of the tile's faces.
    float* corner(int a, const int bi[3]) const {
        if (bi[2] + 1 < z0 || bi[2] >= za[a] || bi[1] + 1 < y0 || bi[1] >= ya[a]) return nullptr;
        const size_t sx = size_t(px[a]), sy = size_t(py[a]);
        return acc[a] + ((size_t(bi[1] - y0 + 1) + sy * size_t(bi[2] - z0 + 1)) * sx + size_t(bi[0] + 1)) * 2;
    }
    /// The row of two faces (w·v, w each) at offset (dj, dk) from a corner.
    float* row(int a, float* corner, int dj, int dk) const {
        return corner + (size_t(dj) + size_t(py[a]) * size_t(dk)) * size_t(px[a]) * 2;
    }
};

/// APIC's rows: the particle adds w·(v + C_a·(x_f - x_p)) instead of w·v. With g = dx·C_a (per
/// grid unit) that value is linear in the corner offsets: at the lower x face of row (dj, dk)
/// base = (v0 + g_y·dj) + g_z·dk with v0 = v - g·fr, at the upper one base + g_x. Computed in this
/// order by the kernels too, so their sums stay bitwise these.
inline void affine_row_values(float v, const float g[3], const float fr[3], int dj, int dk, float& lo, float& hi) {
    const float v0 = v - (g[0] * fr[0] + g[1] * fr[1] + g[2] * fr[2]);
    lo = (v0 + (dj ? g[1] : 0.0f)) + (dk ? g[2] : 0.0f);
    hi = lo + g[0];
}
/// Adds one particle's trilinear weights (fractions fr per axis) and weighted velocity to the
/// 2x2 rows at a corner: v at every face, or with APIC's g (null otherwise) affine_row_values.
/// The scalar reference's arithmetic, which the kernels match bit for bit.
inline void add_rows_scalar(const P2GTile& t, int a, float* corner, const float fr[3], float v,
                            const float* g = nullptr) {
    const float wx0 = 1 - fr[0], wx1 = fr[0], wy[2] = {1 - fr[1], fr[1]}, wz[2] = {1 - fr[2], fr[2]};
    for (int dk = 0; dk < 2; ++dk)
        for (int dj = 0; dj < 2; ++dj) {
            float* r = t.row(a, corner, dj, dk);
            const float wyz = wy[dj] * wz[dk];
            const float w0 = wx0 * wyz, w1 = wx1 * wyz;
            float lo = v, hi = v;
            if (g) affine_row_values(v, g, fr, dj, dk, lo, hi);
            r[0] += w0 * lo;
            r[1] += w0;
            r[2] += w1 * hi;
            r[3] += w1;
        }
}
/// g = dx·C_a of particle q for component a (APIC tiles only: t.affine set).
inline void affine_step(const P2GTile& t, int a, uint32_t q, float dx, float g[3]) {
    for (int d = 0; d < 3; ++d) g[d] = dx * t.affine[3 * a + d][q];
}
/// Adds particles [begin, end) to the tile, in order: bitwise the scalar reference's sums.
void p2g_scatter(const P2GTile& t, uint32_t begin, uint32_t end);

/// Binning's cell index of particles [begin, end): bitwise GridSpec::cell_of (the same
/// double-precision division and floor, clamped to the grid), x fastest.
void cells_of(const float* x, const float* y, const float* z, size_t begin, size_t end, const double origin[3],
              double dx, const int n[3], uint32_t* out);

/// Red-black Gauss-Seidel half sweeps of the rows [r0, r1) of a colour-split multigrid level
/// (MultigridLevel::split; r = j + ny·k): each row's cells of colour `color` in its span
/// [row_begin[r], row_end[r]), own[m] = (b[m] - Σ couplings · neighbours) · inv[m], couplings v
/// or 0 by links6's bits, the ±x neighbours the other colour's slots m + p - 1 and m + p (p the
/// cells' parity along x), ±y and ±z slot m of the rows beside. A row's last partial vector is
/// stored masked. Any row, its end cells included: the level's padding keeps every neighbour read
/// in memory and off the slots being written. The scalar sweep's products in its order, no FMA
/// (bitwise, up to the sign of a zero). The arrays are the level's, from
/// their first slot; a row's slot 0 of colour c is at c·half + lead + r·hx.
struct SplitSweep {
    float* x;
    const float *b, *inv;
    const uint8_t* links6;
    float v;
    size_t lead, half, hx;
    int ny, color;
    const int32_t *row_begin, *row_end;
};
void rb_rows_split(const SplitSweep& s, size_t r0, size_t r1);

/// The residual r = b - A x of a row of a colour-split level, in natural order: the cell pairs
/// (2m, 2m + 1) for m in [m0, m1), the last partial vector too (only its pairs are written);
/// returns m1. `e` names the arrays (at the row's first slot) of the colour of the row's even
/// cells, `o` those of its odd cells. The level's padding lets any row and its end cells take
/// the full stencil (a coupling to a cell outside the grid is 0). The scalar residual's
/// products in its order (bitwise, up to the sign of a zero).
struct SplitRows {
    const float *x, *b, *diag;
    const uint8_t* links6;
};
int residual_row_split(float* r, const SplitRows& e, const SplitRows& o, float v, size_t m0, size_t m1, size_t hy,
                       size_t hz);

/// The prolongation's add into a row of a colour-split level: for m in [m0, m1), whole vectors,
/// the even cell 2m (slot m of xe, flags le) gets Σ_q wc[q]·(¼ c_q[m-1] + ¾ c_q[m]) and the odd
/// cell 2m + 1 (slot m of xo, flags lo) Σ_q wc[q]·(¾ c_q[m] + ¼ c_q[m+1]), c_q the four coarse
/// rows, where bit 6 of the flags says the cell is an unknown; the last partial vector through
/// a buffer (no slot of xe, xo past m1 is read or written: another task may own it). Returns
/// m1. No pair may reach past the coarse rows, but the coarse loads of the last vector do: the
/// coarse x (natural order) is padded by a vector. Bitwise the scalar loop.
int prolong_row_split(float* xe, float* xo, const uint8_t* le, const uint8_t* lo, const float* const crow[4],
                      const float wc[4], size_t m0, size_t m1);

/// The restriction into one coarse row (pressure/multigrid.cpp): coarse cell I gets
/// Σ_q w[q]·(¼(f_q[2I-1] + f_q[2I+2]) + ¾(f_q[2I] + f_q[2I+1])) over the 16 fine rows f_q, or 0
/// where it is not an unknown. Natural order: cells I in [i0, i1), whole vectors, unknown[I] the
/// flags, out[I] the result; reads fine cells 2·i0-2 .. 2·i1+1, so i0 >= 1 and 2·i1+2 must not
/// pass the fine rows' ends. Returns i1, or i0 for fewer cells than a vector (none done; the
/// last vector may overlap the one before it). Bitwise the scalar loop.
int restrict_row(const float* const rows[16], const float w[16], size_t i0, size_t i1, const uint8_t* unknown,
                 float* out);
/// restrict_row into a colour-split coarse row: the pairs (2m, 2m + 1) for m in [m0, m1), whole
/// vectors; the even cell goes to out_e[m] (flags le[m], bit 6 the unknown), the odd one to
/// out_o[m]. Reads fine cells 4·m0-1 .. 4·m1; m0 >= 1. Returns m1, or m0 for fewer pairs than
/// a vector.
int restrict_row_split(const float* const rows[16], const float w[16], size_t m0, size_t m1, const uint8_t* le,
                       const uint8_t* lo, float* out_e, float* out_o);

/// One row of a velocity-extrapolation layer (stages/extrapolate.cpp). `flag` are the
/// layer's snapshot of the validity flags (0 or not): the row itself, then the rows at -y, +y,
/// -z, +z (a row of zeros where the grid ends); `vel` the same rows' velocities (any row of the
/// grid where it ends: only lanes whose flag is set are used). `out`, `out_flag` are the row's
/// velocities and flags, updated in place; `out` may be vel[0] (a face that gains a value is not
/// valid in the snapshot, so no face this row reads changes).
struct ExtrapolateRow {
    const uint8_t* flag[5];
    const float* vel[5];
    float* out;
    uint8_t* out_flag;
};
/// The faces i in [i0, i1] of the row that are not valid but have a valid neighbour get the
/// mean of their valid neighbours, summed in double in the order -x, +x, -y, +y, -z, +z, and
/// become valid: bitwise the scalar loop. Reads faces i0 - 1 .. i1 + 1 of the row, so
/// 1 <= i0 and i1 + 1 must be a face of the row. Returns false (none done) when the range is
/// shorter than a vector; else true, with the first and the last face that gained a value in
/// gained[0], gained[1] (gained[0] > gained[1]: none). The last vector may overlap the one
/// before it (it computes the same values again).
bool extrapolate_row(const ExtrapolateRow& r, int i0, int i1, int gained[2]);

}  // namespace flipsim::simd
