#include "flipsim/stages/level_set.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "flipsim/core/parallel.h"
#include "flipsim/simd/simd.h"
#if FLIPSIM_HAVE_HWY
#include "flipsim/simd/particle_kernels.h"
#endif

namespace flipsim {

ParticlePhi::ParticlePhi(const GridSpec& g, const LevelSetParams& prm, int particles_per_cell) : g_(g) {
    const double R = prm.kernel_radius * g.dx;
    R_ = R;
    R2_ = R * R;
    inv_R2_ = 1.0 / R2_;
    kr_ = prm.kernel_radius;
    r_bulk_ = prm.particle_radius * g.dx;
    const double kPi = 3.14159265358979323846;
    const double ppc = std::max(1, particles_per_cell);
    r_sparse_ = std::min(r_bulk_, std::cbrt(3.0 / (4.0 * kPi * ppc)) * g.dx);
    // Kernel sum seen from a point on a flat bulk surface: half of ∫ k over the ball times density.
    k_surface_ = 0.5 * ppc * std::pow(prm.kernel_radius, 3) * 4.0 * kPi * 16.0 / 315.0;
}

KernelSum ParticlePhi::sum(const Particles& p, const ParticleBins& bins, const Vec3d& x) const {
    const double R2 = R2_, inv_R2 = inv_R2_;
    KernelSum s;
#if FLIPSIM_HAVE_HWY
    // Away from the walls: the rows' particle ranges, summed by the vectorized kernel.
    if (simd_enabled()) {
        uint32_t spans_buf[2 * 64];
        int count = 0;
        bool fits = true;
        const bool inner = spans(bins, x, kr_, [&](uint32_t qb, uint32_t qe) {
            if (qb == qe) return;
            if (count == 64) { fits = false; return; }
            spans_buf[2 * count] = qb;
            spans_buf[2 * count + 1] = qe;
            ++count;
        });
        if (inner && fits) {
            const double c[3] = {x.x, x.y, x.z};
            double out[4];
            simd::kernel_sum(p.x.data(), p.y.data(), p.z.data(), spans_buf, count, c, R2, inv_R2, out);
            // Offsets from x in the kernel (precise in single precision); absolute here.
            s.w = out[0];
            s.x = out[1] + x.x * out[0];
            s.y = out[2] + x.y * out[0];
            s.z = out[3] + x.z * out[0];
            return s;
        }
    }
#endif
    // Which cells are visited only decides what is skipped: every particle within R is visited,
    // in the same order, so the sums do not depend on the culling.
    visit(p, bins, x, kr_, [&](double px, double py, double pz) {
        const double ex = px - x.x, ey = py - x.y, ez = pz - x.z;
        const double d2 = ex * ex + ey * ey + ez * ez;
        if (d2 >= R2) return;
        const double t = 1.0 - d2 * inv_R2;
        const double w = t * t * t;
        s.w += w; s.x += w * px; s.y += w * py; s.z += w * pz;
    });
    return s;
}

double ParticlePhi::phi(const KernelSum& s, const Vec3d& x, double* support) const {
    double v = kFar * g_.dx, t = 0.0;
    if (s.w > 0) {
        const Vec3d mean(s.x / s.w, s.y / s.w, s.z / s.w);
        t = std::min(1.0, s.w / k_surface_);
        const double r = r_sparse_ + (r_bulk_ - r_sparse_) * t * t;
        v = std::min(length(x - mean) - r, kFar * g_.dx);
    }
    if (support) *support = t;
    return v;
}

void build_liquid_phi(const Particles& p, const ParticleBins& bins, const CellLabels& labels,
                      const GridSpec& g, const LevelSetParams& prm, int particles_per_cell,
                      Array3<float>& phi, Array3<float>* fraction, bool face_band) {
    if (fraction) face_band = false;  // the volume estimate reads the whole band
    if (phi.size() != g.n) phi.resize(g.n);
    if (fraction && fraction->size() != g.n) fraction->resize(g.n);
    const double inv_dx = 1.0 / g.dx;
    const double ppc = std::max(1, particles_per_cell);
    const ParticlePhi kernel(g, prm, particles_per_cell);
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
            double t = 0.0, tri = 0.0;
            const double v = kernel.phi(kernel.sum(p, bins, x), x, &t);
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
