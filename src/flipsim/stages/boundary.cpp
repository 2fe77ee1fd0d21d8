#include "flipsim/stages/boundary.h"

#include "flipsim/core/parallel.h"

namespace flipsim {

FaceWeights domain_face_weights(const GridSpec& g) {
    FaceWeights w(g, 1.0f);
    for (int a = 0; a < 3; ++a) {
        const Index3 s = g.face_size(a);
        Array3<float>& arr = w[a];
        for (int k = 0; k < s.z; ++k)
            for (int j = 0; j < s.y; ++j)
                for (int i = 0; i < s.x; ++i) {
                    const int idx = a == 0 ? i : (a == 1 ? j : k);
                    if (idx == 0 || idx == s[a] - 1) arr(i, j, k) = 0.0f;
                }
    }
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
