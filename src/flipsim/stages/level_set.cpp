#include "flipsim/stages/level_set.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "flipsim/core/parallel.h"

namespace flipsim {

void build_liquid_phi(const Particles& p, const ParticleBins& bins, const CellLabels& labels,
                      const GridSpec& g, const LevelSetParams& prm, int particles_per_cell,
                      Array3<float>& phi, Array3<float>* fraction, bool face_band) {
    if (fraction) face_band = false;  // the volume estimate reads the whole band
    if (phi.size() != g.n) phi.resize(g.n);
    if (fraction && fraction->size() != g.n) fraction->resize(g.n);
    const double inv_dx = 1.0 / g.dx;
    const double R = prm.kernel_radius * g.dx, R2 = R * R, r_bulk = prm.particle_radius * g.dx;
    const double kPi = 3.14159265358979323846;
    const double ppc = std::max(1, particles_per_cell);
    const double r_sparse = std::min(r_bulk, std::cbrt(3.0 / (4.0 * kPi * ppc)) * g.dx);
    // Kernel sum seen from a point on a flat bulk surface: half of ∫ k over the ball times density.
    const double k_surface = 0.5 * ppc * std::pow(prm.kernel_radius, 3) * 4.0 * kPi * 16.0 / 315.0;
    // Cells whose particles can lie within R of the cell centre x = i + ½: [i + ½ - R, i + ½ + R]
    // spans cells i - ceil(R - ½) … i + ceil(R - ½) (mirror images across a wall come from
    // particles in that range too).
    const int reach = int(std::ceil(prm.kernel_radius - 0.5));
    const double kr2 = prm.kernel_radius * prm.kernel_radius;  // R² in cells²
    const double inv_R2 = 1.0 / R2;
    const Index3 n = g.n;
    const bool want_fraction = fraction != nullptr;  // the mass estimate's sum is only for it
    parallel_rows(n.y, n.z, [&](int j, int k) {
        thread_local std::vector<uint8_t> band;
        band.resize(size_t(n.x));
        if (face_band) liquid_face_band_row(labels, j, k, band.data());
        else liquid_surface_row(labels, j, k, band.data());
        for (int i = 0; i < n.x; ++i) {
            const bool fluid = labels(i, j, k) == kFluid;
            if (!band[size_t(i)]) {
                phi(i, j, k) = float((fluid ? -kFar : kFar) * g.dx);
                if (fraction) (*fraction)(i, j, k) = fluid ? 1.0f : 0.0f;
                continue;
            }
            const Vec3d x = g.cell_center(i, j, k);
            double sw = 0, sx = 0, sy = 0, sz = 0, tri = 0;
            // The domain walls are mirrors: particles reflected across a wall within R keep the
            // kernel whole, so the surface next to a wall sits where it does in the middle.
            double mirror[3][3];
            int nm[3];
            for (int a = 0; a < 3; ++a) {
                nm[a] = 0;
                mirror[a][nm[a]++] = std::numeric_limits<double>::quiet_NaN();  // identity
                if (g.n[a] == 1) continue;
                const double lo = g.origin[a], hi = g.origin[a] + g.n[a] * g.dx;
                if (x[a] - lo < R) mirror[a][nm[a]++] = lo;
                if (hi - x[a] < R) mirror[a][nm[a]++] = hi;
            }
            const bool near_wall = nm[0] + nm[1] + nm[2] > 3;
            for (int c = std::max(k - reach, 0); c <= std::min(k + reach, n.z - 1); ++c)
                for (int b = std::max(j - reach, 0); b <= std::min(j + reach, n.y - 1); ++b) {
                    // Away from walls, skip the cells no particle of which can lie within R:
                    // the row (b, c) is at least ey, ez cells away along y and z, and cell
                    // i' at least |i' - i| - ½ along x (mirror images near a wall need them all).
                    int rx = reach;
                    if (!near_wall) {
                        const double ey = std::max(0.0, std::abs(b - j) - 0.5), ez = std::max(0.0, std::abs(c - k) - 0.5);
                        const double left = kr2 - ey * ey - ez * ez;
                        if (left <= 0.0) continue;
                        rx = std::min(reach, int(std::ceil(std::sqrt(left) - 0.5)));
                    }
                    const uint32_t qb = bins.begin(g.cell_index(std::max(i - rx, 0), b, c));
                    const uint32_t qe = bins.end(g.cell_index(std::min(i + rx, n.x - 1), b, c));
                    for (uint32_t q = qb; q < qe; ++q) {
                        auto add = [&](double px, double py, double pz) {
                            const double ex = px - x.x, ey = py - x.y, ez = pz - x.z;
                            const double d2 = ex * ex + ey * ey + ez * ez;
                            if (d2 >= R2) return;
                            const double s = 1.0 - d2 * inv_R2;
                            const double w = s * s * s;
                            sw += w; sx += w * px; sy += w * py; sz += w * pz;
                        };
                        if (!near_wall) { add(p.x[q], p.y[q], p.z[q]); continue; }
                        for (int mx = 0; mx < nm[0]; ++mx)
                            for (int my = 0; my < nm[1]; ++my)
                                for (int mz = 0; mz < nm[2]; ++mz) {
                                    const double px = mx ? 2 * mirror[0][mx] - p.x[q] : p.x[q];
                                    const double py = my ? 2 * mirror[1][my] - p.y[q] : p.y[q];
                                    const double pz = mz ? 2 * mirror[2][mz] - p.z[q] : p.z[q];
                                    add(px, py, pz);
                                }
                    }
                }
            double v = kFar * g.dx, t = 0.0;
            if (sw > 0) {
                const Vec3d mean(sx / sw, sy / sw, sz / sw);
                t = std::min(1.0, sw / k_surface);
                const double r = r_sparse + (r_bulk - r_sparse) * t * t;
                v = std::min(length(x - mean) - r, kFar * g.dx);
            }
            phi(i, j, k) = float(v);
            if (want_fraction && t < 1.0) {
                // The mass estimate, which only the blend below reads where t < 1: the
                // trilinear kernel reaches one cell, so only the 3x3x3 cells around (the same
                // particles in the same order as a pass over the whole reach would take).
                for (int c = std::max(k - 1, 0); c <= std::min(k + 1, n.z - 1); ++c)
                    for (int b = std::max(j - 1, 0); b <= std::min(j + 1, n.y - 1); ++b) {
                        const uint32_t qb = bins.begin(g.cell_index(std::max(i - 1, 0), b, c));
                        const uint32_t qe = bins.end(g.cell_index(std::min(i + 1, n.x - 1), b, c));
                        for (uint32_t q = qb; q < qe; ++q) {
                            const double ax = 1.0 - std::abs(p.x[q] - x.x) * inv_dx,
                                         ay = 1.0 - std::abs(p.y[q] - x.y) * inv_dx,
                                         az = 1.0 - std::abs(p.z[q] - x.z) * inv_dx;
                            if (ax > 0 && ay > 0 && az > 0) tri += ax * ay * az;
                        }
                    }
            }
            if (fraction) {
                const double geometric = std::clamp(0.5 - v * inv_dx, 0.0, 1.0);
                const double mass = std::min(1.0, tri / (ppc * wall_kernel_factor(g, i, j, k)));
                (*fraction)(i, j, k) = float(t * geometric + (1.0 - t) * mass);
            }
        }
    });
}

double liquid_volume(const Array3<float>& fraction, const GridSpec& g) {
    return g.dx * g.dx * g.dx * parallel_sum(fraction.count(), [&](size_t c) { return double(fraction[c]); });
}

double wall_kernel_factor(const GridSpec& g, int i, int j, int k) {
    double f = 1.0;
    const int idx[3] = {i, j, k};
    for (int a = 0; a < 3; ++a)
        if (g.n[a] > 1 && (idx[a] == 0 || idx[a] == g.n[a] - 1)) f *= 0.875;
    return f;
}

}  // namespace flipsim
