#include "flipsim/stages/surface_tension.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include "flipsim/core/parallel.h"
#include "flipsim/grid/cell_box.h"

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
    kappa.fill(0.0f);
    // The work is confined to the box of the cells near the surface (grown by what the smoothing
    // and the stencils reach), a small part of the grid in most scenes.
    const float reach = float(band + (smoothing + 2) * dx);
    const CellBox near = cell_box(phi_in, [&](float v) { return std::abs(v) < reach; }, smoothing + 2);
    if (near.empty()) return;  // no surface
    const Index3 lo = near.lo, hi = near.hi;  // [lo, hi)
    auto in_box = [&](auto&& body) {
        parallel_rows(hi.y - lo.y, hi.z - lo.z, [&](int j, int k) {
            for (int i = lo.x; i < hi.x; ++i) body(i, lo.y + j, lo.z + k);
        });
    };
    // The level set smoothed first: [1 2 1]/4 along each axis (mirrored at the sides), in
    // `smoothing` passes, ping-ponging between tmp and kappa. A pass moves a sphere's zero level
    // out by dx²/(2R) and damps a ripple three cells long, whose curvature rivals a drop's, 4³
    // times: the particle-held surface has such ripples. Beyond the box φ is read as it is.
    Array3<float>* src = &tmp;
    Array3<float>* dst = &kappa;
    in_box([&](int i, int j, int k) { tmp(i, j, k) = phi_in(i, j, k); });
    for (int pass = 0; pass < smoothing; ++pass)
        for (int a = 0; a < 3; ++a) {
            const Array3<float>& from = *src;
            Array3<float>& to = *dst;
            in_box([&](int i, int j, int k) {
                Index3 l{i, j, k}, h{i, j, k};
                l[a] = std::max(lo[a], l[a] - 1);
                h[a] = std::min(hi[a] - 1, h[a] + 1);
                to(i, j, k) = 0.25f * (from(l.x, l.y, l.z) + 2.0f * from(i, j, k) + from(h.x, h.y, h.z));
            });
            std::swap(src, dst);
        }
    const Array3<float>& phi = *src;
    Array3<float>& raw = *dst;  // the unsmoothed curvature, then smoothed into kappa
    // φ with the box's sides mirrored (the domain's, where the box reaches them).
    auto at = [&](int i, int j, int k) {
        i = i < lo.x ? lo.x : (i >= hi.x ? hi.x - 1 : i);
        j = j < lo.y ? lo.y : (j >= hi.y ? hi.y - 1 : j);
        k = k < lo.z ? lo.z : (k >= hi.z ? hi.z - 1 : k);
        return double(phi(i, j, k));
    };
    in_box([&](int i, int j, int k) {
        const double p = at(i, j, k);
        if (!(std::abs(p) < band)) {
            raw(i, j, k) = 0.0f;
            return;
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
        raw(i, j, k) = float(std::clamp(kap, -kmax, kmax));
    });
    // Then κ smoothed over the cells within a cell of the surface only (each with its six
    // neighbours there), kCurvatureSmoothingKappa passes: that averages along the surface, where
    // the ripples are, and not across it, where the level sets of a moving surface carry less of
    // its shape (smoothing over the whole 3-cell band made a drop's period 21 % long at 8 cells).
    const int kappa_passes = kCurvatureSmoothingKappa;
    const double sband = dx;
    Array3<float>* from = &raw;
    Array3<float>* to = &raw == &kappa ? &tmp : &kappa;
    for (int pass = 0; pass < kappa_passes; ++pass) {
        const Array3<float>& rr = *from;
        Array3<float>& out = *to;
        in_box([&](int i, int j, int k) {
            if (!(std::abs(double(phi_in(i, j, k))) < sband)) {
                out(i, j, k) = rr(i, j, k);
                return;
            }
            double s = 2.0 * rr(i, j, k), w = 2.0;
            for (int a = 0; a < 3; ++a)
                for (int d = -1; d <= 1; d += 2) {
                    Index3 q{i, j, k};
                    q[a] += d;
                    if (q[a] < lo[a] || q[a] >= hi[a] || !(std::abs(double(phi_in(q.x, q.y, q.z))) < sband)) continue;
                    s += rr(q.x, q.y, q.z);
                    w += 1.0;
                }
            out(i, j, k) = float(s / w);
        });
        std::swap(from, to);
    }
    if (from != &kappa) {
        kappa.fill(0.0f);
        const Array3<float>& f = *from;
        in_box([&](int i, int j, int k) { kappa(i, j, k) = f(i, j, k); });
    }
}

}  // namespace flipsim
