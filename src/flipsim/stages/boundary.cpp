#include "flipsim/stages/boundary.h"

#include <algorithm>
#include <limits>

#include "flipsim/core/parallel.h"

namespace flipsim {

InflowClips inflow_clips(const DomainSides& sides, const Vec3d& gravity, const Vec3d& domain_min, const Vec3d& domain_max) {
    InflowClips out;
    const double glen = length(gravity);
    if (!(glen > 0)) return out;
    const Vec3d up = gravity * (-1.0 / glen);
    double lowest = std::numeric_limits<double>::infinity();
    for (int c = 0; c < 8; ++c)
        lowest = std::min(lowest, dot(up, Vec3d(c & 1 ? domain_max.x : domain_min.x, c & 2 ? domain_max.y : domain_min.y,
                                                c & 4 ? domain_max.z : domain_min.z)));
    for (int a = 0; a < 3; ++a)
        for (int side = 0; side < 2; ++side) {
            const InflowSide& in = sides.inflow[a][side];
            if (in.on && in.level) out.side[a][side] = LevelClip{up, lowest + *in.level};
        }
    return out;
}

void close_domain_walls(const DomainSides& sides, FaceWeights& weights, MacVelocity* vel, const GridSpec* g,
                        const InflowClips* clips) {
    for (int a = 0; a < 3; ++a) {
        const Index3 fs = weights[a].size();
        const int b = (a + 1) % 3, c = (a + 2) % 3;
        for (int side = 0; side < 2; ++side) {
            if (sides.open[a][side]) continue;
            const InflowSide& in = sides.inflow[a][side];
            const std::optional<LevelClip>* clip = clips ? &clips->side[a][side] : nullptr;
            Index3 f;
            f[a] = side == 0 ? 0 : fs[a] - 1;
            for (f[c] = 0; f[c] < fs[c]; ++f[c])
                for (f[b] = 0; f[b] < fs[b]; ++f[b]) {
                    weights[a](f.x, f.y, f.z) = 0.0f;
                    if (!vel) continue;
                    float u = 0.0f;
                    if (in.on && g) {
                        const bool below = !clip || !*clip ||
                                           dot(g->face_center(a, f.x, f.y, f.z), (*clip)->up) <= (*clip)->level;
                        if (below) u = float(in.velocity[a]);
                    }
                    (*vel)[a](f.x, f.y, f.z) = u;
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
