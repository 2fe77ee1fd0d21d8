#include "flipsim/stages/push_out.h"

#include "flipsim/core/parallel.h"

namespace flipsim {

PushOutStats push_out_of_solids(const GridSpec& g, double margin, Particles& p) {
    const Vec3d lo = g.origin + Vec3d(margin, margin, margin);
    const Vec3d hi = g.max_corner() - Vec3d(margin, margin, margin);
    float* pos[3] = {p.x.data(), p.y.data(), p.z.data()};
    float* vel[3] = {p.vx.data(), p.vy.data(), p.vz.data()};
    const double pushed = parallel_sum(p.size(), [&](size_t i) {
        bool moved = false;
        for (int a = 0; a < 3; ++a) {
            const double x = pos[a][i];
            if (x < lo[a] || x != x) {  // NaN positions are put on the wall rather than lost
                pos[a][i] = float(lo[a]);
                if (vel[a][i] < 0 || vel[a][i] != vel[a][i]) vel[a][i] = 0;
                moved = true;
            } else if (x > hi[a]) {
                pos[a][i] = float(hi[a]);
                if (vel[a][i] > 0) vel[a][i] = 0;
                moved = true;
            }
        }
        return moved ? 1.0 : 0.0;
    }, 4096);
    return {size_t(pushed)};
}

}  // namespace flipsim
