#include "flipsim/stages/forces.h"

#include "flipsim/core/parallel.h"

namespace flipsim {

void add_body_force(const Vec3d& accel, double dt, const CellLabels& labels,
                    const FaceWeights& weights, const GridSpec& g, MacVelocity& vel) {
    for (int a = 0; a < 3; ++a) {
        const float dv = float(accel[a] * dt);
        if (dv == 0.0f) continue;
        const Index3 s = g.face_size(a);
        Array3<float>& u = vel[a];
        const Array3<float>& w = weights[a];
        parallel_rows(s.y, s.z, [&](int j, int k) {
            for (int i = 0; i < s.x; ++i) {
                if (w(i, j, k) <= 0.0f) continue;
                Index3 lo{i, j, k};
                lo[a] -= 1;  // the cell below the face along its normal; (i,j,k) is the one above
                const bool below = lo[a] >= 0 && labels(lo.x, lo.y, lo.z) == kFluid;
                const bool above = Index3{i, j, k}[a] < g.n[a] && labels(i, j, k) == kFluid;
                if (below || above) u(i, j, k) += dv;
            }
        });
    }
}

}  // namespace flipsim
