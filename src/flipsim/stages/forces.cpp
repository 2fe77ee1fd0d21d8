#include "flipsim/stages/forces.h"

#include <cmath>

#include "flipsim/core/parallel.h"

namespace flipsim {

namespace {

/// Calls f(a, i, j, k) for every open face of component a next to at least one FLUID cell.
template <class F>
void for_each_wet_face(int a, const CellLabels& labels, const FaceWeights& weights, const GridSpec& g, F&& f) {
    const Index3 s = g.face_size(a);
    const Array3<float>& w = weights[a];
    parallel_rows(s.y, s.z, [&](int j, int k) {
        for (int i = 0; i < s.x; ++i) {
            if (w(i, j, k) <= 0.0f) continue;
            Index3 lo{i, j, k};
            lo[a] -= 1;  // the cell below the face along its normal; (i,j,k) is the one above
            const bool below = lo[a] >= 0 && labels(lo.x, lo.y, lo.z) == kFluid;
            const bool above = Index3{i, j, k}[a] < g.n[a] && labels(i, j, k) == kFluid;
            if (below || above) f(i, j, k);
        }
    });
}

}  // namespace

void add_body_force(const Vec3d& accel, double dt, const CellLabels& labels,
                    const FaceWeights& weights, const GridSpec& g, MacVelocity& vel) {
    for (int a = 0; a < 3; ++a) {
        const float dv = float(accel[a] * dt);
        if (dv == 0.0f) continue;
        Array3<float>& u = vel[a];
        for_each_wet_face(a, labels, weights, g, [&](int i, int j, int k) { u(i, j, k) += dv; });
    }
}

Vec3d ForceField::acceleration(const Vec3d& x) const {
    if (kind == ForceKind::Drag || !acts_at(x)) return {};
    Vec3d dir;
    double r = 0;
    if (kind == ForceKind::Point) {
        dir = center - x;
        r = length(dir);
    } else {
        const Vec3d d = x - center;
        const Vec3d radial = d - axis * dot(d, axis);
        r = length(radial);
        dir = cross(axis, radial);
    }
    // At the centre (or on the axis) the direction is undefined: no force there.
    const double len = length(dir);
    if (!(len > 1e-12)) return {};
    const double f = falloff > 0 ? std::max(0.0, 1.0 - r / falloff) : 1.0;
    return dir * (strength * f / len);
}

void apply_force_fields(const std::vector<ForceField>& fields, double t, double dt, const CellLabels& labels,
                        const FaceWeights& weights, const GridSpec& g, MacVelocity& vel) {
    for (const ForceField& field : fields) {
        if (!field.active(t)) continue;
        for (int a = 0; a < 3; ++a) {
            Array3<float>& u = vel[a];
            if (field.kind == ForceKind::Drag) {
                const double keep = std::exp(-field.rate * dt);
                const double wind = field.wind[a];
                for_each_wet_face(a, labels, weights, g, [&](int i, int j, int k) {
                    if (!field.acts_at(g.face_center(a, i, j, k))) return;
                    u(i, j, k) = float(wind + (double(u(i, j, k)) - wind) * keep);
                });
            } else {
                for_each_wet_face(a, labels, weights, g, [&](int i, int j, int k) {
                    u(i, j, k) += float(field.acceleration(g.face_center(a, i, j, k))[a] * dt);
                });
            }
        }
    }
}

}  // namespace flipsim
