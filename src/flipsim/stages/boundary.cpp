#include "flipsim/stages/boundary.h"

#include "flipsim/core/parallel.h"

namespace flipsim {

void close_domain_walls(const DomainSides& sides, FaceWeights& weights, MacVelocity* vel) {
    for (int a = 0; a < 3; ++a) {
        const Index3 fs = weights[a].size();
        const int b = (a + 1) % 3, c = (a + 2) % 3;
        for (int side = 0; side < 2; ++side) {
            if (sides.open[a][side]) continue;
            Index3 f;
            f[a] = side == 0 ? 0 : fs[a] - 1;
            for (f[c] = 0; f[c] < fs[c]; ++f[c])
                for (f[b] = 0; f[b] < fs[b]; ++f[b]) {
                    weights[a](f.x, f.y, f.z) = 0.0f;
                    if (vel) (*vel)[a](f.x, f.y, f.z) = 0.0f;
                }
        }
    }
}

FaceWeights domain_face_weights(const GridSpec& g) {
    FaceWeights w(g, 1.0f);
    close_domain_walls(DomainSides{}, w);
    return w;
}

void apply_solid_boundary(const FaceWeights& weights, MacVelocity& vel, FaceFlags* valid,
                          const MacVelocity* solid) {
    for (int a = 0; a < 3; ++a) {
        const Array3<float>& w = weights[a];
        Array3<float>& u = vel[a];
        const Array3<float>* us = solid ? &(*solid)[a] : nullptr;
        Array3<uint8_t>* fl = valid ? &(*valid)[a] : nullptr;
        parallel_for_each(w.count(), [&](size_t f) {
            if (w[f] <= 0.0f) {
                u[f] = us ? (*us)[f] : 0.0f;
                if (fl) (*fl)[f] = 1;
            }
        }, 16384);
    }
}

}  // namespace flipsim
