#include "flipsim/stages/friction.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "flipsim/core/parallel.h"
#include "flipsim/grid/sample.h"

namespace flipsim {

bool FrictionParams::any() const {
    return domain > 0 || std::any_of(obstacles.begin(), obstacles.end(), [](double x) { return x > 0; });
}

void apply_friction(const FrictionParams& f, const SolidStep& solids, const DomainSides& sides, const FaceWeights& weights,
                    const FaceFlags& valid, const GridSpec& g, const Vec3d& gravity, double dt, MacVelocity& vel,
                    MacVelocity& before) {
    if (!f.any()) return;
    before = vel;
    const double dx = g.dx;
    const Vec3d lo = g.origin, hi = g.max_corner();
    const double h = 0.05 * dx;
    for (int a = 0; a < 3; ++a) {
        Array3<float>& u = vel[a];
        const Index3 fs = u.size();
        parallel_rows(fs.y, fs.z, [&](int j, int k) {
            for (int i = 0; i < fs.x; ++i) {
                if (!valid[a](i, j, k) || !(weights[a](i, j, k) > 0.0f)) continue;
                Vec3d p = g.origin + Vec3d(i + 0.5, j + 0.5, k + 0.5) * dx;
                p[a] -= 0.5 * dx;
                // The nearest solid within a cell: a closed domain side, or an obstacle.
                double best = dx, coeff = 0;
                Vec3d n, us;
                if (f.domain > 0)
                    for (int b = 0; b < 3; ++b)
                        for (int side = 0; side < 2; ++side) {
                            if (b == a || sides.open[b][side] || sides.inflow[b][side].on) continue;
                            const double d = side == 0 ? p[b] - lo[b] : hi[b] - p[b];
                            if (d < best) {
                                best = d;
                                coeff = f.domain;
                                n = {};
                                n[b] = side == 0 ? 1.0 : -1.0;
                                us = {};
                            }
                        }
                if (!solids.empty() && solids.may_touch(p, p, dx)) {
                    const int o = solids.nearest_index(p);
                    if (o >= 0 && f.obstacles[size_t(o)] > 0) {
                        const double d = solids.phi_of(size_t(o), p);
                        if (d < best && d > -0.5 * dx) {
                            best = d;
                            coeff = f.obstacles[size_t(o)];
                            n = solids.normal(p, h);
                            us = solids.velocity(p);
                        }
                    }
                }
                if (!(coeff > 0)) continue;
                const Vec3d rel = sample_velocity(before, g, p) - us;
                const double un = dot(rel, n);
                const Vec3d ut = rel - n * un;
                const double st = length(ut);
                if (!(st > 0)) continue;
                const double cut = coeff >= 1.0 ? std::numeric_limits<double>::infinity()
                                                : coeff / (1.0 - coeff) * (std::max(0.0, -dot(gravity, n)) * dt + std::abs(un));
                const double keep = std::max(0.0, 1.0 - cut / st);
                u(i, j, k) = float(double(before[a](i, j, k)) - (1.0 - keep) * ut[a]);
            }
        });
    }
}

}  // namespace flipsim
