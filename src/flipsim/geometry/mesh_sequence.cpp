#include "flipsim/geometry/mesh_sequence.h"

#include <algorithm>
#include <cmath>

#include "flipsim/geometry/transform.h"

namespace flipsim {

void MeshSequence::frame_at(double t, size_t& k, double& a) const {
    const double f = std::max(0.0, t * fps);
    const double last = double(sdf.size() - 1);
    if (f >= last) {
        k = sdf.size() - 1;
        a = 0;
        return;
    }
    k = size_t(std::floor(f));
    a = f - double(k);
}

double MeshSequence::phi(const Vec3d& p, double t) const {
    size_t k;
    double a;
    frame_at(t, k, a);
    const double p0 = sdf[k]->sample(p);
    return a > 0 ? p0 + (sdf[k + 1]->sample(p) - p0) * a : p0;
}

double MeshSequence::dphi_dt(const Vec3d& p, double t) const {
    size_t k;
    double a;
    frame_at(t, k, a);
    if (k + 1 >= sdf.size()) return 0.0;
    return (sdf[k + 1]->sample(p) - sdf[k]->sample(p)) * fps;
}

Vec3d MeshSequence::surface_velocity(const Vec3d& p, double t) const {
    const Vec3d g = central_difference([&](const Vec3d& q) { return phi(q, t); }, p, 0.25 * sdf.front()->dx);
    const double l = length(g);
    return l > 0 ? g * (-dphi_dt(p, t) / l) : Vec3d();
}

std::vector<Vec3d> MeshSequence::vertices_at(double t) const {
    size_t k;
    double a;
    frame_at(t, k, a);
    std::vector<Vec3d> v = vertices[k];
    if (a > 0)
        for (size_t i = 0; i < v.size(); ++i) v[i] += (vertices[k + 1][i] - v[i]) * a;
    return v;
}

}  // namespace flipsim
