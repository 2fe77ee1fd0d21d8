#include "flipsim/stages/extrapolate.h"

#include "flipsim/core/parallel.h"

namespace flipsim {

void extrapolate_velocity(int layers, const GridSpec& g, FaceFlags& valid, MacVelocity& vel,
                          Array3<uint8_t>& old) {
    for (int a = 0; a < 3; ++a) {
        const Index3 s = g.face_size(a);
        Array3<float>& u = vel[a];
        Array3<uint8_t>& fl = valid[a];
        for (int layer = 0; layer < layers; ++layer) {
            old = fl;
            parallel_rows(s.y, s.z, [&](int j, int k) {
                for (int i = 0; i < s.x; ++i) {
                    if (old(i, j, k)) continue;
                    double sum = 0;
                    int cnt = 0;
                    auto take = [&](int x, int y, int z) {
                        if (old.in_bounds(x, y, z) && old(x, y, z)) { sum += u(x, y, z); ++cnt; }
                    };
                    take(i - 1, j, k); take(i + 1, j, k);
                    take(i, j - 1, k); take(i, j + 1, k);
                    take(i, j, k - 1); take(i, j, k + 1);
                    if (cnt > 0) {
                        u(i, j, k) = float(sum / cnt);
                        fl(i, j, k) = 1;
                    }
                }
            });
        }
        // Faces no layer reached are far from the liquid; zero them so no stale value survives.
        parallel_for_each(u.count(), [&](size_t f) { if (!fl[f]) u[f] = 0.0f; }, 16384);
    }
}

void mark_fluid_faces(const CellLabels& labels, const FaceWeights& weights, const GridSpec& g,
                      FaceFlags& valid) {
    if (valid.u.size() != g.face_size(0)) valid.resize(g);
    for (int a = 0; a < 3; ++a) {
        const Index3 s = g.face_size(a);
        parallel_rows(s.y, s.z, [&](int j, int k) {
            for (int i = 0; i < s.x; ++i) {
                if (weights[a](i, j, k) <= 0.0f) { valid[a](i, j, k) = 1; continue; }
                Index3 lo{i, j, k};
                lo[a] -= 1;
                const bool below = lo[a] >= 0 && labels(lo.x, lo.y, lo.z) == kFluid;
                const bool above = Index3{i, j, k}[a] < g.n[a] && labels(i, j, k) == kFluid;
                valid[a](i, j, k) = (below || above) ? 1 : 0;
            }
        });
    }
}

}  // namespace flipsim
