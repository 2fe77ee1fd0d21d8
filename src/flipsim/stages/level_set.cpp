#include "flipsim/stages/level_set.h"

#include <algorithm>
#include <cmath>

#include "flipsim/core/parallel.h"

namespace flipsim {

void build_liquid_phi(const Particles& p, const ParticleBins& bins, const CellLabels& labels,
                      const GridSpec& g, const LevelSetParams& prm, Array3<float>& phi) {
    if (phi.size() != g.n) phi.resize(g.n);
    const double R = prm.kernel_radius * g.dx, R2 = R * R, r = prm.particle_radius * g.dx;
    const int reach = int(std::ceil(prm.kernel_radius + 0.5));
    const Index3 n = g.n;
    parallel_rows(n.y, n.z, [&](int j, int k) {
        for (int i = 0; i < n.x; ++i) {
            const bool fluid = labels(i, j, k) == kFluid;
            bool band = false;
            for (int dk = -1; dk <= 1 && !band; ++dk)
                for (int dj = -1; dj <= 1 && !band; ++dj)
                    for (int di = -1; di <= 1 && !band; ++di) {
                        const int a = i + di, b = j + dj, c = k + dk;
                        if (!labels.in_bounds(a, b, c)) continue;
                        band = (labels(a, b, c) == kFluid) != fluid;
                    }
            if (!band) {
                phi(i, j, k) = float((fluid ? -kFar : kFar) * g.dx);
                continue;
            }
            const Vec3d x = g.cell_center(i, j, k);
            double sw = 0, sx = 0, sy = 0, sz = 0;
            for (int c = std::max(k - reach, 0); c <= std::min(k + reach, n.z - 1); ++c)
                for (int b = std::max(j - reach, 0); b <= std::min(j + reach, n.y - 1); ++b) {
                    const uint32_t qb = bins.begin(g.cell_index(std::max(i - reach, 0), b, c));
                    const uint32_t qe = bins.end(g.cell_index(std::min(i + reach, n.x - 1), b, c));
                    for (uint32_t q = qb; q < qe; ++q) {
                        const double ddx = p.x[q] - x.x, ddy = p.y[q] - x.y, ddz = p.z[q] - x.z;
                        const double d2 = ddx * ddx + ddy * ddy + ddz * ddz;
                        if (d2 >= R2) continue;
                        const double s = 1.0 - d2 / R2;
                        const double w = s * s * s;
                        sw += w; sx += w * p.x[q]; sy += w * p.y[q]; sz += w * p.z[q];
                    }
                }
            double v = kFar * g.dx;
            if (sw > 0) {
                const Vec3d mean(sx / sw, sy / sw, sz / sw);
                v = std::min(length(x - mean) - r, kFar * g.dx);
            }
            phi(i, j, k) = float(v);
        }
    });
}

double liquid_volume(const Array3<float>& phi, const GridSpec& g) {
    const double inv = 1.0 / g.dx, cell = g.dx * g.dx * g.dx;
    return cell * parallel_sum(phi.count(), [&](size_t c) {
        return std::clamp(0.5 - double(phi[c]) * inv, 0.0, 1.0);
    });
}

}  // namespace flipsim
