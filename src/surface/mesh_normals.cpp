#include "surface/mesh_normals.h"

#include <cmath>


namespace flipsim::surface {

namespace {
using P3 = std::array<float, 3>;
}  // namespace

double mesh_volume(const SurfaceMesh& m) {
    double v = 0;
    for (const auto& t : m.triangles) {
        const P3& a = m.positions[t[0]];
        const P3& b = m.positions[t[1]];
        const P3& c = m.positions[t[2]];
        v += (double(a[0]) * (double(b[1]) * c[2] - double(b[2]) * c[1]) -
              double(a[1]) * (double(b[0]) * c[2] - double(b[2]) * c[0]) +
              double(a[2]) * (double(b[0]) * c[1] - double(b[1]) * c[0])) / 6.0;
    }
    return v;
}

void compute_normals(SurfaceMesh& m) {
    std::vector<std::array<double, 3>> acc(m.positions.size(), {0, 0, 0});
    for (const auto& t : m.triangles) {
        const P3& p0 = m.positions[t[0]];
        const P3& p1 = m.positions[t[1]];
        const P3& p2 = m.positions[t[2]];
        const double u[3] = {double(p1[0]) - p0[0], double(p1[1]) - p0[1], double(p1[2]) - p0[2]};
        const double w[3] = {double(p2[0]) - p0[0], double(p2[1]) - p0[1], double(p2[2]) - p0[2]};
        const double n[3] = {u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2], u[0] * w[1] - u[1] * w[0]};
        for (uint32_t v : t)
            for (int a = 0; a < 3; ++a) acc[v][size_t(a)] += n[a];
    }
    m.normals.resize(m.positions.size());
    for (size_t i = 0; i < acc.size(); ++i) {
        const double l = std::sqrt(acc[i][0] * acc[i][0] + acc[i][1] * acc[i][1] + acc[i][2] * acc[i][2]);
        const double s = l > 0 ? 1.0 / l : 0.0;
        m.normals[i] = {float(acc[i][0] * s), float(acc[i][1] * s), float(acc[i][2] * s)};
    }
}

}  // namespace flipsim::surface
