#include "surface/surface.h"
#include "surface/mesh_normals.h"
#include "surface/sheets.h"
#include "surface/vdb_files.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <filesystem>
#include <numeric>
#include <stdexcept>

#include <openvdb/openvdb.h>
#include <openvdb/tools/Interpolation.h>
#include <openvdb/tools/LevelSetFilter.h>
#include <openvdb/tools/SignedFloodFill.h>
#include <openvdb/tools/VolumeToMesh.h>

#include "flipsim/core/error.h"
#include "flipsim/core/parallel.h"
#include "flipsim/geometry/obstacle.h"
#include "flipsim/grid/array3.h"
#include "flipsim/particles/binning.h"
#include "flipsim/stages/level_set.h"
#include "flipsim/stages/narrow_band.h"
#include "io/output.h"

namespace flipsim::surface {

namespace {

namespace vdb = openvdb;
constexpr double kBandVoxels = 3.0;  // OpenVDB's usual narrow band: ±3 voxels

/// Signed distance to the domain box, positive outside.
double box_distance(const Vec3d& x, const Vec3d& lo, const Vec3d& hi) {
    double out2 = 0, in = -1e300;
    for (int a = 0; a < 3; ++a) {
        const double q = std::max(lo[a] - x[a], x[a] - hi[a]);
        if (q > 0) out2 += q * q;
        in = std::max(in, q);
    }
    return out2 > 0 ? std::sqrt(out2) : in;
}

/// Volume and area of φ < 0 with a smeared Heaviside of half-width 1.5 h, summed in the tree's
/// (serial, fixed) order so the result does not depend on the thread count.
void measure(const vdb::FloatGrid& grid, double h, double& volume, double& area) {
    const double eps = 1.5 * h, kPi = 3.14159265358979323846, h3 = h * h * h;
    volume = area = 0;
    for (auto it = grid.tree().cbeginValueAll(); it; ++it) {
        const double phi = *it;
        const double n = double(it.getVoxelCount());
        if (phi <= -eps) volume += n * h3;
        else if (phi < eps) {
            const double H = 0.5 * (1.0 + phi / eps + std::sin(kPi * phi / eps) / kPi);
            volume += n * h3 * (1.0 - H);
            area += n * h3 * (1.0 + std::cos(kPi * phi / eps)) / (2.0 * eps);
        }
    }
}

/// The particles' positions binned by cell (stages/level_set.h reads them so), without a copy
/// when they already are in cell order; a stable counting sort of the positions otherwise.
/// Non-finite positions are dropped.
class ParticlesByCell {
  public:
    ParticlesByCell(const Particles& in, const GridSpec& g) : in_(in) {
        const size_t np = in.size(), nc = g.cell_count();
        std::vector<uint32_t> cell(np);
        std::atomic<bool> ok{true};
        parallel_for_each(np, [&](size_t q) {
            const Vec3d x(in.x[q], in.y[q], in.z[q]);
            if (!std::isfinite(x.x + x.y + x.z)) { cell[q] = uint32_t(nc); ok = false; return; }
            const Index3 c = g.cell_of(x);
            cell[q] = uint32_t(g.cell_index(c.x, c.y, c.z));
        });
        bool in_order = ok;
        for (size_t q = 1; q < np && in_order; ++q) in_order = cell[q - 1] <= cell[q];
        bins_.cell_start.assign(nc + 2, 0);
        for (uint32_t c : cell) ++bins_.cell_start[c + 1];
        for (size_t c = 0; c <= nc; ++c) bins_.cell_start[c + 1] += bins_.cell_start[c];
        bins_.cell_start.resize(nc + 1);
        if (in_order) return;
        std::vector<uint32_t> at(bins_.cell_start.begin(), bins_.cell_start.end() - 1);
        const size_t kept = bins_.cell_start[nc];
        own_.x.resize(kept); own_.y.resize(kept); own_.z.resize(kept);
        for (size_t q = 0; q < np; ++q) {
            if (cell[q] >= nc) continue;
            const uint32_t d = at[cell[q]]++;
            own_.x[d] = in.x[q]; own_.y[d] = in.y[q]; own_.z[d] = in.z[q];
        }
        sorted_copy_ = true;
    }
    const Particles& particles() const { return sorted_copy_ ? own_ : in_; }
    const ParticleBins& bins() const { return bins_; }

  private:
    const Particles& in_;
    Particles own_;  ///< positions only
    ParticleBins bins_;
    bool sorted_copy_ = false;
};

/// The surface's voxel grid: the simulation's refined resolution_scale times.
GridSpec surface_grid(const Scene& scene) {
    const GridSpec g = scene.grid();
    const int s = scene.output.surface.resolution_scale;
    GridSpec f;
    f.n = Index3{g.n.x * s, g.n.y * s, g.n.z * s};
    f.dx = g.dx / s;
    f.origin = g.origin;
    return f;
}

/// Where the output takes the tracked surface (docs/method.md "The output surface"): 1 where it
/// is resolved, 0 where the particles must say (drops, sheets and threads a few cells across,
/// which a level set on the simulation's cells rounds off or loses), a ramp between. The
/// measure is dx·|∇²φ| of the tracked field: 0 on a plane, 2 dx/R on a ball of radius R, of
/// order 1 across the ridge of a sheet; each cell takes the worst of its 3³ neighbourhood, so a
/// thin feature's own cells and their neighbours go to the particles.
constexpr double kResolved = 0.15;    // R ≥ 13 cells: the tracked surface alone
constexpr double kUnresolved = 0.4;   // R ≤ 5 cells: the particles alone

Array3<float> resolved_weight(const Array3<float>& phi, const GridSpec& g) {
    const Index3 n = g.n;
    Array3<float> a(n, 1.0f), alpha(n);
    const float close = float(2.0 * g.dx);
    auto at = [&](int x, int y, int z) {
        return double(phi(std::clamp(x, 0, n.x - 1), std::clamp(y, 0, n.y - 1), std::clamp(z, 0, n.z - 1)));
    };
    parallel_rows(n.y, n.z, [&](int j, int k) {
        for (int i = 0; i < n.x; ++i) {
            const double c = phi(i, j, k);
            if (!(std::abs(c) < close)) continue;
            const double lap = at(i - 1, j, k) + at(i + 1, j, k) + at(i, j - 1, k) + at(i, j + 1, k) + at(i, j, k - 1) +
                               at(i, j, k + 1) - 6.0 * c;
            a(i, j, k) = float(std::clamp((kUnresolved - std::abs(lap) / g.dx) / (kUnresolved - kResolved), 0.0, 1.0));
        }
    });
    const float far = float((kFar - 0.5) * g.dx);
    parallel_rows(n.y, n.z, [&](int j, int k) {
        // The smallest a of the (clamped) 3³ box: over its nine rows first, then along x.
        thread_local std::vector<float> rows;
        rows.assign(size_t(n.x), 1.0f);
        for (int c = std::max(k - 1, 0); c <= std::min(k + 1, n.z - 1); ++c)
            for (int b = std::max(j - 1, 0); b <= std::min(j + 1, n.y - 1); ++b) {
                const float* row = &a(0, b, c);
                for (int i = 0; i < n.x; ++i) rows[size_t(i)] = std::min(rows[size_t(i)], row[i]);
            }
        for (int i = 0; i < n.x; ++i) {
            // Beyond the band nothing within a cell is near the surface (the field grows about
            // a cell a cell), and the blend reads α only a cell around the surface.
            if (!(std::abs(phi(i, j, k)) < far)) { alpha(i, j, k) = 1.0f; continue; }
            float m = 1.0f;
            for (int q = std::max(i - 1, 0); q <= std::min(i + 1, n.x - 1); ++q) m = std::min(m, rows[size_t(q)]);
            alpha(i, j, k) = m;
        }
    });
    return alpha;
}

/// Catmull-Rom weights of the four samples around t ∈ [0, 1): exact for quadratics, so a plane
/// stays a plane and a ball's distance is interpolated without trilinear's bias toward outside.
void catmull_rom_weights(double t, double w[4]) {
    w[0] = 0.5 * t * (t * (2.0 - t) - 1.0);
    w[1] = 0.5 * (t * t * (3.0 * t - 5.0) + 2.0);
    w[2] = 0.5 * t * (t * (4.0 - 3.0 * t) + 1.0);
    w[3] = 0.5 * t * t * (t - 1.0);
}

}  // namespace

struct LiquidSurface::Impl {
    vdb::FloatGrid::Ptr grid;
    GridSpec fine;
    double band = 0;
    Vec3d lo, hi;
    SolidStep solids;

    /// φ = max(φ, d_box, -φ_solid): the domain's walls and the obstacles bound the liquid.
    float clip(const Vec3d& x, float v) const {
        double c = std::max(double(v), box_distance(x, lo, hi));
        if (!solids.empty()) c = std::max(c, -solids.phi(x));
        return float(std::clamp(c, -band, band));
    }
    Vec3d center(const vdb::Coord& c) const { return fine.cell_center(c.x(), c.y(), c.z()); }
};

const std::array<float, 3>* CellVelocity::find(int ci, int cj, int ck) const {
    const size_t r = size_t(cj) + size_t(grid.n.y) * size_t(ck);
    const auto first = i.begin() + std::ptrdiff_t(row_start[r]), last = i.begin() + std::ptrdiff_t(row_start[r + 1]);
    const auto at = std::lower_bound(first, last, uint32_t(ci));
    return at != last && *at == uint32_t(ci) ? &v[size_t(at - i.begin())] : nullptr;
}

float TrackedSurface::band_edge() const { return float((kFar - 1e-3) * grid.dx); }

LiquidSurface::LiquidSurface(const Particles& particles, const Scene& scene, int frame, const TrackedSurface* tracked)
    : impl_(new Impl) {
    init_vdb();
    Impl& m = *impl_;
    const GridSpec g = scene.grid();
    const SurfaceSettings& ss = scene.output.surface;
    const int s = ss.resolution_scale;
    m.fine = surface_grid(scene);
    const GridSpec& f = m.fine;
    const double h = f.dx;
    m.band = kBandVoxels * h;
    m.lo = g.origin;
    m.hi = g.max_corner();
    m.solids = SolidStep(scene.obstacles, frame / scene.output.fps, 0.0);
    const float band = float(m.band);

    // 1. The particle level set's formula at the surface voxels, near a change of occupancy.
    // The particles come in cell order (the simulation's frame statistics bin them last, and
    // the cache keeps that order): then the bins are counted without moving anything.
    const ParticlesByCell sorted(particles, g);
    const Particles& p = sorted.particles();
    const ParticleBins& bins = sorted.bins();
    const Index3 n = g.n;
    // Narrow band (stages/narrow_band.h): the deep liquid has no particles, and the tracked
    // surface says where it is (φ ≤ -2 dx: liquid by the grid, exactly as the solver counts it).
    const bool grid_liquid = scene.solver.narrow_band && tracked && tracked->phi.size() == n;
    const float grid_depth = float(-kGridLiquidDepth * g.dx);
    auto occupied = [&](size_t c) { return bins.count(c) > 0 || (grid_liquid && tracked->phi[c] <= grid_depth); };
    Array3<uint8_t> near(n);
    // Cells on either side of a change of occupancy: about ±1 cell around the surface, which
    // covers what the mesher reads (|φ| up to 2 voxels at scale 2); beyond it φ is ±band by
    // occupancy. At scale 1 the band is 3 cells wide, and one more layer is evaluated.
    // A cell is near when its (clamped) box of ±dilate cells holds both occupied and empty
    // cells: the box's OR and AND differ. Both are taken over the box's rows first (one pass
    // over its (2·dilate + 1)² rows of bytes), then along x.
    const int dilate = s == 1 ? 2 : 1;
    Array3<uint8_t> occupancy(n);
    parallel_rows(n.y, n.z, [&](int j, int k) {
        for (int i = 0; i < n.x; ++i) occupancy(i, j, k) = occupied(g.cell_index(i, j, k));
    });
    parallel_rows(n.y, n.z, [&](int j, int k) {
        thread_local std::vector<uint8_t> any, all;
        any.assign(size_t(n.x), 0);
        all.assign(size_t(n.x), 1);
        for (int c = std::max(k - dilate, 0); c <= std::min(k + dilate, n.z - 1); ++c)
            for (int b = std::max(j - dilate, 0); b <= std::min(j + dilate, n.y - 1); ++b) {
                const uint8_t* row = &occupancy(0, b, c);
                for (int i = 0; i < n.x; ++i) {
                    any[size_t(i)] |= row[i];
                    all[size_t(i)] &= row[i];
                }
            }
        for (int i = 0; i < n.x; ++i) {
            uint8_t o = 0, a = 1;
            for (int q = std::max(i - dilate, 0); q <= std::min(i + dilate, n.x - 1); ++q) {
                o |= any[size_t(q)];
                a &= all[size_t(q)];
            }
            near(i, j, k) = o != a;
        }
    });
    occupancy = Array3<uint8_t>();
    LevelSetParams prm;
    prm.kernel_radius = ss.kernel_radius;
    prm.particle_radius = ss.particle_radius;
    const ParticlePhi kernel(g, prm, scene.solver.particles_per_cell);
    const double R = ss.kernel_radius;                   // in cells
    const double e = 0.5 - 0.5 / s;                      // voxel centres lie within ±e of the cell's
    const float inv_R2 = float(1.0 / (R * R * g.dx * g.dx));
    const double reach_cells = R + std::sqrt(3.0) * e;
    // The kernel sum at which phi()'s support t reaches 1: sheet_phi changes nothing above it.
    const float k_bulk = float(kernel.bulk_surface_sum());
    const float reach2f = float(std::pow(reach_cells * g.dx, 2));
    // Where the liquid is resolved the voxels blend in the tracked surface (1b below): φ =
    // α φ_tracked + (1 − α) φ_particles (resolved_weight), in the cells the particles' band
    // covers and those the tracked surface crosses.
    const bool blend = tracked && tracked->grid.n == n && tracked->phi.size() == n;
    const Array3<float> no_tracked;
    const Array3<float>& tphi = blend ? tracked->phi : no_tracked;  // read in place, not copied
    Array3<float> alpha;
    if (blend) alpha = resolved_weight(tphi, g);
    // The cells the tracked surface crosses or nearly does (within 1.25 dx of a centre, so
    // its voxels' values near the zero are blended) and those the particles' band covers.
    const float close = float(1.25 * g.dx);
    // A voxel's place in its cell fixes its interpolation weights: sub-voxel q of s lies
    // at δ = (q + ½)/s − ½ cells from the cell's centre, so between samples i + ⌊δ⌋ and the
    // next, at t = δ − ⌊δ⌋. Computed once per sub-index.
    std::vector<int> base(static_cast<size_t>(s));
    std::vector<std::array<double, 4>> wc(static_cast<size_t>(s));
    std::vector<double> wl(static_cast<size_t>(s));
    for (int q = 0; q < s; ++q) {
        const double d = (q + 0.5) / s - 0.5;
        base[size_t(q)] = int(std::floor(d));
        const double t = d - base[size_t(q)];
        catmull_rom_weights(t, wc[size_t(q)].data());
        wl[size_t(q)] = t;
    }

    // The voxels of a slab of cells along z, held only while its leaves are built: each voxel
    // depends on its own cell's particles and on coarse grids alone, so the run never holds the
    // whole fine grid (4 B a surface voxel, 512 MiB at 256³ and scale 2).
    struct VoxelSlab {
        int z0 = 0, nx = 0, ny = 0;
        std::vector<float> v;
        float& at(int a, int b, int c) { return v[(size_t(c - z0) * size_t(ny) + size_t(b)) * size_t(nx) + size_t(a)]; }
    };
    // 1. The particles' φ at a row of cells' voxels.
    auto particle_row = [&](int j, int k, VoxelSlab& dense) {
        thread_local std::vector<float> gx, gy, gz, offsets, sums;
        // The row's y and z images (its cells share them) and each pair's rows of cells,
        // computed once for the row: ParticlePhi::mirrors() and rows() per cell, less the
        // y and z part that is the same for every cell of the row.
        thread_local RowsAlongX yz_rows[9];
        const Vec3d r0 = g.cell_center(0, j, k);
        double ys[3], zs[3];  // ParticlePhi::mirrors()' images along y and z: image 0 is the row's own
        const int ny = kernel.axis_images(1, double(float(r0.y)), reach_cells, ys),
                  nz = kernel.axis_images(2, double(float(r0.z)), reach_cells, zs);
        bool row_set = false;
        for (int i = 0; i < n.x; ++i) {
            const bool occ = occupied(g.cell_index(i, j, k));
            if (!near(i, j, k)) {
                for (int c = k * s; c < (k + 1) * s; ++c)
                    for (int b = j * s; b < (j + 1) * s; ++b)
                        for (int a = i * s; a < (i + 1) * s; ++a) dense.at(a, b, c) = occ ? -band : band;
                continue;
            }
            if (!row_set) {
                for (int my = 0; my < ny; ++my)
                    for (int mz = 0; mz < nz; ++mz) yz_rows[my * nz + mz].set(g, ys[my], zs[mz], reach_cells);
                row_set = true;
            }
            // The particles that can reach any of the cell's voxels, relative to its centre, in
            // float, gathered once for the cell's s³ voxels (with their mirror images across a
            // wall nearby, as the solver's sum has them).
            const Vec3d c0 = g.cell_center(i, j, k);
            const float fx = float(c0.x), fy = float(c0.y), fz = float(c0.z);
            const Vec3d cc(fx, fy, fz);
            size_t np = 0;
            // Straight from the rows of cells, in float; near a wall once more from x's mirror
            // image, whose offsets are the particles' images' offsets with the mirrored axes
            // negated (ParticlePhi::mirrors).
            double xs[3];
            const int nx = kernel.axis_images(0, cc.x, reach_cells, xs);
            for (int mx = 0; mx < nx; ++mx)
                for (int my = 0; my < ny; ++my)
                    for (int mz = 0; mz < nz; ++mz) {
                        const float ix = float(xs[mx]), iy = float(ys[my]), iz = float(zs[mz]);
                        const float fsx = mx ? -1.0f : 1.0f, fsy = my ? -1.0f : 1.0f, fsz = mz ? -1.0f : 1.0f;
                        yz_rows[my * nz + mz].rows(bins, xs[mx], [&](uint32_t qb, uint32_t qe) {
                            if (gx.size() < np + (qe - qb)) { gx.resize(2 * (np + (qe - qb))); gy.resize(gx.size()); gz.resize(gx.size()); }
                            for (uint32_t q = qb; q < qe; ++q) {
                                const float ex = p.x[q] - ix, ey = p.y[q] - iy, ez = p.z[q] - iz;
                                gx[np] = fsx * ex; gy[np] = fsy * ey; gz[np] = fsz * ez;
                                np += ex * ex + ey * ey + ez * ez < reach2f;  // kept when within reach
                            }
                        });
                    }
            // Padded with far-away entries (w = 0) to the kernel's multiple.
            const size_t padded = (np + kKernelSumPad - 1) / kKernelSumPad * kKernelSumPad;
            if (gx.size() < padded) { gx.resize(padded); gy.resize(padded); gz.resize(padded); }
            std::fill(gx.begin() + ptrdiff_t(np), gx.begin() + ptrdiff_t(padded), 1e12f);
            std::fill(gy.begin() + ptrdiff_t(np), gy.begin() + ptrdiff_t(padded), 1e12f);
            std::fill(gz.begin() + ptrdiff_t(np), gz.begin() + ptrdiff_t(padded), 1e12f);
            // The cell's s³ voxels, all summed over the one list.
            offsets.clear();
            for (int c = k * s; c < (k + 1) * s; ++c)
                for (int b = j * s; b < (j + 1) * s; ++b)
                    for (int a = i * s; a < (i + 1) * s; ++a) {
                        const Vec3d x = f.cell_center(a, b, c);
                        offsets.push_back(float(x.x - cc.x));
                        offsets.push_back(float(x.y - cc.y));
                        offsets.push_back(float(x.z - cc.z));
                    }
            sums.resize(offsets.size() / 3 * 4);
            kernel_sums_at(gx.data(), gy.data(), gz.data(), padded, offsets.data(), int(offsets.size() / 3), inv_R2,
                           sums.data());
            // A sheet's frame (surface/sheets.h) where any voxel sees less than a bulk surface's
            // kernel sum: one covariance per cell, at its centre, shared by its voxels.
            SheetFrame sheet;
            if (ss.thin_sheets) {
                bool sparse = false;
                for (size_t q = 0; q < offsets.size() / 3 && !sparse; ++q) sparse = sums[4 * q] < k_bulk;
                if (sparse) sheet = sheet_frame(gx.data(), gy.data(), gz.data(), padded, inv_R2);
            }
            int v = 0;
            for (int c = k * s; c < (k + 1) * s; ++c)
                for (int b = j * s; b < (j + 1) * s; ++b)
                    for (int a = i * s; a < (i + 1) * s; ++a, ++v) {
                        const Vec3d x = f.cell_center(a, b, c);
                        KernelSum ks;
                        ks.w = sums[size_t(4 * v)];
                        const double sx = sums[size_t(4 * v + 1)], sy = sums[size_t(4 * v + 2)], sz = sums[size_t(4 * v + 3)];
                        // Σk·x = Σk·(centre + d)
                        ks.x = cc.x * ks.w + sx; ks.y = cc.y * ks.w + sy; ks.z = cc.z * ks.w + sz;
                        dense.at(a, b, c) = float(std::clamp(sheet_phi(kernel, ks, x, sheet, kFar * g.dx), -m.band, m.band));
                    }
        }
    };
    // 1b. The blend with the tracked surface at a row of cells' voxels.
    constexpr int kMaxScale = 8;  // output.surface.resolution_scale's largest
    if (s > kMaxScale) throw std::logic_error("resolution_scale above " + std::to_string(kMaxScale));
    auto blend_row = [&](int j, int k, VoxelSlab& dense) {
        for (int i = 0; i < n.x; ++i) {
            if (!near(i, j, k) && !(std::abs(tphi(i, j, k)) < close)) continue;
            // Nothing to blend where the cell and its neighbours are all unresolved.
            float amax = 0.0f;
            for (int c = std::max(k - 1, 0); c <= std::min(k + 1, n.z - 1); ++c)
                for (int b = std::max(j - 1, 0); b <= std::min(j + 1, n.y - 1); ++b)
                    for (int a = std::max(i - 1, 0); a <= std::min(i + 1, n.x - 1); ++a) amax = std::max(amax, alpha(a, b, c));
            if (amax <= 0.0f) continue;
            // The 5³ samples around the cell (clamped at the sides), which every voxel's
            // 4³ stencil lies in.
            double blk[5][5][5], al[3][3][3];
            if (i >= 2 && j >= 2 && k >= 2 && i + 2 < n.x && j + 2 < n.y && k + 2 < n.z) {
                for (int c = 0; c < 5; ++c)
                    for (int b = 0; b < 5; ++b) {
                        const float* row = &tphi(i - 2, j - 2 + b, k - 2 + c);
                        for (int a = 0; a < 5; ++a) blk[c][b][a] = row[a];
                    }
            } else {
                for (int c = 0; c < 5; ++c)
                    for (int b = 0; b < 5; ++b)
                        for (int a = 0; a < 5; ++a)
                            blk[c][b][a] = tphi(std::clamp(i - 2 + a, 0, n.x - 1), std::clamp(j - 2 + b, 0, n.y - 1),
                                                std::clamp(k - 2 + c, 0, n.z - 1));
            }
            for (int c = 0; c < 3; ++c)
                for (int b = 0; b < 3; ++b)
                    for (int a = 0; a < 3; ++a)
                        al[c][b][a] = alpha(std::clamp(i - 1 + a, 0, n.x - 1), std::clamp(j - 1 + b, 0, n.y - 1),
                                            std::clamp(k - 1 + c, 0, n.z - 1));
            // The tricubic sum, one axis at a time and shared by the voxels that share a
            // sub-index: each row's x sum per qx, then each column's y sum per (qx, qy), then
            // z per voxel, in the order of the nested sum (the same bits), a third of its work.
            double xs[kMaxScale][5][5], ys[kMaxScale][kMaxScale][5];
            for (int qx = 0; qx < s; ++qx) {
                const int ox = base[size_t(qx)] + 1;
                const auto& wx = wc[size_t(qx)];
                for (int c = 0; c < 5; ++c)
                    for (int b = 0; b < 5; ++b) {
                        const double* row = &blk[c][b][ox];
                        xs[qx][c][b] = wx[0] * row[0] + wx[1] * row[1] + wx[2] * row[2] + wx[3] * row[3];
                    }
                for (int qy = 0; qy < s; ++qy) {
                    const int oy = base[size_t(qy)] + 1;
                    const auto& wy = wc[size_t(qy)];
                    for (int c = 0; c < 5; ++c) {
                        double sy = 0;
                        for (int b = 0; b < 4; ++b) sy += wy[size_t(b)] * xs[qx][c][oy + b];
                        ys[qx][qy][c] = sy;
                    }
                }
            }
            for (int qz = 0; qz < s; ++qz)
                for (int qy = 0; qy < s; ++qy)
                    for (int qx = 0; qx < s; ++qx) {
                        const int oz = base[size_t(qz)] + 1, oy = base[size_t(qy)] + 1, ox = base[size_t(qx)] + 1;  // 0 or 1
                        const double tz = wl[size_t(qz)], ty = wl[size_t(qy)], tx = wl[size_t(qx)];
                        double w = 0;
                        for (int c = 0; c < 2; ++c)
                            for (int b = 0; b < 2; ++b)
                                for (int a = 0; a < 2; ++a)
                                    w += (c ? tz : 1 - tz) * (b ? ty : 1 - ty) * (a ? tx : 1 - tx) * al[oz + c][oy + b][ox + a];
                        if (w <= 0.0) continue;
                        const auto& wz = wc[size_t(qz)];
                        double sum = 0;
                        for (int c = 0; c < 4; ++c) sum += wz[size_t(c)] * ys[qx][qy][oz + c];
                        float& d = dense.at(i * s + qx, j * s + qy, k * s + qz);
                        d = float(std::clamp(w * sum + (1.0 - w) * double(d), -m.band, m.band));
                    }
        }
    };

    // 2. Clip and store the narrow band, leaf node by leaf node (8³ voxels, filled in place
    // rather than voxel by voxel through an accessor), one tree per slab of leaves along z,
    // merged in slab order: the same tree at any thread count.
    using Tree = vdb::FloatTree;
    using Leaf = Tree::LeafNodeType;
    static_assert(Leaf::DIM == 8);
    const int K0 = -1, K1 = f.n.z;  // one voxel outside the domain on each side
    const int slab0 = int(std::floor(K0 / 8.0)), slab1 = int(std::floor(K1 / 8.0));
    const int by0 = int(std::floor(-1 / 8.0)), by1 = int(std::floor(f.n.y / 8.0));
    const int bx0 = int(std::floor(-1 / 8.0)), bx1 = int(std::floor(f.n.x / 8.0));
    const bool no_solids = m.solids.empty();
    // Slabs of C cells, C·s voxels: whole leaves along z (C = 8 / gcd(8, s)).
    const int C = 8 / std::gcd(8, s);
    const int groups = (n.z + C - 1) / C;
    std::vector<std::unique_ptr<Tree>> slabs(size_t(slab1 - slab0 + 1));
    parallel_for_each(size_t(groups), [&](size_t gi) {
        const int k0 = int(gi) * C, k1 = std::min(n.z, k0 + C);
        VoxelSlab dense;
        dense.z0 = k0 * s;
        dense.nx = f.n.x;
        dense.ny = f.n.y;
        dense.v.resize(size_t(f.n.x) * size_t(f.n.y) * size_t((k1 - k0) * s));
        for (int k = k0; k < k1; ++k)
            for (int j = 0; j < n.y; ++j) particle_row(j, k, dense);
        if (blend)
            for (int k = k0; k < k1; ++k)
                for (int j = 0; j < n.y; ++j) blend_row(j, k, dense);
        // The leaf slabs of these voxels; the first group's also the one below the domain, the
        // last group's the one above it (their voxels read the nearest layer, clamped).
        const int bz_lo = gi == 0 ? slab0 : k0 * s / 8;
        const int bz_hi = gi + 1 == size_t(groups) ? slab1 : k1 * s / 8 - 1;
        for (int bz = bz_lo; bz <= bz_hi; ++bz) {
            auto tree = std::make_unique<Tree>(band);
            for (int by = by0; by <= by1; ++by)
                for (int bx = bx0; bx <= bx1; ++bx) {
                    Leaf* leaf = nullptr;
                    for (int c = std::max(K0, bz * 8); c <= std::min(K1, bz * 8 + 7); ++c)
                        for (int b = std::max(-1, by * 8); b <= std::min(f.n.y, by * 8 + 7); ++b)
                            for (int a = std::max(-1, bx * 8); a <= std::min(f.n.x, bx * 8 + 7); ++a) {
                                // Outside the domain the liquid's φ is its mirror image (the kernel
                                // mirrors particles at the walls), so the box clip puts the zero at
                                // the wall itself.
                                const float here = dense.at(std::clamp(a, 0, f.n.x - 1), std::clamp(b, 0, f.n.y - 1),
                                                            std::clamp(c, 0, f.n.z - 1));
                                if (here >= band) continue;  // air: the background
                                // Deep liquid away from walls and solids stays -band: inactive, flood-filled.
                                if (here <= -band && no_solids && a >= 3 && b >= 3 && c >= 3 && a < f.n.x - 3 &&
                                    b < f.n.y - 3 && c < f.n.z - 3)
                                    continue;
                                const vdb::Coord ijk(a, b, c);
                                const float v = m.clip(m.center(ijk), here);
                                if (!(v > -band && v < band)) continue;
                                if (!leaf) leaf = new Leaf(vdb::Coord(bx * 8, by * 8, bz * 8), band, false);
                                leaf->setValueOn(Leaf::coordToOffset(ijk), v);
                            }
                    if (leaf) tree->addLeaf(leaf);  // the tree owns it
                }
            slabs[size_t(bz - slab0)] = std::move(tree);
        }
    }, 1);
    m.grid = vdb::FloatGrid::create(band);
    for (auto& t : slabs) m.grid->tree().merge(*t);
    vdb::tools::signedFloodFill(m.grid->tree());
    m.grid->setTransform(cell_centred_transform(f));
    m.grid->setGridClass(vdb::GRID_LEVEL_SET);
    m.grid->setName("surface");

    // 3. Smoothing that keeps the volume, then the clip again (the flow rounds the walls' edges).
    if (ss.smoothing > 0) {
        double v0 = 0, a0 = 0;
        measure(*m.grid, h, v0, a0);
        vdb::tools::LevelSetFilter<vdb::FloatGrid> filter(*m.grid);
        for (int it = 0; it < ss.smoothing; ++it) filter.meanCurvature();
        if (ss.preserve_volume) {
            // Two Newton steps on V(offset): the first is within a few per mille of V0.
            for (int pass = 0; pass < 2; ++pass) {
                double v1 = 0, a1 = 0;
                measure(*m.grid, h, v1, a1);
                if (a1 <= 0) break;
                const double d = (v1 - v0) / a1;
                if (std::abs(d) < 1e-4 * h) break;
                filter.offset(float(d));
            }
        }
        for (auto it = m.grid->tree().beginValueOn(); it; ++it) it.setValue(m.clip(m.center(it.getCoord()), *it));
        vdb::tools::signedFloodFill(m.grid->tree());
    }
}

LiquidSurface::~LiquidSurface() = default;

double LiquidSurface::voxel_size() const { return impl_->fine.dx; }

double LiquidSurface::phi(const std::array<double, 3>& x) const {
    const auto& grid = *impl_->grid;
    const vdb::Vec3d ijk = grid.worldToIndex(vdb::Vec3d(x[0], x[1], x[2]));
    auto acc = grid.getConstAccessor();
    return vdb::tools::BoxSampler::sample(acc, ijk);
}

SurfaceMesh LiquidSurface::mesh() const {
    std::vector<vdb::Vec3s> points;
    std::vector<vdb::Vec4I> quads;
    vdb::tools::volumeToMesh(*impl_->grid, points, quads, 0.0);
    SurfaceMesh out;
    out.positions.resize(points.size());
    for (size_t i = 0; i < points.size(); ++i) out.positions[i] = {points[i].x(), points[i].y(), points[i].z()};
    out.triangles.reserve(quads.size() * 2);
    auto d2 = [&](uint32_t a, uint32_t b) { return (points[a] - points[b]).lengthSqr(); };
    for (const vdb::Vec4I& q : quads) {
        // OpenVDB's quads face into the liquid (negative φ): reverse them. Split along the
        // shorter diagonal, which keeps the triangles closer to equilateral.
        const uint32_t a = q[3], b = q[2], c = q[1], d = q[0];
        if (d2(a, c) <= d2(b, d)) {
            out.triangles.push_back({a, b, c});
            out.triangles.push_back({a, c, d});
        } else {
            out.triangles.push_back({a, b, d});
            out.triangles.push_back({b, c, d});
        }
    }
    compute_normals(out);
    return out;
}

namespace {
/// The tracked surface as a narrow-band level set on the cells: its band active, the rest
/// ±kFar·dx by side, set explicitly (a flood fill guesses the side of liquid that touches the
/// domain's sides, and `flipsim mesh` must read back exactly what the run had), then pruned to
/// tiles; the active-mask compression stores such leaves as masks.
vdb::FloatGrid::Ptr tracked_grid(const TrackedSurface& t) {
    const GridSpec& g = t.grid;
    auto tg = vdb::FloatGrid::create(float(kFar * g.dx));
    tg->setName("surface_tracked");
    tg->setTransform(cell_centred_transform(g));
    tg->setGridClass(vdb::GRID_LEVEL_SET);
    auto acc = tg->getAccessor();
    const float edge = t.band_edge();
    for (int k = 0; k < g.n.z; ++k)
        for (int j = 0; j < g.n.y; ++j)
            for (int i = 0; i < g.n.x; ++i) {
                const size_t c = g.cell_index(i, j, k);
                if (std::abs(t.phi[c]) < edge) acc.setValue(vdb::Coord(i, j, k), t.phi[c]);
                else if (t.phi[c] < 0) acc.setValueOff(vdb::Coord(i, j, k), -float(kFar * g.dx));
            }
    tg->tree().prune();
    return tg;
}

void write_grids(const std::string& path, const vdb::GridPtrVec& grids, int frame, double time) {
    // The active mask only: Blosc made a splashing frame's file 18 % smaller for about a
    // quarter of the surfacing's time, and zip costs more than the surfacing itself.
    write_vdb_file(path, grids, frame, time, vdb::io::COMPRESS_ACTIVE_MASK);
}
}  // namespace

void write_tracked_vdb(const std::string& path, const TrackedSurface& tracked, int frame, double time) {
    init_vdb();
    write_grids(path, vdb::GridPtrVec{tracked_grid(tracked)}, frame, time);
}

void LiquidSurface::write_vdb(const std::string& path, const CellVelocity* velocity, int frame, double time,
                              const CellVelocity* color, const CellScalar* pressure, const TrackedSurface* tracked) const {
    vdb::GridPtrVec grids;
    grids.push_back(impl_->grid);
    // A vec3s grid of one value per simulation cell (its active cells).
    auto cell_grid = [](const CellVelocity& field, const char* name, vdb::VecType type) {
        const GridSpec& g = field.grid;
        auto vg = vdb::Vec3SGrid::create(vdb::Vec3s(0.0f));
        vg->setName(name);
        vg->setTransform(cell_centred_transform(g));
        vg->setVectorType(type);
        auto acc = vg->getAccessor();
        if (field.valid())
            field.for_each([&](int i, int j, int k, const std::array<float, 3>& v) {
                acc.setValue(vdb::Coord(i, j, k), vdb::Vec3s(v[0], v[1], v[2]));
            });
        return vg;
    };
    if (velocity) grids.push_back(cell_grid(*velocity, "v", vdb::VEC_CONTRAVARIANT_RELATIVE));  // a velocity, in world units (m/s)
    if (color) grids.push_back(cell_grid(*color, "color", vdb::VEC_INVARIANT));
    if (pressure) {
        const GridSpec& g = pressure->grid;
        auto pg = vdb::FloatGrid::create(0.0f);
        pg->setName("p");
        pg->setTransform(cell_centred_transform(g));
        auto acc = pg->getAccessor();
        for (int k = 0; k < g.n.z; ++k)
            for (int j = 0; j < g.n.y; ++j)
                for (int i = 0; i < g.n.x; ++i) {
                    const size_t c = g.cell_index(i, j, k);
                    if (pressure->active[c]) acc.setValue(vdb::Coord(i, j, k), pressure->v[c]);
                }
        grids.push_back(pg);
    }
    if (tracked) grids.push_back(tracked_grid(*tracked));
    write_grids(path, grids, frame, time);
}

namespace {
vdb::GridPtrVecPtr read_grids(const std::string& path) {
    init_vdb();
    vdb::io::File file(path);
    file.open();
    auto grids = file.getGrids();
    file.close();
    return grids;
}
}  // namespace

namespace {
/// Grid `name` of a .vdb, read alone (the surface grid is the larger one, and callers that
/// rebuild it need only the others); null when the file, or the grid, cannot be read.
vdb::GridBase::Ptr read_one_grid(const std::string& path, const char* name) {
    std::error_code ec;
    if (!std::filesystem::exists(path, ec)) return nullptr;
    vdb::GridBase::Ptr base;
    try {
        init_vdb();
        vdb::io::File file(path);
        file.open();
        if (file.hasGrid(name)) base = file.readGrid(name);
        file.close();
    } catch (const std::exception&) {
        return nullptr;  // unreadable: rebuilt from the particles instead
    }
    return base;
}

/// Grid `name` of a .vdb written by write_vdb, if the file has one on `g`'s cells (voxel size dx,
/// voxel (0,0,0) at the first cell's centre); null otherwise, or when the file cannot be read.
vdb::GridBase::Ptr read_cell_grid(const std::string& path, const char* name, const GridSpec& g) {
    const vdb::GridBase::Ptr base = read_one_grid(path, name);
    if (!base) return nullptr;
    const vdb::Vec3d o = base->indexToWorld(vdb::Coord(0, 0, 0));
    if (std::abs(base->voxelSize()[0] - g.dx) > 1e-9 * g.dx || std::abs(o.x() - (g.origin.x + 0.5 * g.dx)) > 1e-6 * g.dx ||
        std::abs(o.y() - (g.origin.y + 0.5 * g.dx)) > 1e-6 * g.dx || std::abs(o.z() - (g.origin.z + 0.5 * g.dx)) > 1e-6 * g.dx)
        return nullptr;
    return base;
}
}  // namespace

bool read_vdb_pressure(const std::string& path, const GridSpec& g, CellScalar& out) {
    auto pg = vdb::gridPtrCast<vdb::FloatGrid>(read_cell_grid(path, "p", g));
    if (!pg) return false;
    out.grid = g;
    out.v.assign(g.cell_count(), 0.0f);
    out.active.assign(g.cell_count(), 0);
    for (auto it = pg->cbeginValueOn(); it; ++it) {
        const vdb::Coord c = it.getCoord();
        if (c.x() < 0 || c.y() < 0 || c.z() < 0 || c.x() >= g.n.x || c.y() >= g.n.y || c.z() >= g.n.z) continue;
        const size_t idx = g.cell_index(c.x(), c.y(), c.z());
        out.v[idx] = *it;
        out.active[idx] = 1;
    }
    return true;
}

bool read_vdb_tracked(const std::string& path, const GridSpec& g, TrackedSurface& out) {
    auto tg = vdb::gridPtrCast<vdb::FloatGrid>(read_cell_grid(path, "surface_tracked", g));
    if (!tg) return false;
    out.grid = g;
    out.phi = Array3<float>(g.n);
    // The band is what the file holds active; active() finds it again from the values, since
    // the cells off it hold ±kFar·dx exactly.
    auto acc = tg->getConstAccessor();
    for (int k = 0; k < g.n.z; ++k)
        for (int j = 0; j < g.n.y; ++j)
            for (int i = 0; i < g.n.x; ++i) out.phi(i, j, k) = acc.getValue(vdb::Coord(i, j, k));
    return true;
}

bool read_vdb_surface_at_cells(const std::string& path, const GridSpec& g, CellScalar& out) {
    const vdb::FloatGrid::Ptr sg = vdb::gridPtrCast<vdb::FloatGrid>(read_one_grid(path, "surface"));
    if (!sg) return false;
    out.grid = g;
    out.v.assign(g.cell_count(), 0.0f);
    out.active.assign(g.cell_count(), 1);
    auto acc = sg->getConstAccessor();
    for (int k = 0; k < g.n.z; ++k)
        for (int j = 0; j < g.n.y; ++j)
            for (int i = 0; i < g.n.x; ++i) {
                const Vec3d x = g.cell_center(i, j, k);
                const vdb::Vec3d ijk = sg->worldToIndex(vdb::Vec3d(x.x, x.y, x.z));
                out.v[g.cell_index(i, j, k)] = float(vdb::tools::BoxSampler::sample(acc, ijk));
            }
    return true;
}

bool read_vdb_velocity(const std::string& path, const GridSpec& g, CellVelocity& out) {
    const vdb::GridBase::Ptr base = read_cell_grid(path, "v", g);
    if (base) {
        auto vg = vdb::gridPtrCast<vdb::Vec3SGrid>(base);
        if (!vg) return false;
        // The tree's order is not the cells': the active cells by cell index first.
        std::vector<std::pair<uint64_t, std::array<float, 3>>> cells;
        cells.reserve(size_t(vg->activeVoxelCount()));
        for (auto it = vg->cbeginValueOn(); it; ++it) {
            const vdb::Coord c = it.getCoord();
            if (c.x() < 0 || c.y() < 0 || c.z() < 0 || c.x() >= g.n.x || c.y() >= g.n.y || c.z() >= g.n.z) continue;
            cells.push_back({uint64_t(g.cell_index(c.x(), c.y(), c.z())), {(*it).x(), (*it).y(), (*it).z()}});
        }
        std::sort(cells.begin(), cells.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
        out = CellVelocity{};
        out.grid = g;
        const size_t rows = size_t(g.n.y) * size_t(g.n.z);
        out.row_start.assign(rows + 1, 0);
        out.i.resize(cells.size());
        out.v.resize(cells.size());
        for (size_t e = 0; e < cells.size(); ++e) {
            const uint64_t c = cells[e].first;
            out.i[e] = uint32_t(c % uint64_t(g.n.x));
            out.v[e] = cells[e].second;
            ++out.row_start[size_t(c / uint64_t(g.n.x)) + 1];
        }
        for (size_t r = 0; r < rows; ++r) out.row_start[r + 1] += out.row_start[r];
        return true;
    }
    return false;
}

std::vector<VdbGridInfo> inspect_vdb(const std::string& path) {
    std::vector<VdbGridInfo> out;
    const vdb::GridPtrVecPtr grids = read_grids(path);  // a range-for over *read_grids() would dangle
    for (const auto& g : *grids) {
        VdbGridInfo i;
        i.name = g->getName();
        i.grid_class = vdb::GridBase::gridClassToString(g->getGridClass());
        i.value_type = g->valueType();
        i.voxel_size = g->voxelSize()[0];
        const vdb::Vec3d o = g->indexToWorld(vdb::Coord(0, 0, 0));
        i.origin = {o.x(), o.y(), o.z()};
        i.active_voxels = size_t(g->activeVoxelCount());
        out.push_back(i);
    }
    return out;
}

std::array<float, 3> vdb_value(const std::string& path, const std::string& name, int i, int j, int k) {
    const vdb::GridPtrVecPtr grids = read_grids(path);
    for (const auto& g : *grids) {
        if (g->getName() != name) continue;
        if (auto fg = vdb::gridPtrCast<vdb::FloatGrid>(g)) return {fg->tree().getValue(vdb::Coord(i, j, k)), 0, 0};
        if (auto vg = vdb::gridPtrCast<vdb::Vec3SGrid>(g)) {
            const vdb::Vec3s v = vg->tree().getValue(vdb::Coord(i, j, k));
            return {v.x(), v.y(), v.z()};
        }
    }
    throw std::runtime_error("'" + path + "' has no float or vec3s grid named '" + name + "'");
}

}  // namespace flipsim::surface
