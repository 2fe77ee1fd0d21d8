#include "surface/sheets.h"

#include <algorithm>
#include <cmath>

#include "flipsim/geometry/transform.h"

namespace flipsim::surface {

bool smallest_eigen(const double a[6], double& lo, double& mid, double& hi, Vec3d& v) {
    const double p1 = a[3] * a[3] + a[4] * a[4] + a[5] * a[5];
    const double q = (a[0] + a[1] + a[2]) / 3.0;
    const double d0 = a[0] - q, d1 = a[1] - q, d2 = a[2] - q;
    const double p2 = d0 * d0 + d1 * d1 + d2 * d2 + 2.0 * p1;
    if (!(p2 > 1e-30 * q * q) || !(p2 > 0.0)) return false;
    const double p = std::sqrt(p2 / 6.0);
    // B = (A − qI) / p has eigenvalues 2cos(φ + 2πk/3), φ = acos(det(B) / 2) / 3 in [0, π/3].
    const double b0 = d0 / p, b1 = d1 / p, b2 = d2 / p, b01 = a[3] / p, b02 = a[4] / p, b12 = a[5] / p;
    const double det = b0 * (b1 * b2 - b12 * b12) - b01 * (b01 * b2 - b12 * b02) + b02 * (b01 * b12 - b1 * b02);
    const double phi = std::acos(std::clamp(0.5 * det, -1.0, 1.0)) / 3.0, kPi = 3.14159265358979323846;
    hi = q + 2.0 * p * std::cos(phi);
    lo = q + 2.0 * p * std::cos(phi + 2.0 * kPi / 3.0);
    mid = 3.0 * q - hi - lo;
    // Near a repeated eigenvalue acos loses half the digits (√ε relative), so lo counts as
    // simple only clear of that. Its eigenvector is then the largest cross product of two rows
    // of A − lo I, which has rank 2.
    if (!(mid - lo > 1e-6 * std::max(std::abs(hi), std::abs(lo)))) return false;
    const Vec3d r0(a[0] - lo, a[3], a[4]), r1(a[3], a[1] - lo, a[5]), r2(a[4], a[5], a[2] - lo);
    const Vec3d c[3] = {cross(r0, r1), cross(r0, r2), cross(r1, r2)};
    int best = 0;
    double len2 = dot(c[0], c[0]);
    for (int m = 1; m < 3; ++m)
        if (const double l = dot(c[m], c[m]); l > len2) { len2 = l; best = m; }
    if (!(len2 > 0.0)) return false;
    v = c[best] * (1.0 / std::sqrt(len2));
    return true;
}

SheetFrame sheet_frame(const float* ex, const float* ey, const float* ez, size_t n, float inv_R2) {
    float moments[11];
    kernel_moments_at(ex, ey, ez, n, inv_R2, moments);
    return sheet_frame(moments);
}

SheetFrame sheet_frame(const float s[11]) {
    SheetFrame f;
    const double w = s[0];
    if (s[10] < float(kSheetMinParticles) || !(w > 0.0)) return f;
    const double m[3] = {s[1] / w, s[2] / w, s[3] / w};
    const double cov[6] = {s[4] / w - m[0] * m[0], s[5] / w - m[1] * m[1], s[6] / w - m[2] * m[2],
                           s[7] / w - m[0] * m[1], s[8] / w - m[0] * m[2], s[9] / w - m[1] * m[2]};
    double lo = 0, mid = 0, hi = 0;
    Vec3d normal;
    if (!smallest_eigen(cov, lo, mid, hi, normal) || !(mid > 0.0) || mid < kSheetMid * hi) return f;
    const double r = std::clamp((kSheetHi - std::max(lo, 0.0) / mid) / (kSheetHi - kSheetLo), 0.0, 1.0);
    f.normal = normal;
    f.beta = 1.0 - r * (1.0 - kSheetBeta);
    return f;
}

double sheet_phi(const ParticlePhi& kernel, const KernelSum& ks, const Vec3d& x, const SheetFrame& f, double far) {
    double t = 0.0;
    const double iso = kernel.phi(ks, x, &t);
    if (f.beta >= 1.0 || !(t < 1.0) || !(ks.w > 0.0)) return iso;
    const double fade = std::clamp((1.0 - t) / 0.4, 0.0, 1.0);  // 1 up to t = 0.6, 0 at t = 1
    const double beta = 1.0 - fade * (1.0 - f.beta);
    const Vec3d d(ks.x / ks.w - x.x, ks.y / ks.w - x.y, ks.z / ks.w - x.z);  // x̄ − x
    const double along = dot(d, f.normal);
    const double tang = std::sqrt(std::max(dot(d, d) - along * along, 0.0));
    const double slack = kernel.radius(0.0);
    const double eff = tang <= slack ? beta * tang : tang - (1.0 - beta) * slack;
    return std::min(std::sqrt(along * along + eff * eff) - kernel.radius(t), far);
}

}  // namespace flipsim::surface
