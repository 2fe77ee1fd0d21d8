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
#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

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
    /// sum() at the centre of cell (i, j, k): the same particles, from rows of cells precomputed
    /// once for a cell centre (a cell centre's mirror images are the centres of cells outside).
    KernelSum sum_cell(const Particles& p, const ParticleBins& bins, int i, int j, int k) const;
    /// phi at x from its kernel sum, at most kFar·dx; `support` gets t = min(1, Σk / Σk_bulk-surface).
    double phi(const KernelSum& s, const Vec3d& x, double* support = nullptr) const;
    /// r̄ at support t (phi()'s radius): the bulk radius at t = 1, the sparse one at t = 0.
    double radius(double t) const { return r_sparse_ + (r_bulk_ - r_sparse_) * t * t; }
    /// Σk seen from a point on a flat bulk surface, where phi()'s support t reaches 1.
    double bulk_surface_sum() const { return k_surface_; }

    /// Calls f(px, py, pz) for every particle that can lie within `reach` cells of x and, where x
    /// is within reach of a wall, for every mirror image across it: x's particles, then each
    /// image's (mirrors()' order); rows of cells in order, then the particles of a row in order,
    /// so sums over them have a fixed order. Candidates may lie a little beyond reach: f tests
    /// the distance.
    template <class F>
    void visit(const Particles& p, const ParticleBins& bins, const Vec3d& x, double reach, F&& f) const;
    /// Away from the walls (no mirror image within reach): calls g(begin, end) for the particle
    /// range of each row of cells that can come within `reach` cells of x, in the order visit
    /// takes them, and returns true. Within reach of a wall: does nothing and returns false.
    template <class G>
    bool spans(const ParticleBins& bins, const Vec3d& x, double reach, G&& g) const;
    /// spans without the walls: the rows of cells within the domain that can come within
    /// `reach` cells of x, wherever x is (also outside the domain: a mirror image's centre).
    template <class G>
    void rows(const ParticleBins& bins, const Vec3d& x, double reach, G&& g) const;
    /// Calls m(x_m, flip) for x and each of its mirror images across the walls within `reach`
    /// cells of it: x_m the image, flip[a] whether it is mirrored along a. A particle's image
    /// lies within reach of x exactly when the particle lies within reach of x_m, and the
    /// image's offset from x is the particle's offset from x_m with the flipped axes negated.
    template <class M>
    void mirrors(const Vec3d& x, double reach, M&& m) const;
    /// mirrors() along one axis: at[0] = x, then x's images across the low and the high wall
    /// where each is within `reach` cells of x (2·wall - x), in mirrors()' order; returns
    /// how many (1 to 3). Image n > 0 is mirrored.
    int axis_images(int a, double x, double reach, double at[3]) const;

  private:
    /// sum() without the vectorized kernel: visit() in double.
    KernelSum scalar_sum(const Particles& p, const ParticleBins& bins, const Vec3d& x) const;
    /// One row of cells near a cell centre: the row (j + db, k + dc), cells i + dlo .. i + dhi.
    struct Row {
        int db, dc, dlo, dhi;
    };
    /// Σk and Σk·x from x's vectorized sums: x's and its mirror images' row spans (each from
    /// spans_of(x_m, g)). Returns false, leaving s alone, where the rows do not fit.
    template <class S>
    bool vector_sum(const Particles& p, const Vec3d& x, S&& spans_of, KernelSum& s) const;

    GridSpec g_;
    double R_, R2_, inv_R2_, kr_, r_bulk_, r_sparse_, k_surface_;
    std::vector<Row> centre_rows_;  ///< rows() for a cell centre, as offsets from its cell
};

/// The cells ilo..ihi of the row (b, c) that can come within kr cells of xc (x in cell units
/// from the origin), unclamped; false if none. The row is at least ey, ez cells away along y
/// and z, which leaves sqrt(kr² - ey² - ez²) along x. rows() and ParticlePhi's table of a cell
/// centre's rows share it.
inline bool row_extent(const Vec3d& xc, int b, int c, double kr, int& ilo, int& ihi) {
    const double ey = std::max({0.0, b - xc.y, xc.y - (b + 1)});
    const double ez = std::max({0.0, c - xc.z, xc.z - (c + 1)});
    const double left = kr * kr - ey * ey - ez * ez;
    if (left <= 0.0) return false;
    const double w = std::sqrt(left);
    ilo = int(std::floor(xc.x - w));
    ihi = int(std::ceil(xc.x + w)) - 1;
    return true;
}

/// int(std::floor(v)) and int(std::ceil(v)) for |v| < 2^31, without the library's call (the
/// baseline x86-64 build has no rounding instruction): the same integers.
inline int floor_int(double v) {
    const int i = int(v);
    return i - (double(i) > v);
}
inline int ceil_int(double v) {
    const int i = int(v);
    return i + (double(i) < v);
}

/// ParticlePhi::rows() for points that share their y and z (the centres of a row of cells, or
/// their mirror images across a y or z wall): which rows of cells come within reach, and the
/// room sqrt(kr² - ey² - ez²) each leaves along x, computed once for all of them in rows()'
/// order and arithmetic; only the x extent is left per point. rows(bins, x, g) calls g with
/// exactly the spans ParticlePhi::rows(bins, {x, y, z}, kr, g) does.
class RowsAlongX {
  public:
    void set(const GridSpec& gs, double y, double z, double kr) {
        gs_ = gs;
        kr_ = kr;
        rows_.clear();
        const Index3 n = gs.n;
        const double inv = 1.0 / gs.dx;
        const double yc = (y - gs.origin.y) * inv, zc = (z - gs.origin.z) * inv;
        const int lo1 = std::max(int(std::floor(yc - kr)), 0), hi1 = std::min(int(std::ceil(yc + kr)) - 1, n.y - 1);
        const int lo2 = std::max(int(std::floor(zc - kr)), 0), hi2 = std::min(int(std::ceil(zc + kr)) - 1, n.z - 1);
        for (int c = lo2; c <= hi2; ++c)
            for (int b = lo1; b <= hi1; ++b) {
                // row_extent's y and z part.
                const double ey = std::max({0.0, b - yc, yc - (b + 1)});
                const double ez = std::max({0.0, c - zc, zc - (c + 1)});
                const double left = kr * kr - ey * ey - ez * ez;
                if (left <= 0.0) continue;
                rows_.push_back({b, c, std::sqrt(left)});
            }
    }
    template <class G>
    void rows(const ParticleBins& bins, double x, G&& g) const {
        const GridSpec& gs = gs_;
        const double xc = (x - gs.origin.x) * (1.0 / gs.dx);
        const int lo0 = std::max(floor_int(xc - kr_), 0), hi0 = std::min(ceil_int(xc + kr_) - 1, gs.n.x - 1);
        for (const Row& r : rows_) {
            const int ilo = std::max(lo0, floor_int(xc - r.w)), ihi = std::min(hi0, ceil_int(xc + r.w) - 1);
            if (ilo > ihi) continue;
            g(bins.begin(gs.cell_index(ilo, r.b, r.c)), bins.end(gs.cell_index(ihi, r.b, r.c)));
        }
    }

  private:
    struct Row {
        int b, c;
        double w;
    };
    GridSpec gs_;
    double kr_ = 0;
    std::vector<Row> rows_;
};

template <class G>
bool ParticlePhi::spans(const ParticleBins& bins, const Vec3d& x, double kr, G&& g) const {
    const GridSpec& gs = g_;
    const Index3 n = gs.n;
    for (int a = 0; a < 3; ++a)
        if (n[a] > 1 && (x[a] - gs.origin[a] < kr * gs.dx || gs.origin[a] + n[a] * gs.dx - x[a] < kr * gs.dx))
            return false;
    rows(bins, x, kr, std::forward<G>(g));
    return true;
}

inline int ParticlePhi::axis_images(int a, double x, double kr, double at[3]) const {
    const GridSpec& g = g_;
    int count = 0;
    at[count++] = x;
    if (g.n[a] == 1) return count;
    const double wlo = g.origin[a], whi = g.origin[a] + g.n[a] * g.dx;
    if (x - wlo < kr * g.dx) at[count++] = 2 * wlo - x;
    if (whi - x < kr * g.dx) at[count++] = 2 * whi - x;
    return count;
}

template <class M>
void ParticlePhi::mirrors(const Vec3d& x, double kr, M&& m) const {
    double at[3][3];  // per axis: x itself, then its images across the walls within reach
    int nm[3];
    for (int a = 0; a < 3; ++a) nm[a] = axis_images(a, x[a], kr, at[a]);
    for (int mx = 0; mx < nm[0]; ++mx)
        for (int my = 0; my < nm[1]; ++my)
            for (int mz = 0; mz < nm[2]; ++mz) {
                const int sel[3] = {mx, my, mz};
                const Vec3d xm{at[0][mx], at[1][my], at[2][mz]};
                bool flip[3];
                for (int a = 0; a < 3; ++a) flip[a] = sel[a] != 0;
                m(xm, static_cast<const bool*>(flip));
            }
}

template <class G>
void ParticlePhi::rows(const ParticleBins& bins, const Vec3d& x, double kr, G&& g) const {
    const GridSpec& gs = g_;
    const Index3 n = gs.n;
    // x in cell units; cell c's slab [c, c + 1) comes within kr of xc for floor(xc - kr) <= c < xc + kr.
    const Vec3d xc = (x - gs.origin) * (1.0 / gs.dx);
    int lo[3], hi[3];
    for (int a = 0; a < 3; ++a) {
        lo[a] = std::max(int(std::floor(xc[a] - kr)), 0);
        hi[a] = std::min(int(std::ceil(xc[a] + kr)) - 1, n[a] - 1);
    }
    for (int c = lo[2]; c <= hi[2]; ++c)
        for (int b = lo[1]; b <= hi[1]; ++b) {
            // Skip the cells no particle of which can lie within reach.
            int ilo, ihi;
            if (!row_extent(xc, b, c, kr, ilo, ihi)) continue;
            ilo = std::max(lo[0], ilo);
            ihi = std::min(hi[0], ihi);
            if (ilo > ihi) continue;
            g(bins.begin(gs.cell_index(ilo, b, c)), bins.end(gs.cell_index(ihi, b, c)));
        }
}

template <class F>
void ParticlePhi::visit(const Particles& p, const ParticleBins& bins, const Vec3d& x, double kr, F&& f) const {
    // A particle's image across a wall lies within reach of x exactly when the particle lies
    // within reach of x's image x_m; along a mirrored axis the image is at 2·wall - p = x + x_m - p.
    mirrors(x, kr, [&](const Vec3d& xm, const bool* flip) {
        const Vec3d sum = x + xm;
        rows(bins, xm, kr, [&](uint32_t qb, uint32_t qe) {
            for (uint32_t q = qb; q < qe; ++q)
                f(flip[0] ? sum.x - p.x[q] : double(p.x[q]), flip[1] ? sum.y - p.y[q] : double(p.y[q]),
                  flip[2] ? sum.z - p.z[q] : double(p.z[q]));
        });
    });
}

/// A cell's liquid fraction from φ at its centre alone: clamp(½ − φ/dx, 0, 1), exact on average
/// for a plane. The geometric half of build_liquid_phi's fraction, and the tracked surface's
/// whole volume estimate (surface.h tracked_volume), so the two read a plane alike.
inline double geometric_fraction(double phi, double inv_dx) { return std::clamp(0.5 - phi * inv_dx, 0.0, 1.0); }

/// Also fills `fraction` (if given) with each cell's liquid volume fraction: 1 / 0 away from the
/// band; in the band a blend, by the kernel support t = min(1, Σk / Σk_bulk-surface), of the
/// geometric estimate (geometric_fraction: exact for a plane, used where the liquid is bulk)
/// and the mass estimate min(1, ρ) with ρ the trilinear particle density (exact for droplets and
/// thin sheets, where one sample of φ per cell cannot resolve the shape).
/// `particles_per_cell` is the seeding density (it sets the sparse radius and the bulk kernel sum).
/// `face_band`: evaluate phi only where a face neighbour differs in being FLUID (what the
/// ghost-fluid pressure reads); the rest of the band gets ∓kFar·dx too. Not with `fraction`.
void build_liquid_phi(const Particles& p, const ParticleBins& bins, const CellLabels& labels,
                      const GridSpec& g, const LevelSetParams& params, int particles_per_cell,
                      Array3<float>& phi, Array3<float>* fraction = nullptr, bool face_band = false);

/// How kernel_sums_at's particle count is padded: a multiple of the widest vector's floats.
inline constexpr size_t kKernelSumPad = 16;

/// The kernel sums at nv points near one centre, over one list of particle offsets from that
/// centre, in float: point v at offset (o[3v], o[3v+1], o[3v+2]) gets
/// out[4v..4v+3] = {Σw, Σw·ex, Σw·ey, Σw·ez}, w = max(0, 1 - |e - o_v|²·inv_R2)³, e the particle
/// offsets (ex, ey, ez) (note: Σw·e, not Σw·(e - o_v)). n is a multiple of kKernelSumPad; the
/// entries past the real ones lie far away (w = 0). The surface meshes' voxels of one cell
/// (src/surface). Vectorized when simd_enabled(); the summation order is fixed by the
/// instruction set, not by the thread count.
void kernel_sums_at(const float* ex, const float* ey, const float* ez, size_t n, const float* o, int nv,
                    float inv_R2, float* out);

/// The kernel's moments at the offsets' origin, over the same padded list: out[0..10] = {Σw,
/// Σw·ex, Σw·ey, Σw·ez, Σw·ex², Σw·ey², Σw·ez², Σw·ex·ey, Σw·ex·ez, Σw·ey·ez, the count of w > 0},
/// w = max(0, 1 − |e|²·inv_R2)³ (a sheet's covariance, src/surface/sheets.h). Vectorized as
/// kernel_sums_at.
void kernel_moments_at(const float* ex, const float* ey, const float* ez, size_t n, float inv_R2, float out[11]);

/// Liquid volume (m³): Σ fraction · dx³ (fraction from build_liquid_phi). With `open` (each
/// cell's open volume fraction beside obstacles, stages/solids.h) a cell holds at most its open
/// part: the particle level set knows nothing of solids, so a cell a solid half fills would count
/// whole, and a body that enters the liquid or a mesh that grows would count as liquid gained
/// (the volume correction then took as much away).
double liquid_volume(const Array3<float>& fraction, const GridSpec& g, const Array3<float>* open = nullptr);

/// Expected Σ of trilinear weights at a cell centre for liquid filling the domain uniformly:
/// a closed wall cuts 1/8 of the kernel off each wall-adjacent cell.
double wall_kernel_factor(const GridSpec& g, int i, int j, int k);


}  // namespace flipsim
