#include "flipsim/stages/surface_tension.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include "flipsim/core/parallel.h"

namespace flipsim {

double capillary_dt(double density, double dx, double sigma) {
    if (!(sigma > 0)) return std::numeric_limits<double>::infinity();
    return std::sqrt(density * dx * dx * dx / (4.0 * std::numbers::pi * sigma));
}

void surface_curvature(const Array3<float>& phi_in, const GridSpec& g, Array3<float>& kappa, Array3<float>& tmp,
                       int smoothing) {
    const Index3 n = g.n;
    const double dx = g.dx, band = 3.0 * dx, kmax = 2.0 / dx;
    if (kappa.size() != n) kappa.resize(n);
    if (tmp.size() != n) tmp.resize(n);
    // The level set smoothed first: [1 2 1]/4 along each axis (mirrored at the sides), in
    // `smoothing` passes. A pass moves a sphere's zero level out by dx²/(2R) (1.5 % of κ at 8
    // cells for two) and damps a ripple three cells long, whose curvature rivals a drop's, 4³
    // times: the particle-held surface has such ripples.
    Array3<float> smooth = phi_in;
    for (int pass = 0; pass < smoothing; ++pass)
        for (int a = 0; a < 3; ++a) {
            kappa = smooth;  // scratch: the pass reads the old values
            parallel_rows(n.y, n.z, [&](int j, int k) {
                for (int i = 0; i < n.x; ++i) {
                    Index3 lo{i, j, k}, hi{i, j, k};
                    lo[a] = std::max(0, lo[a] - 1);
                    hi[a] = std::min(n[a] - 1, hi[a] + 1);
                    smooth(i, j, k) = 0.25f * (kappa(lo.x, lo.y, lo.z) + 2.0f * kappa(i, j, k) + kappa(hi.x, hi.y, hi.z));
                }
            });
        }
    const Array3<float>& phi = smooth;
    // φ with the sides mirrored: index -1 reads 0, n reads n - 1.
    auto at = [&](int i, int j, int k) {
        i = i < 0 ? 0 : (i >= n.x ? n.x - 1 : i);
        j = j < 0 ? 0 : (j >= n.y ? n.y - 1 : j);
        k = k < 0 ? 0 : (k >= n.z ? n.z - 1 : k);
        return double(phi(i, j, k));
    };
    parallel_rows(n.y, n.z, [&](int j, int k) {
        for (int i = 0; i < n.x; ++i) {
            const double p = at(i, j, k);
            if (!(std::abs(p) < band)) {
                tmp(i, j, k) = 0.0f;
                continue;
            }
            const double h = 1.0 / (2.0 * dx), h2 = 1.0 / (dx * dx), h4 = 1.0 / (4.0 * dx * dx);
            const double px = (at(i + 1, j, k) - at(i - 1, j, k)) * h;
            const double py = (at(i, j + 1, k) - at(i, j - 1, k)) * h;
            const double pz = (at(i, j, k + 1) - at(i, j, k - 1)) * h;
            const double pxx = (at(i + 1, j, k) - 2 * p + at(i - 1, j, k)) * h2;
            const double pyy = (at(i, j + 1, k) - 2 * p + at(i, j - 1, k)) * h2;
            const double pzz = (at(i, j, k + 1) - 2 * p + at(i, j, k - 1)) * h2;
            const double pxy = (at(i + 1, j + 1, k) - at(i + 1, j - 1, k) - at(i - 1, j + 1, k) + at(i - 1, j - 1, k)) * h4;
            const double pxz = (at(i + 1, j, k + 1) - at(i + 1, j, k - 1) - at(i - 1, j, k + 1) + at(i - 1, j, k - 1)) * h4;
            const double pyz = (at(i, j + 1, k + 1) - at(i, j + 1, k - 1) - at(i, j - 1, k + 1) + at(i, j - 1, k - 1)) * h4;
            const double g2 = px * px + py * py + pz * pz;
            double kap = 0.0;
            if (g2 > 1e-12) {
                // ∇·(∇φ/|∇φ|) = (|∇φ|² tr H − ∇φᵀ H ∇φ) / |∇φ|³
                const double num = px * px * (pyy + pzz) + py * py * (pxx + pzz) + pz * pz * (pxx + pyy) -
                                   2.0 * (px * py * pxy + px * pz * pxz + py * pz * pyz);
                kap = num / (g2 * std::sqrt(g2));
            }
            tmp(i, j, k) = float(std::clamp(kap, -kmax, kmax));
        }
    });
    // One smoothing pass over the band: each cell with its six neighbours in the band.
    parallel_rows(n.y, n.z, [&](int j, int k) {
        for (int i = 0; i < n.x; ++i) {
            if (!(std::abs(double(phi(i, j, k))) < band)) {
                kappa(i, j, k) = 0.0f;
                continue;
            }
            double s = 2.0 * tmp(i, j, k), w = 2.0;
            for (int a = 0; a < 3; ++a)
                for (int d = -1; d <= 1; d += 2) {
                    Index3 q{i, j, k};
                    q[a] += d;
                    if (q[a] < 0 || q[a] >= n[a] || !(std::abs(double(phi(q.x, q.y, q.z))) < band)) continue;
                    s += tmp(q.x, q.y, q.z);
                    w += 1.0;
                }
            kappa(i, j, k) = float(s / w);
        }
    });
}

}  // namespace flipsim
