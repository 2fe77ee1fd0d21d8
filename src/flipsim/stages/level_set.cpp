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
    // rows()'s arithmetic for a centre at (0.5, 0.5, 0.5) cells, unclamped.
    const Vec3d xc(0.5, 0.5, 0.5);
    const int lo = int(std::floor(xc.x - kr_)), hi = int(std::ceil(xc.x + kr_)) - 1;
    for (int dc = lo; dc <= hi; ++dc)
        for (int db = lo; db <= hi; ++db) {
            int dlo, dhi;
            if (!row_extent(xc, db, dc, kr_, dlo, dhi)) continue;
            dlo = std::max(lo, dlo);
            dhi = std::min(hi, dhi);
            if (dlo <= dhi) centre_rows_.push_back({db, dc, dlo, dhi});
        }
}

template <class S>
bool ParticlePhi::vector_sum([[maybe_unused]] const Particles& p, [[maybe_unused]] const Vec3d& x,
                             [[maybe_unused]] S&& spans_of, [[maybe_unused]] KernelSum& s) const {
#if FLIPSIM_HAVE_HWY
    // The rows' particle ranges, summed by the vectorized kernel; near a wall once more for each
    // mirror image of x (the images of the particles, seen from x, are the particles seen from
    // x's image, with the mirrored axes' offsets negated).
    if (!simd_enabled()) return false;
    double acc[4] = {0, 0, 0, 0};
    bool fits = true;
    mirrors(x, kr_, [&](const Vec3d& xm, const bool* flip) {
        uint32_t spans_buf[2 * 64];
        int count = 0;
        spans_of(xm, [&](uint32_t qb, uint32_t qe) {
            if (count == 64) { fits = false; return; }
            // Written always, kept only if not empty: no branch on what is in a cell, which in
            // the splash is as often air as liquid.
            spans_buf[2 * count] = qb;
            spans_buf[2 * count + 1] = qe;
            count += int(qb != qe);
        });
        if (!fits || count == 0) return;
        const double c[3] = {xm.x, xm.y, xm.z};
        double out[4];
        simd::kernel_sum(p.x.data(), p.y.data(), p.z.data(), p.size(), spans_buf, count, c, R2_, inv_R2_, out);
        acc[0] += out[0];
        for (int a = 0; a < 3; ++a) acc[a + 1] += flip[a] ? -out[a + 1] : out[a + 1];
    });
    if (!fits) return false;
    // Offsets from x in the kernel (precise in single precision); absolute here.
    s.w = acc[0];
    s.x = acc[1] + x.x * acc[0];
    s.y = acc[2] + x.y * acc[0];
    s.z = acc[3] + x.z * acc[0];
    return true;
#else
    return false;
#endif
}

KernelSum ParticlePhi::sum_cell(const Particles& p, const ParticleBins& bins, int i, int j, int k) const {
    const Vec3d x = g_.cell_center(i, j, k);
    KernelSum s;
    const Index3 n = g_.n;
    // x_m is a cell centre, x's or a mirror image's (outside the domain): its cell's index.
    auto spans_of = [&](const Vec3d& xm, auto&& emit) {
        int I[3];
        // (xm - origin)/dx is a half-integer up to round-off, so its floor is the cell (std::lround
        // of it less ½, as before, is a library call).
        for (int a = 0; a < 3; ++a) I[a] = floor_int((xm[a] - g_.origin[a]) / g_.dx);
        for (const Row& r : centre_rows_) {
            const int b = I[1] + r.db, c = I[2] + r.dc;
            if (b < 0 || c < 0 || b >= n.y || c >= n.z) continue;
            const int ilo = std::max(I[0] + r.dlo, 0), ihi = std::min(I[0] + r.dhi, n.x - 1);
            if (ilo > ihi) continue;
            emit(bins.begin(g_.cell_index(ilo, b, c)), bins.end(g_.cell_index(ihi, b, c)));
        }
    };
    if (vector_sum(p, x, spans_of, s)) return s;
    return scalar_sum(p, bins, x);
}

KernelSum ParticlePhi::sum(const Particles& p, const ParticleBins& bins, const Vec3d& x) const {
    KernelSum s;
    if (vector_sum(p, x, [&](const Vec3d& xm, auto&& emit) { rows(bins, xm, kr_, emit); }, s)) return s;
    return scalar_sum(p, bins, x);
}

KernelSum ParticlePhi::scalar_sum(const Particles& p, const ParticleBins& bins, const Vec3d& x) const {
    const double R2 = R2_, inv_R2 = inv_R2_;
    KernelSum s;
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
        v = std::min(length(x - mean) - radius(t), kFar * g_.dx);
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
            const double v = kernel.phi(kernel.sum_cell(p, bins, i, j, k), x, &t);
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
                const double geometric = geometric_fraction(v, inv_dx);
                const double mass = std::min(1.0, tri / (ppc * wall_kernel_factor(g, i, j, k)));
                (*fraction)(i, j, k) = float(t * geometric + (1.0 - t) * mass);
            }
        }
    });
}

void kernel_sums_at(const float* ex, const float* ey, const float* ez, size_t n, const float* o, int nv,
                    float inv_R2, float* out) {
#if FLIPSIM_HAVE_HWY
    if (simd_enabled()) {
        simd::kernel_sums_at(ex, ey, ez, n, o, nv, inv_R2, out);
        return;
    }
#endif
    for (int v = 0; v < nv; ++v) {
        const float ox = o[3 * v], oy = o[3 * v + 1], oz = o[3 * v + 2];
        float sw = 0, sx = 0, sy = 0, sz = 0;
        // A SIMD reduction (-fopenmp-simd, this file only): its order is fixed by the build.
#pragma omp simd reduction(+ : sw, sx, sy, sz)
        for (size_t q = 0; q < n; ++q) {
            const float dx = ex[q] - ox, dy = ey[q] - oy, dz = ez[q] - oz;
            const float t = std::max(0.0f, 1.0f - (dx * dx + dy * dy + dz * dz) * inv_R2);
            const float w = t * t * t;
            sw += w; sx += w * ex[q]; sy += w * ey[q]; sz += w * ez[q];
        }
        out[4 * v] = sw; out[4 * v + 1] = sx; out[4 * v + 2] = sy; out[4 * v + 3] = sz;
    }
}

void kernel_moments_at(const float* ex, const float* ey, const float* ez, size_t n, float inv_R2, float out[11]) {
#if FLIPSIM_HAVE_HWY
    if (simd_enabled()) {
        simd::kernel_moments_at(ex, ey, ez, n, inv_R2, out);
        return;
    }
#endif
    float s0 = 0, s1 = 0, s2 = 0, s3 = 0, s4 = 0, s5 = 0, s6 = 0, s7 = 0, s8 = 0, s9 = 0, s10 = 0;
#pragma omp simd reduction(+ : s0, s1, s2, s3, s4, s5, s6, s7, s8, s9, s10)
    for (size_t q = 0; q < n; ++q) {
        const float x = ex[q], y = ey[q], z = ez[q];
        const float t = std::max(0.0f, 1.0f - (x * x + y * y + z * z) * inv_R2);
        const float w = t * t * t;
        s0 += w; s1 += w * x; s2 += w * y; s3 += w * z;
        s4 += w * x * x; s5 += w * y * y; s6 += w * z * z;
        s7 += w * x * y; s8 += w * x * z; s9 += w * y * z;
        s10 += t > 0.0f ? 1.0f : 0.0f;
    }
    const float s[11] = {s0, s1, s2, s3, s4, s5, s6, s7, s8, s9, s10};
    std::copy(s, s + 11, out);
}

double liquid_volume(const Array3<float>& fraction, const GridSpec& g, const Array3<float>* open) {
    if (open && open->size() == fraction.size())
        return g.dx * g.dx * g.dx *
               parallel_sum(fraction.count(), [&](size_t c) { return double(std::min(fraction[c], (*open)[c])); });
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
