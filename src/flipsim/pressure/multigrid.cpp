#include "flipsim/pressure/multigrid.h"

#include <algorithm>

#include "flipsim/core/heap.h"
#include "flipsim/core/parallel.h"
#include "flipsim/grid/cell_box.h"
#include "flipsim/simd/simd.h"
#if FLIPSIM_HAVE_HWY
#include "flipsim/simd/particle_kernels.h"
#endif

namespace flipsim {

namespace {
template <class T> void fill_parallel(std::vector<T>& v, size_t n, T value) {
    resize_tight(v, n);
    // Through a plain pointer: a byte store through v[c] may alias the vector's own pointer,
    // which then is reloaded per element and the loop is not vectorized.
    T* const p = v.data();
    parallel_chunks(n, 16384, [p, value](size_t b, size_t e) { std::fill(p + b, p + e, value); });
}

// A level at least this large is stored colour-split and swept vectorized; smaller ones fit in
// cache, where the layout's set-up would cost more than it saves.
[[maybe_unused]] constexpr size_t kSplitCells = size_t(1) << 16;
// Slots around each colour's cells, beyond a slab (one k layer) of slots: a stencil reaches a
// slab and a slot before and after its cell, and the sweep kernel's last, masked vector loads
// up to a vector past the last row's slots. So every row, also those on the domain's sides and
// their end cells, takes the interior stencil: what it reads beyond the grid is padding (0,
// with coupling 0), and it never reads slots that another task writes.
constexpr size_t kSplitPad = 64;
// Floats after a level's natural-order x (and x2, which Jacobi swaps with it, and x_natural):
// the prolongation kernel's last, partial vector loads a whole vector of the coarse row from
// slot m + 1 (simd::prolong_row_split), which past the level's last row would read beyond the
// array. They hold 0 and nothing writes them.
constexpr size_t kVectorPad = 64;

/// Rows of a level in chunks of about 8k cells: coarse levels run in one task, and the fine
/// level in a few dozen, so scheduling costs little next to the sweeps themselves. The chunks
/// depend only on the level's size, never on the thread count.
inline size_t level_grain(const MultigridLevel& L) { return std::max<size_t>(1, 8192 / size_t(std::max(L.n.x, 1))); }
template <class F>
void for_level_rows(const MultigridLevel& L, F&& body) {
    const size_t rows = size_t(L.n.y) * size_t(L.n.z);
    parallel_chunks(rows, level_grain(L), [&](size_t b, size_t e) {
        int j = int(b % size_t(L.n.y)), k = int(b / size_t(L.n.y));
        for (size_t r = b; r < e; ++r, ++j) {
            if (j == L.n.y) { j = 0; ++k; }
            // Interior rows have all six neighbours of every cell in memory; couplings to a
            // missing neighbour are 0 (plus[] is 0 at the domain's + side), so reading across
            // a row end is harmless and the stencil needs no bounds tests.
            const bool interior = j > 0 && j + 1 < L.n.y && k > 0 && k + 1 < L.n.z;
            body(j, k, r, interior);
        }
    });
}

/// Σ_nb A_c,nb x_nb on one level (the off-diagonal part of row c), for the cell c at (i, j, k).
/// Every level stores its couplings (0 to a non-unknown), and a non-unknown cell has A_cc = 1
/// with b = 0, so it stays at x = 0 without a test. Uniform levels keep one coupling value and
/// a byte of link bits per cell instead of three float arrays (a third of the memory traffic
/// of a sweep); the terms are added in the same order either way.
template <bool Interior, bool Uniform>
inline float off_diagonal(const MultigridLevel& L, const float* x, size_t c, int i, int j, int k) {
    const size_t sy = size_t(L.n.x), sz = size_t(L.n.x) * size_t(L.n.y);
    float cp[6];  // couplings: +x, -x, +y, -y, +z, -z
    if constexpr (Uniform) {
        const uint8_t* lk = L.links.data();
        const float v = L.link_value;
        const uint8_t me = lk[c];
        cp[0] = (me & 1) ? v : 0.0f;
        cp[2] = (me & 2) ? v : 0.0f;
        cp[4] = (me & 4) ? v : 0.0f;
        cp[1] = (Interior || i > 0) && (lk[c - 1] & 1) ? v : 0.0f;
        cp[3] = (Interior || j > 0) && (lk[c - sy] & 2) ? v : 0.0f;
        cp[5] = (Interior || k > 0) && (lk[c - sz] & 4) ? v : 0.0f;
    } else {
        const float* px = L.plus[0].data();
        const float* py = L.plus[1].data();
        const float* pz = L.plus[2].data();
        cp[0] = px[c];
        cp[2] = py[c];
        cp[4] = pz[c];
        cp[1] = (Interior || i > 0) ? px[c - 1] : 0.0f;
        cp[3] = (Interior || j > 0) ? py[c - sy] : 0.0f;
        cp[5] = (Interior || k > 0) ? pz[c - sz] : 0.0f;
    }
    if constexpr (Interior) {
        (void)i; (void)j; (void)k;
        return cp[0] * x[c + 1] + cp[1] * x[c - 1] + cp[2] * x[c + sy] + cp[3] * x[c - sy] +
               cp[4] * x[c + sz] + cp[5] * x[c - sz];
    } else {
        float s = 0.0f;
        if (i + 1 < L.n.x) s += cp[0] * x[c + 1];
        if (i > 0) s += cp[1] * x[c - 1];
        if (j + 1 < L.n.y) s += cp[2] * x[c + sy];
        if (j > 0) s += cp[3] * x[c - sy];
        if (k + 1 < L.n.z) s += cp[4] * x[c + sz];
        if (k > 0) s += cp[5] * x[c - sz];
        return s;
    }
}
template <bool Interior, bool Uniform>
inline float apply_row(const MultigridLevel& L, const float* x, size_t c, int i, int j, int k) {
    return L.diag[c] * x[c] + off_diagonal<Interior, Uniform>(L, x, c, i, j, k);
}

/// Calls f.template operator()<Interior, Uniform>() with the row's and the level's flags as
/// compile-time constants.
template <class F>
inline void dispatch(bool interior, bool uniform, F&& f) {
    if (interior) {
        if (uniform) f.template operator()<true, true>(); else f.template operator()<true, false>();
    } else {
        if (uniform) f.template operator()<false, true>(); else f.template operator()<false, false>();
    }
}

/// Colour-split levels (MultigridLevel::split). Slot 0 of row `row` of colour 0 (colour 1's
/// is L.half further).
inline size_t split_row(const MultigridLevel& L, size_t row) { return L.lead + row * L.hx; }
/// The slot of cell (i, j, k) in row `row`.
inline size_t split_slot(const MultigridLevel& L, int i, int j, int k, size_t row) {
    return size_t((i + j + k) & 1) * L.half + split_row(L, row) + size_t(i >> 1);
}
/// x at natural cell index c (any cell in memory): for the stencils that reach across a row end.
inline float split_value(const MultigridLevel& L, size_t c) {
    const size_t row = c / size_t(L.n.x);
    const int i = int(c % size_t(L.n.x)), j = int(row % size_t(L.n.y)), k = int(row / size_t(L.n.y));
    return L.x[split_slot(L, i, j, k, row)];
}
/// off_diagonal() on a split level for cell i of colour slot `own` in row `row`: the same
/// terms in the same order. An interior row's row-end cells (Interior, used by the residual)
/// read the wrapped cells off_diagonal reads, through split_value.
template <bool Interior>
inline float split_off_diagonal(const MultigridLevel& L, size_t own, size_t row, int i, int j, int k) {
    const uint8_t l = L.links6[own];
    const float v = L.link_value;
    const float cp[6] = {(l & 1) ? v : 0.0f, (l & 2) ? v : 0.0f, (l & 4) ? v : 0.0f,
                         (l & 8) ? v : 0.0f, (l & 16) ? v : 0.0f, (l & 32) ? v : 0.0f};
    const int other = 1 - ((i + j + k) & 1);
    // The other colour's slot m of this row (pointer steps, signed: the -y and -z neighbours lie
    // before it in the array).
    const float* xo = L.x.data() + size_t(other) * L.half + split_row(L, row) + size_t(i >> 1);
    const ptrdiff_t p = i & 1, hy = ptrdiff_t(L.hx), hz = ptrdiff_t(L.hx) * L.n.y;
    if constexpr (Interior) {
        const size_t c = row * size_t(L.n.x) + size_t(i);
        const float xp = i + 1 < L.n.x ? xo[p] : split_value(L, c + 1);
        const float xm = i > 0 ? xo[p - 1] : split_value(L, c - 1);
        return cp[0] * xp + cp[1] * xm + cp[2] * xo[hy] + cp[3] * xo[-hy] + cp[4] * xo[hz] + cp[5] * xo[-hz];
    } else {
        float s = 0.0f;
        if (i + 1 < L.n.x) s += cp[0] * xo[p];
        if (i > 0) s += cp[1] * xo[p - 1];
        if (j + 1 < L.n.y) s += cp[2] * xo[hy];
        if (j > 0) s += cp[3] * xo[-hy];
        if (k + 1 < L.n.z) s += cp[4] * xo[hz];
        if (k > 0) s += cp[5] * xo[-hz];
        return s;
    }
}

/// r = b - A x on one level.
void residual(const MultigridLevel& L, const std::vector<float>& x, std::vector<float>& r) {
    for_level_rows(L, [&](int j, int k, size_t row, bool interior) {
        const size_t base = size_t(L.n.x) * row;
        if (L.split) {  // apply_row's terms in its order; r in natural order
            auto cell = [&](int i) {
                const size_t q = split_slot(L, i, j, k, row);
                const float off = interior ? split_off_diagonal<true>(L, q, row, i, j, k)
                                           : split_off_diagonal<false>(L, q, row, i, j, k);
                r[base + i] = L.b[q] - (L.diag[q] * x[q] + off);
            };
            int i = L.row_begin[row];
            const int i1 = L.row_end[row];
#if FLIPSIM_HAVE_HWY
            // The pairs (2m, 2m + 1) over the span, vectorized, on any row (the padding): a
            // pair's cell off the span gets r = 0, as it holds. A last odd cell of the grid's
            // row (odd n.x) stays scalar: its pair would write the next row.
            const size_t m0 = size_t(i) / 2, m1 = std::min(size_t(i1 + 1) / 2, size_t(L.n.x) / 2);
            if (simd_enabled() && m1 > m0) {
                const size_t rb = split_row(L, row), ce = size_t((j + k) & 1), co = 1 - ce;
                auto rows = [&](size_t c) {
                    const size_t at = c * L.half + rb;
                    return simd::SplitRows{L.x.data() + at, L.b.data() + at, L.diag.data() + at, L.links6.data() + at};
                };
                const size_t m = size_t(simd::residual_row_split(r.data() + base, rows(ce), rows(co), L.link_value, m0,
                                                                 m1, L.hx, L.hx * size_t(L.n.y)));
                i = std::max(i, int(2 * m));
            }
#endif
            for (; i < i1; ++i) cell(i);
            return;
        }
        dispatch(interior, L.uniform_links, [&]<bool I, bool U>() {
            for (int i = L.row_begin[row]; i < L.row_end[row]; ++i)
                r[base + i] = L.b[base + i] - apply_row<I, U>(L, x.data(), base + i, i, j, k);
        });
    });
}

/// One damped Jacobi sweep from x into out (a gather: independent of the thread count).
void jacobi_sweep(const MultigridLevel& L, float w, const std::vector<float>& x, std::vector<float>& out) {
    for_level_rows(L, [&](int j, int k, size_t row, bool interior) {
        const size_t base = size_t(L.n.x) * row;
        dispatch(interior, L.uniform_links, [&]<bool I, bool U>() {
            for (int i = L.row_begin[row]; i < L.row_end[row]; ++i) {
                const size_t c = base + size_t(i);
                out[c] = x[c] + w * (L.b[c] - apply_row<I, U>(L, x.data(), c, i, j, k)) * L.inv_diag[c];
            }
        });
    });
}

/// One row of a Gauss-Seidel half sweep over the cells of one colour ((i + j + k) % 2), in
/// place: each reads only the other colour, so the result does not depend on the order or the
/// thread count. `from_zero`: the first red half sweep from x = 0, x = b / A_ii (the
/// neighbours are all 0), so x needs no clearing first; the black half sweep that follows
/// overwrites the rest.
inline void color_row(MultigridLevel& L, int j, int k, bool interior, int color, bool from_zero) {
    float* x = L.x.data();
    const size_t row = size_t(j) + size_t(L.n.y) * size_t(k);
    const size_t base = size_t(L.n.x) * row;
    int i0 = L.row_begin[row];
    if (((i0 + j + k) & 1) != color) ++i0;
    const int i1 = L.row_end[row];
    if (from_zero) {
        for (int i = i0; i < i1; i += 2) x[base + i] = L.b[base + i] * L.inv_diag[base + i];
        return;
    }
    dispatch(interior, L.uniform_links, [&]<bool I, bool U>() {
        for (int i = i0; i < i1; i += 2) {
            const size_t c = base + size_t(i);
            // The row's first and last cells take the bounds-tested stencil even in an interior
            // row: across the row end lies a cell of the same colour in another row, which this
            // half sweep may be writing (its coupling is 0, but the read would still race).
            if (I && (i == 0 || i + 1 == L.n.x))
                x[c] = (L.b[c] - off_diagonal<false, U>(L, x, c, i, j, k)) * L.inv_diag[c];
            else
                x[c] = (L.b[c] - off_diagonal<I, U>(L, x, c, i, j, k)) * L.inv_diag[c];
        }
    });
}

/// color_row() on a split level, for the from-zero half sweep and without the SIMD kernels (the
/// others go through simd::rb_rows_split, in rb_sweeps): the same values. It writes one
/// colour's array and reads only the other's, so rows run in any order at once.
inline void split_color_row(MultigridLevel& L, int j, int k, int color, bool from_zero) {
    const size_t row = size_t(j) + size_t(L.n.y) * size_t(k);
    int i = L.row_begin[row];
    if (((i + j + k) & 1) != color) ++i;
    const int i1 = L.row_end[row];
    if (i >= i1) return;
    const size_t rb = split_row(L, row), at = size_t(color) * L.half + rb;
    float* own = L.x.data() + at;
    const float* b = L.b.data() + at;
    const float* inv = L.inv_diag.data() + at;
    const size_t m0 = size_t(i >> 1), m1 = m0 + size_t(i1 - i + 1) / 2;  // the slots of cells i, i + 2, ... < i1
    if (from_zero) {
        for (size_t m = m0; m < m1; ++m) own[m] = b[m] * inv[m];
        return;
    }
    for (; i < i1; i += 2) {
        const size_t m = size_t(i >> 1);
        own[m] = (b[m] - split_off_diagonal<false>(L, at + m, row, i, j, k)) * inv[m];
    }
}

/// `sweeps` red-black sweeps: 2·sweeps half sweeps of colours first, 1 - first, first, ...
/// A half sweep reads only cells it does not write, so its rows run in any order at once and
/// the result does not depend on the thread count.
void rb_sweeps(MultigridLevel& L, int first, int sweeps, bool from_zero) {
    for (int st = 0; st < 2 * sweeps; ++st) {
        const int color = first ^ (st & 1);
        const bool zero = from_zero && st == 0;
#if FLIPSIM_HAVE_HWY
        // A kernel call per chunk of rows; every row takes it, end cells included (the padding
        // around each colour, kSplitPad), with the bounded scalar stencil's values up to the
        // sign of a zero (it adds the couplings the bounded one leaves out, all 0).
        if (L.split && !zero && simd_enabled()) {
            const simd::SplitSweep sw{L.x.data(), L.b.data(), L.inv_diag.data(), L.links6.data(), L.link_value,
                                      L.lead, L.half, L.hx, L.n.y, color, L.row_begin.data(), L.row_end.data()};
            parallel_chunks(size_t(L.n.y) * size_t(L.n.z), level_grain(L),
                            [&](size_t b, size_t e) { simd::rb_rows_split(sw, b, e); });
            continue;
        }
#endif
        for_level_rows(L, [&](int j, int k, size_t, bool interior) {
            if (L.split) split_color_row(L, j, k, color, zero);
            else color_row(L, j, k, interior, color, zero);
        });
    }
}

/// Boundary lists this short take less time than handing them to the threads; longer ones go
/// in chunks of this size (the 64³ splash's level 0 has 12k cells a colour: run on one thread,
/// the sweeps cost more than the iterations they save). Chunks of 1024 rather than 2048 keep
/// both threads busier on the short lists of the coarser levels: `BM_VCycle/64` 1.18–1.20 →
/// 1.07–1.08 ms, `BM_MgpcgSolve/64` 15.2–15.5 → 13.2–13.3 ms (512: no better).
constexpr size_t kSerialBoundary = 1024;

/// One Gauss-Seidel half sweep of colour `color` over the level's boundary band only (the
/// boundary smoothing of McAdams et al. 2010). Its cells read only the other colour, so they
/// run in any order at once, and the result does not depend on the thread count.
void boundary_sweep(MultigridLevel& L, int color) {
    const std::vector<uint32_t>& cells = L.boundary[color];
    auto chunked = [&](auto&& run) {
        if (cells.size() <= kSerialBoundary) run(size_t(0), cells.size());
        else parallel_chunks(cells.size(), kSerialBoundary, run);
    };
    if (L.split) {
        // Entries are slot·2 + (i & 1). The level's padding keeps every neighbour read in
        // memory, and a coupling to a cell that is no neighbour (across a row end, outside the
        // grid) is 0, so the stencil needs no bounds tests, as in simd::rb_rows_split.
        float* x = L.x.data();
        const float* b = L.b.data();
        const float* inv = L.inv_diag.data();
        const uint8_t* links = L.links6.data();
        const float v = L.link_value;
        const ptrdiff_t other = color ? -ptrdiff_t(L.half) : ptrdiff_t(L.half);
        const ptrdiff_t hy = ptrdiff_t(L.hx), hz = ptrdiff_t(L.hx) * L.n.y;
        chunked([&, x, b, inv, links](size_t b0, size_t e0) {
            for (size_t q = b0; q < e0; ++q) {
                const size_t m = cells[q] >> 1;
                const ptrdiff_t p = cells[q] & 1;
                const float* xo = x + ptrdiff_t(m) + other;
                const uint8_t l = links[m];
                const float s = ((l & 1) ? v : 0.0f) * xo[p] + ((l & 2) ? v : 0.0f) * xo[p - 1] +
                                ((l & 4) ? v : 0.0f) * xo[hy] + ((l & 8) ? v : 0.0f) * xo[-hy] +
                                ((l & 16) ? v : 0.0f) * xo[hz] + ((l & 32) ? v : 0.0f) * xo[-hz];
                x[m] = (b[m] - s) * inv[m];
            }
        });
        return;
    }
    const size_t nx = size_t(L.n.x), ny = size_t(L.n.y);
    chunked([&](size_t b0, size_t e0) {
        for (size_t q = b0; q < e0; ++q) {
            const size_t c = cells[q];
            const size_t row = c / nx;
            const int i = int(c - row * nx), j = int(row % ny), k = int(row / ny);
            const float off = L.uniform_links ? off_diagonal<false, true>(L, L.x.data(), c, i, j, k)
                                              : off_diagonal<false, false>(L, L.x.data(), c, i, j, k);
            L.x[c] = (L.b[c] - off) * L.inv_diag[c];
        }
    });
}

/// `sweeps` boundary sweeps: 2·sweeps half sweeps of colours first, 1 - first, first, ... (as
/// rb_sweeps), so the post-smoothing's call with the other first colour mirrors the pre-smoothing's.
void boundary_sweeps(MultigridLevel& L, int first, int sweeps) {
    for (int st = 0; st < 2 * sweeps; ++st) boundary_sweep(L, first ^ (st & 1));
}

/// The boundary band of a level (MultigridLevel::boundary): its unknowns with a face
/// neighbour that is no unknown (AIR, solid, or beyond the domain's side). Rows are counted,
/// then each fills its own stretch of the lists, so they come out in cell order.
void find_boundary(MultigridLevel& L) {
    const Index3 n = L.n;
    const size_t rows = size_t(n.y) * size_t(n.z), sy = size_t(n.x), sz = sy * size_t(n.y);
    const uint8_t* u = L.unknown.data();
    auto in_band = [&, u](size_t c, int i, int j, int k) {
        if (!u[c]) return false;
        if (i == 0 || j == 0 || k == 0 || i + 1 == n.x || j + 1 == n.y || k + 1 == n.z) return true;
        return !(u[c - 1] & u[c + 1] & u[c - sy] & u[c + sy] & u[c - sz] & u[c + sz]);
    };
    std::vector<uint32_t>& count = L.boundary_count;
    count.assign(2 * rows + 2, 0);
    parallel_for_each(rows, [&](size_t row) {
        const int j = int(row % size_t(n.y)), k = int(row / size_t(n.y));
        uint32_t c2[2] = {0, 0};
        for (int i = L.row_begin[row]; i < L.row_end[row]; ++i)
            c2[(i + j + k) & 1] += in_band(row * sy + size_t(i), i, j, k);
        count[2 * (row + 1)] = c2[0];
        count[2 * (row + 1) + 1] = c2[1];
    }, 64);
    for (size_t r = 0; r < rows; ++r) {
        count[2 * (r + 1)] += count[2 * r];
        count[2 * (r + 1) + 1] += count[2 * r + 1];
    }
    for (int c = 0; c < 2; ++c) L.boundary[c].resize(count[2 * rows + size_t(c)]);
    parallel_for_each(rows, [&](size_t row) {
        const int j = int(row % size_t(n.y)), k = int(row / size_t(n.y));
        uint32_t at[2] = {count[2 * row], count[2 * row + 1]};
        for (int i = L.row_begin[row]; i < L.row_end[row]; ++i) {
            const size_t c = row * sy + size_t(i);
            if (!in_band(c, i, j, k)) continue;
            const int color = (i + j + k) & 1;
            L.boundary[color][at[color]++] =
                L.split ? uint32_t(2 * split_slot(L, i, j, k, row) + size_t(i & 1)) : uint32_t(c);
        }
    }, 64);
}

/// Stores a level colour-split (MultigridLevel::split) once it is built in natural order; A
/// (level 0 only) gives the slots of its unknowns.
[[maybe_unused]] void make_split(MultigridLevel& L, const PoissonSystem* A, Index3 origin) {
    const Index3 n = L.n;
    L.split = true;
    L.hx = size_t(n.x + 1) / 2;
    const size_t slab = L.hx * size_t(n.y);
    L.lead = slab + kSplitPad;
    L.half = slab * size_t(n.z) + slab + kSplitPad;
    const size_t slots = L.lead + 2 * L.half;
    // Padding slots (odd n.x, kSplitPad) keep A_ii = 1, b = x = 0 and no links, as cells off the
    // spans do; nothing writes them.
    std::vector<float>& diag = L.spare_diag;
    std::vector<float>& inv = L.spare_inv;
    fill_parallel(diag, slots, 1.0f);
    fill_parallel(inv, slots, 1.0f);
    fill_parallel(L.links6, slots, uint8_t(0));
    const size_t sy = size_t(n.x), sz = sy * size_t(n.y);
    // Plain pointers: the byte stores would otherwise make every vector's pointer a reload.
    const uint8_t* lk = L.links.data();
    const uint8_t* unknown = L.unknown.data();
    const float* nat_diag = L.diag.data();
    const float* nat_inv = L.inv_diag.data();
    float* sdiag = diag.data();
    float* sinv = inv.data();
    uint8_t* links6 = L.links6.data();
    const size_t half = L.half, hx = L.hx, lead = L.lead;
    parallel_rows(n.y, n.z, [&, lk, unknown, nat_diag, nat_inv, sdiag, sinv, links6, lead](int j, int k) {
        const size_t row = size_t(j) + size_t(n.y) * size_t(k), base = row * sy;
        const uint8_t* ly = j > 0 ? lk + base - sy : nullptr;
        const uint8_t* lz = k > 0 ? lk + base - sz : nullptr;
        // Only the row's span: off it no cell is an unknown and none is linked (links join two
        // unknowns), so the fills above already hold its values (A_ii = 1, no link bits).
        for (int i = L.row_begin[row]; i < L.row_end[row]; ++i) {
            const size_t c = base + size_t(i), q = size_t((i + j + k) & 1) * half + lead + row * hx + size_t(i >> 1);
            sdiag[q] = nat_diag[c];
            sinv[q] = nat_inv[c];
            const uint8_t me = lk[c];
            uint8_t bits = uint8_t((me & 1) | ((me & 2) << 1) | ((me & 4) << 2));
            if (i > 0 && (lk[c - 1] & 1)) bits |= 2;
            if (ly && (ly[i] & 2)) bits |= 8;
            if (lz && (lz[i] & 4)) bits |= 32;
            if (unknown[c]) bits |= 64;
            links6[q] = bits;
        }
    });
    L.diag.swap(diag);
    L.inv_diag.swap(inv);
    L.links.clear();
    fill_parallel(L.x, slots, 0.0f);
    fill_parallel(L.b, slots, 0.0f);
    if (A) {
        resize_tight(L.unknown_slot, A->size());
        // Row by row through the box's cells (no divisions to find an unknown's cell
        // coordinates), each row read from A's grid.
        const int32_t* uoc = A->unknown_of_cell.data();
        uint32_t* slot = L.unknown_slot.data();
        parallel_rows(n.y, n.z, [&, uoc, slot](int j, int k) {
            const size_t row = size_t(j) + size_t(n.y) * size_t(k);
            const size_t base = flat_index(A->n, origin.x, origin.y + j, origin.z + k);
            for (int i = 0; i < n.x; ++i) {
                const int32_t u = uoc[base + size_t(i)];
                if (u >= 0) slot[u] = uint32_t(split_slot(L, i, j, k, row));
            }
        });
    } else {
        fill_parallel(L.x_natural, n.count() + kVectorPad, 0.0f);  // cells off the spans stay 0
    }
}
/// f(u, i, j, k) for A's unknowns u in [b, e) and their cells' coordinates: the cells ascend,
/// so a cell's row takes a division only where they leave the last one's row.
template <class F>
void for_unknown_cells(const PoissonSystem& A, size_t b, size_t e, F&& f) {
    const size_t nx = size_t(A.n.x), ny = size_t(A.n.y);
    const uint32_t* cell_of = A.cell_of_unknown.data();
    size_t row_start = 0, row_end = 0;
    int j = 0, k = 0;
    for (size_t u = b; u < e; ++u) {
        const size_t c = cell_of[u];
        if (c >= row_end) {
            const size_t row = c / nx;
            row_start = row * nx;
            row_end = row_start + nx;
            j = int(row % ny);
            k = int(row / ny);
        }
        f(u, int(c - row_start), j, k);
    }
}

/// The unknowns' bounding box (empty without unknowns).
CellBox unknown_box(const PoissonSystem& A) {
    const CellBox none{A.n, {0, 0, 0}};
    return parallel_reduce_chunks(
        A.size(), 65536, none,
        [&](size_t b, size_t e) {
            CellBox box = none;
            for_unknown_cells(A, b, e, [&](size_t, int i, int j, int k) {
                const int c[3] = {i, j, k};
                for (int d = 0; d < 3; ++d) {
                    box.lo[d] = std::min(box.lo[d], c[d]);
                    box.hi[d] = std::max(box.hi[d], c[d] + 1);
                }
            });
            return box;
        },
        [](CellBox x, const CellBox& y) {
            for (int d = 0; d < 3; ++d) {
                x.lo[d] = std::min(x.lo[d], y.lo[d]);
                x.hi[d] = std::max(x.hi[d], y.hi[d]);
            }
            return x;
        });
}
}  // namespace

bool multigrid_applicable(const PoissonSystem& A) { return A.neumann_free; }

size_t MultigridPreconditioner::stored_cells() const {
    size_t c = 0;
    for (const MultigridLevel& L : levels_) c += L.n.count();
    return c;
}


void MultigridPreconditioner::build(const PoissonSystem& A, const MultigridParams& p) {
    // Runs once per solve, so every pass is parallel and the levels' storage is reused.
    params_ = p;
    // Level count: halve the grid until an axis would drop below coarsest_size.
    size_t levels = 1;
    for (Index3 nf = A.n;; ++levels) {
        if (std::min({nf.x, nf.y, nf.z}) / 2 < p.coarsest_size && levels > 1) break;
        if (std::min({nf.x, nf.y, nf.z}) < 2 * p.coarsest_size) break;
        nf = {(nf.x + 1) / 2, (nf.y + 1) / 2, (nf.z + 1) / 2};
    }
    // The levels hold the unknowns' bounding box, not the whole grid, with the V-cycle's bits:
    // a cell a side of non-unknowns around it (unless the box reaches the domain's side), so on
    // every level the box's outer layer is no unknown (a coarse cell with a non-unknown child is
    // none) and no unknown's stencil, restriction or prolongation reaches past the box (where
    // the whole grid holds non-unknowns, with x = 0); its lower corner a multiple of the
    // coarsest cell, so each level's box starts on a coarse cell's first child and on an even
    // cell (the red-black colours stay the grid's). The levels' count and the unknowns' order
    // are the grid's; the box's sizes halve as the grid's do. (A level may be colour-split over
    // the grid and not over a smaller box, kSplitCells: the two layouts agree up to the sign of
    // a zero, as the vectorized sweeps and the scalar ones do.)
    origin_ = {0, 0, 0};
    Index3 n0 = A.n;
    if (p.crop && A.size() > 0) {
        const CellBox box = unknown_box(A);
        const int align = 1 << (levels - 1);
        for (int d = 0; d < 3; ++d) {
            origin_[d] = std::max(0, box.lo[d] - 1) / align * align;
            n0[d] = std::min(A.n[d], box.hi[d] + 1) - origin_[d];
        }
    }
    cropped_ = !(n0 == A.n);
    std::vector<Index3>& sizes = sizes_;
    sizes.assign(1, n0);
    while (sizes.size() < levels) {
        const Index3 nf = sizes.back();
        sizes.push_back({(nf.x + 1) / 2, (nf.y + 1) / 2, (nf.z + 1) / 2});
    }
    levels_.resize(levels);
    if (cropped_) {
        // Each unknown's cell in the box, in A's order.
        resize_tight(box_cell_, A.size());
        const Index3 o = origin_;
        uint32_t* out = box_cell_.data();
        parallel_chunks(A.size(), 65536, [&, out](size_t b, size_t e) {
            for_unknown_cells(A, b, e, [&](size_t u, int i, int j, int k) {
                out[u] = uint32_t(flat_index(n0, i - o.x, j - o.y, k - o.z));
            });
        });
    } else {
        box_cell_.clear();
    }
    // Level 0: the fine operator over the box.
    {
        MultigridLevel& L0 = levels_[0];
        L0.n = sizes[0];
        const size_t cells = L0.n.count();
        fill_parallel(L0.unknown, cells, uint8_t(0));
        fill_parallel(L0.diag, cells, 1.0f);
        // Uniform when every coupling is 0 or -1 (no part-solid face): the usual case without
        // obstacles, where the link bits carry the whole off-diagonal part.
        const bool uniform = parallel_reduce_chunks(
            A.size(), 8192, true,
            [&](size_t b0, size_t e0) {
                for (size_t u = b0; u < e0; ++u)
                    for (int a = 0; a < 3; ++a)
                        if (A.plus[a][u] != 0.0 && A.plus[a][u] != -1.0) return false;
                return true;
            },
            [](bool x, bool y) { return x && y; });
        L0.uniform_links = uniform;
        L0.link_value = -1.0f;
        if (uniform) {
            for (int a = 0; a < 3; ++a) L0.plus[a].clear();
            fill_parallel(L0.links, cells, uint8_t(0));
        } else {
            for (int a = 0; a < 3; ++a) fill_parallel(L0.plus[a], cells, 0.0f);
            L0.links.clear();
        }
        // Plain pointers here and below: byte stores through a vector may alias its pointer.
        uint8_t* unknown = L0.unknown.data();
        float* diag = L0.diag.data();
        uint8_t* links = uniform ? L0.links.data() : nullptr;
        const uint32_t* cell_of = cropped_ ? box_cell_.data() : A.cell_of_unknown.data();
        const double* adiag = A.diag.data();
        const float* plus[3] = {A.plus[0].data(), A.plus[1].data(), A.plus[2].data()};
        parallel_for_each(A.size(), [&, unknown, diag, links, cell_of, adiag](size_t u) {
            const size_t c = cell_of[u];
            unknown[c] = 1;
            diag[c] = float(adiag[u]);
            if (links) {
                uint8_t bits = 0;
                for (int a = 0; a < 3; ++a)
                    if (plus[a][u] != 0.0f) bits |= uint8_t(1 << a);
                links[c] = bits;
            } else {
                for (int a = 0; a < 3; ++a) L0.plus[a][c] = plus[a][u];
            }
        }, 8192);
    }
    // Coarser levels (labels as in McAdams et al. 2010): a coarse cell with any AIR (Dirichlet)
    // child is Dirichlet; else it is an unknown if any child is. Each coarse cell gathers its
    // children.
    float scale = 1.0f;
    for (size_t l = 1; l < levels_.size(); ++l) {
        const MultigridLevel& F = levels_[l - 1];
        MultigridLevel& C = levels_[l];
        const Index3 nf = F.n;
        C.n = sizes[l];
        const size_t cc = C.n.count();
        resize_tight(C.unknown, cc);
        resize_tight(C.diag, cc);
        scale *= 0.25f;
        const uint8_t* fu = F.unknown.data();
        uint8_t* cu = C.unknown.data();
        float* cd = C.diag.data();
        parallel_rows(C.n.y, C.n.z, [&, fu, cu, cd](int J, int K) {
            // The (up to) four rows of children.
            const uint8_t* rows[4];
            int nrows = 0;
            for (int dk = 0; dk < 2; ++dk)
                for (int dj = 0; dj < 2; ++dj) {
                    const int j = 2 * J + dj, k = 2 * K + dk;
                    if (j < nf.y && k < nf.z) rows[nrows++] = fu + flat_index(nf, 0, j, k);
                }
            const size_t base = flat_index(C.n, 0, J, K);
            const int yz_faces = (J > 0) + (J + 1 < C.n.y) + (K > 0) + (K + 1 < C.n.z);
            for (int I = 0; I < C.n.x; ++I) {
                bool any_unknown = false, any_dirichlet = false;
                for (int r = 0; r < nrows; ++r)
                    for (int di = 0; di < 2; ++di) {
                        const int i = 2 * I + di;
                        if (i >= nf.x) continue;
                        (rows[r][i] ? any_unknown : any_dirichlet) = true;
                    }
                const bool unknown = any_unknown && !any_dirichlet;
                cu[base + size_t(I)] = unknown;
                // Diagonal: every in-domain neighbour counts (unknown: coupled; not: p = 0, as AIR).
                const int faces = (I > 0) + (I + 1 < C.n.x) + yz_faces;
                cd[base + size_t(I)] = unknown ? scale * float(faces) : 1.0f;
            }
        });
        // Couplings to the + neighbour: -scale between two unknowns, 0 otherwise (link bits).
        const size_t st[3] = {1, size_t(C.n.x), size_t(C.n.x) * size_t(C.n.y)};
        C.uniform_links = true;
        C.link_value = -scale;
        for (int a = 0; a < 3; ++a) C.plus[a].clear();
        resize_tight(C.links, cc);
        parallel_rows(C.n.y, C.n.z, [&](int J, int K) {
            const int idx[3] = {0, J, K};
            for (int I = 0; I < C.n.x; ++I) {
                const size_t c = flat_index(C.n, I, J, K);
                uint8_t bits = 0;
                for (int a = 0; a < 3; ++a) {
                    const int at = a == 0 ? I : idx[a];
                    if (C.unknown[c] && at + 1 < C.n[a] && C.unknown[c + st[a]]) bits |= uint8_t(1 << a);
                }
                C.links[c] = bits;
            }
        });
    }
    for (size_t l = 0; l < levels_.size(); ++l) {
        MultigridLevel& L = levels_[l];
        const bool coarsest = l + 1 == levels_.size();
        const size_t c = L.n.count();
        const size_t rows = size_t(L.n.y) * size_t(L.n.z);
        resize_tight(L.row_begin, rows);
        resize_tight(L.row_end, rows);
        parallel_for_each(rows, [&](size_t row) {
            const size_t base = row * size_t(L.n.x);
            int b = 0, e = L.n.x;
            while (b < e && !L.unknown[base + size_t(b)]) ++b;
            while (e > b && !L.unknown[base + size_t(e - 1)]) --e;
            L.row_begin[row] = b;
            L.row_end[row] = e;
        }, 256);
        resize_tight(L.inv_diag, c);
        parallel_for_each(c, [&](size_t q) { L.inv_diag[q] = 1.0f / L.diag[q]; }, 16384);
        // Cells off the spans must read 0 in x, b and r (the stencils and the restriction reach
        // them); x2 serves only Jacobi (the coarsest level, or every level without red-black)
        // and r only levels with a coarser one.
        fill_parallel(L.x, c + kVectorPad, 0.0f);
        fill_parallel(L.b, c, 0.0f);
        if (coarsest || !p.red_black) fill_parallel(L.x2, c + kVectorPad, 0.0f);
        else L.x2.clear();
        if (!coarsest) fill_parallel(L.r, c, 0.0f);
        else L.r.clear();
    }
    // Levels go colour-split where their sweeps vectorize: red-black, uniform couplings (the
    // coarse levels always), not the coarsest (Jacobi) and not tiny (see docs/performance.md).
    // The layout is chosen here, so a sweep gives the same bits whether or not it then runs the
    // SIMD kernel.
    for (size_t l = 0; l < levels_.size(); ++l) {
        MultigridLevel& L = levels_[l];
        L.split = false;
        L.links6.clear();
        L.unknown_slot.clear();
#if FLIPSIM_HAVE_HWY
        if (p.red_black && L.uniform_links && l + 1 < levels_.size() && simd_enabled() && L.n.count() >= kSplitCells)
            make_split(L, l == 0 ? &A : nullptr, origin_);
#endif
    }
    // The boundary band of every level that smooths (all but the coarsest).
    for (size_t l = 0; l < levels_.size(); ++l) {
        MultigridLevel& L = levels_[l];
        L.boundary[0].clear();
        L.boundary[1].clear();
        if (p.red_black && p.boundary_sweeps > 0 && l + 1 < levels_.size()) find_boundary(L);
    }
}

void MultigridPreconditioner::vcycle(size_t l) {
    MultigridLevel& L = levels_[l];
    const float w = float(params_.jacobi_omega);
    // Sweeps from x = 0: the first needs no residual (x = ω b / A_ii).
    auto jacobi = [&](int sweeps, bool from_zero) {
        int s = 0;
        if (from_zero && sweeps == 0) std::fill(L.x.begin(), L.x.end(), 0.0f);
        if (from_zero && sweeps > 0) {
            for_level_rows(L, [&](int, int, size_t row, bool) {
                const size_t base = size_t(L.n.x) * row;
                for (int i = L.row_begin[row]; i < L.row_end[row]; ++i)
                    L.x[base + i] = w * L.b[base + i] * L.inv_diag[base + i];
            });
            s = 1;
        }
        for (; s < sweeps; ++s) {
            jacobi_sweep(L, w, L.x, L.x2);
            L.x.swap(L.x2);
        }
    };
    if (l + 1 == levels_.size()) {
        jacobi(params_.coarsest_sweeps, true);
        return;
    }
    // Pre-smoothing: red-black Gauss-Seidel, red then black; post-smoothing mirrors it (black
    // then red), so the V-cycle stays symmetric.
    auto pre = [&] {
        if (params_.red_black) {
            if (params_.smoothing_sweeps == 0) std::fill(L.x.begin(), L.x.end(), 0.0f);
            rb_sweeps(L, 0, params_.smoothing_sweeps, true);
        } else {
            jacobi(params_.smoothing_sweeps, true);
        }
    };
    auto post = [&] {
        if (params_.red_black) {
            rb_sweeps(L, 1, params_.smoothing_sweeps, false);
        } else {
            jacobi(params_.smoothing_sweeps, false);
        }
    };
    pre();
    boundary_sweeps(L, 0, params_.boundary_sweeps);
    residual(L, L.x, L.r);
    // Restrict: coarse I gathers fine 2I-1 (¼), 2I (¾), 2I+1 (¾), 2I+2 (¼) per axis, over 8.
    // Per coarse row, the 16 fine rows it reads and their weights are set up once (a fine row
    // outside the grid gets weight 0).
    MultigridLevel& C = levels_[l + 1];
    const Index3 nf = L.n;
    static constexpr float wt[4] = {0.25f, 0.75f, 0.75f, 0.25f};
    for_level_rows(C, [&](int J, int K, size_t row, bool) {
        const float* rows[16];
        float wrow[16];
        for (int dk = 0; dk < 4; ++dk)
            for (int dj = 0; dj < 4; ++dj) {
                const int j = 2 * J - 1 + dj, k = 2 * K - 1 + dk;
                const bool in = j >= 0 && j < nf.y && k >= 0 && k < nf.z;
                rows[4 * dk + dj] = L.r.data() + (in ? flat_index(nf, 0, j, k) : 0);
                wrow[4 * dk + dj] = in ? wt[dj] * wt[dk] * 0.125f : 0.0f;
            }
        const size_t base = size_t(C.n.x) * row;
        auto cell = [&](int I) {
            const size_t cc = base + size_t(I);
            float& out = C.b[C.split ? split_slot(C, I, J, K, row) : cc];
            if (!C.unknown[cc]) { out = 0; return; }
            const int i0 = 2 * I - 1;
            float s = 0;
            if (i0 >= 0 && i0 + 3 < nf.x) {
                for (int q = 0; q < 16; ++q) {
                    const float* f = rows[q] + i0;
                    s += wrow[q] * (0.25f * (f[0] + f[3]) + 0.75f * (f[1] + f[2]));
                }
            } else {
                for (int q = 0; q < 16; ++q)
                    for (int di = 0; di < 4; ++di) {
                        const int i = i0 + di;
                        if (i >= 0 && i < nf.x) s += wrow[q] * wt[di] * rows[q][i];
                    }
            }
            out = s;
        };
        int I = C.row_begin[row];
        const int I1 = C.row_end[row];
#if FLIPSIM_HAVE_HWY
        // The cells whose fine cells all lie in the fine rows, vectorized (the kernels' bounds).
        if (simd_enabled()) {
            if (C.split) {
                const size_t m0 = size_t(std::max(1, (I + 1) / 2));
                const size_t m1 = size_t(std::max(0, std::min(I1 / 2, (nf.x - 1) / 4)));
                if (m1 > m0) {
                    for (; I < int(2 * m0); ++I) cell(I);
                    const size_t rb = split_row(C, row), ce = size_t((J + K) & 1) * C.half + rb,
                                 co = size_t(1 - ((J + K) & 1)) * C.half + rb;
                    I = 2 * simd::restrict_row_split(rows, wrow, m0, m1, C.links6.data() + ce, C.links6.data() + co,
                                                     C.b.data() + ce, C.b.data() + co);
                }
            } else {
                const int i0 = std::max(I, 1), i1 = std::min(I1, (nf.x - 2) / 2);
                if (i1 > i0) {
                    for (; I < i0; ++I) cell(I);
                    I = simd::restrict_row(rows, wrow, size_t(i0), size_t(i1), C.unknown.data() + base, C.b.data() + base);
                }
            }
        }
#endif
        for (; I < I1; ++I) cell(I);
    });
    vcycle(l + 1);
    if (C.split)  // the prolongation reads C's x in natural order
        for_level_rows(C, [&](int J, int K, size_t row, bool) {
            // The span's pairs (2m, 2m + 1) from the two colours' rows (a cell off the span
            // holds 0 in both orders).
            const int I0 = C.row_begin[row], I1 = C.row_end[row];
            if (I0 >= I1) return;
            float* xn = C.x_natural.data() + size_t(C.n.x) * row;
            const size_t rb = split_row(C, row);
            const float* xe = C.x.data() + size_t((J + K) & 1) * C.half + rb;
            const float* xo = C.x.data() + size_t(1 - ((J + K) & 1)) * C.half + rb;
            const size_t m0 = size_t(I0) / 2, m1 = size_t(I1) / 2;
            for (size_t m = m0; m < m1; ++m) {
                xn[2 * m] = xe[m];
                xn[2 * m + 1] = xo[m];
            }
            if (I1 & 1) xn[I1 - 1] = xe[m1];
        });
    const std::vector<float>& cx = C.split ? C.x_natural : C.x;
    // Prolong (trilinear) and add. A fine centre sits at idx/2 - 1/4 in coarse index space: the
    // lower coarse neighbour is idx/2 - 1 (weight ¼) for even idx, idx/2 (weight ¾) for odd.
    // Coarse cells outside the grid count as 0.
    auto lower = [](int idx, int nc, int& lo, float wts[2]) {
        lo = (idx % 2 == 0) ? idx / 2 - 1 : idx / 2;
        const float wlo = (idx % 2 == 0) ? 0.25f : 0.75f;
        wts[0] = lo >= 0 ? wlo : 0.0f;
        wts[1] = lo + 1 < nc ? 1.0f - wlo : 0.0f;
    };
    for_level_rows(L, [&](int j, int k, size_t row, bool) {
        int J0, K0;
        float wj[2], wk[2];
        lower(j, C.n.y, J0, wj);
        lower(k, C.n.z, K0, wk);
        const float* crow[4];
        float wcr[4];
        for (int dk = 0; dk < 2; ++dk)
            for (int dj = 0; dj < 2; ++dj) {
                const int Jc = std::clamp(J0 + dj, 0, C.n.y - 1), Kc = std::clamp(K0 + dk, 0, C.n.z - 1);
                crow[2 * dk + dj] = cx.data() + flat_index(C.n, 0, Jc, Kc);
                wcr[2 * dk + dj] = wj[dj] * wk[dk];
            }
        const size_t base = size_t(nf.x) * row;
        auto cell = [&](int i) {
            const size_t c = base + size_t(i);
            if (!L.unknown[c]) return;
            int I0;
            float wi[2];
            lower(i, C.n.x, I0, wi);
            const int Ia = std::max(I0, 0), Ib = std::min(I0 + 1, C.n.x - 1);
            float s = 0;
            for (int q = 0; q < 4; ++q) s += wcr[q] * (wi[0] * crow[q][Ia] + wi[1] * crow[q][Ib]);
            L.x[L.split ? split_slot(L, i, j, k, row) : c] += s;
        };
        int i = L.row_begin[row];
        const int i1 = L.row_end[row];
#if FLIPSIM_HAVE_HWY
        // Split levels: whole pairs (2m, 2m + 1) whose coarse cells m - 1 .. m + 1 lie in the
        // coarse rows, vectorized.
        const size_t m0 = size_t(std::max(1, (i + 1) / 2)), m1 = size_t(std::max(0, std::min(i1 / 2, C.n.x - 1)));
        if (L.split && simd_enabled() && m1 > m0) {
            for (; i < int(2 * m0); ++i) cell(i);
            const size_t rb = split_row(L, row), ce = size_t((j + k) & 1) * L.half + rb, co = size_t(1 - ((j + k) & 1)) * L.half + rb;
            const size_t m = size_t(simd::prolong_row_split(L.x.data() + ce, L.x.data() + co, L.links6.data() + ce,
                                                            L.links6.data() + co, crow, wcr, m0, m1));
            i = int(2 * m);
        }
#endif
        for (; i < i1; ++i) cell(i);
    });
    boundary_sweeps(L, 1, params_.boundary_sweeps);
    post();
}

double MultigridPreconditioner::apply(const PoissonSystem& A, std::span<const double> r, std::span<double> z) {
    MultigridLevel& L0 = levels_[0];
    // b is 0 off the unknowns since build(), and only the unknowns are written here.
    const uint32_t* at = L0.split ? L0.unknown_slot.data() : cropped_ ? box_cell_.data() : A.cell_of_unknown.data();
    parallel_for_each(A.size(), [&](size_t u) { L0.b[at[u]] = float(r[u]); }, 8192);
    vcycle(0);
    // Gather z and sum z·r in the same pass, in dot()'s chunks and order (bitwise the same).
    return parallel_reduce_chunks(
        A.size(), 8192, 0.0,
        [&](size_t b0, size_t e0) {
            double acc = 0.0;
            for (size_t u = b0; u < e0; ++u) {
                z[u] = L0.x[at[u]];
                acc += z[u] * r[u];
            }
            return acc;
        },
        [](double a, double b2) { return a + b2; });
}

SolveResult solve_mgpcg(const PoissonSystem& A, std::span<const double> b, std::span<double> x,
                        double tol, int max_it, PcgScratch& sc, MultigridPreconditioner& mg,
                        bool use_guess) {
    if (A.size() == 0) return solve_pcg(A, b, x, tol, max_it, sc, nullptr);
    mg.build(A);
    return solve_pcg(A, b, x, tol, max_it, sc, [&](std::span<const double> r, std::span<double> z) {
        return mg.apply(A, r, z);
    }, use_guess);
}

}  // namespace flipsim
