#include "flipsim/stages/p2g.h"

#include <cmath>
#include <vector>

#include "flipsim/core/parallel.h"

namespace flipsim {

namespace {
constexpr int kTile = 8;  // face rows per tile along y and z

void p2g_component(int a, const Particles& p, const ParticleBins& bins, const GridSpec& g,
                   Array3<float>& out, Array3<uint8_t>& valid) {
    const Index3 fs = g.face_size(a);
    const int tiles_y = (fs.y + kTile - 1) / kTile, tiles_z = (fs.z + kTile - 1) / kTile;
    const double inv_dx = 1.0 / g.dx;
    Vec3d off(0.5, 0.5, 0.5);
    off[a] = 0.0;
    const std::vector<float>& vel = p.channel(3 + a);

    parallel_for_each(size_t(tiles_y) * size_t(tiles_z), [&](size_t t) {
        const int y0 = int(t % size_t(tiles_y)) * kTile, z0 = int(t / size_t(tiles_y)) * kTile;
        const int y1 = std::min(y0 + kTile, fs.y), z1 = std::min(z0 + kTile, fs.z);
        const int ty = y1 - y0, tz = z1 - z0;
        thread_local std::vector<double> acc;
        acc.assign(size_t(fs.x) * size_t(ty) * size_t(tz) * 2, 0.0);
        // Cells whose particles can reach faces [y0,y1)x[z0,z1): one below, one above unless
        // the axis is the face normal (then the face index equals the upper cell index).
        const int cy0 = std::max(y0 - 1, 0), cy1 = std::min(y1 + (a == 1 ? 0 : 1), g.n.y);
        const int cz0 = std::max(z0 - 1, 0), cz1 = std::min(z1 + (a == 2 ? 0 : 1), g.n.z);
        for (int ck = cz0; ck < cz1; ++ck)
            for (int cj = cy0; cj < cy1; ++cj) {
                const uint32_t b = bins.begin(g.cell_index(0, cj, ck));
                const uint32_t e = bins.end(g.cell_index(g.n.x - 1, cj, ck));
                for (uint32_t q = b; q < e; ++q) {
                    const double X = (p.x[q] - g.origin.x) * inv_dx - off.x;
                    const double Y = (p.y[q] - g.origin.y) * inv_dx - off.y;
                    const double Z = (p.z[q] - g.origin.z) * inv_dx - off.z;
                    const int bx = int(std::floor(X)), by = int(std::floor(Y)), bz = int(std::floor(Z));
                    const double fx = X - bx, fy = Y - by, fz = Z - bz;
                    const double wx[2] = {1 - fx, fx}, wy[2] = {1 - fy, fy}, wz[2] = {1 - fz, fz};
                    const double v = vel[q];
                    for (int dk = 0; dk < 2; ++dk) {
                        const int iz = bz + dk;
                        if (iz < z0 || iz >= z1) continue;
                        for (int dj = 0; dj < 2; ++dj) {
                            const int iy = by + dj;
                            if (iy < y0 || iy >= y1) continue;
                            const double wyz = wy[dj] * wz[dk];
                            double* row = &acc[(size_t(iy - y0) + size_t(ty) * size_t(iz - z0)) *
                                               size_t(fs.x) * 2];
                            for (int di = 0; di < 2; ++di) {
                                const int ix = bx + di;
                                if (ix < 0 || ix >= fs.x) continue;
                                const double w = wx[di] * wyz;
                                row[2 * ix] += w * v;
                                row[2 * ix + 1] += w;
                            }
                        }
                    }
                }
            }
        for (int k = z0; k < z1; ++k)
            for (int j = y0; j < y1; ++j) {
                const double* row = &acc[(size_t(j - y0) + size_t(ty) * size_t(k - z0)) * size_t(fs.x) * 2];
                for (int i = 0; i < fs.x; ++i) {
                    const double w = row[2 * i + 1];
                    // Tiny weights come from particles almost a cell away; treat them as unknown.
                    const bool ok = w > 1e-6;
                    out(i, j, k) = ok ? float(row[2 * i] / w) : 0.0f;
                    valid(i, j, k) = ok ? 1 : 0;
                }
            }
    }, 1);
}
}  // namespace

void particles_to_grid(const Particles& p, const ParticleBins& bins, const GridSpec& g,
                       MacVelocity& vel, FaceFlags& valid) {
    if (vel.u.size() != g.face_size(0)) vel.resize(g);
    if (valid.u.size() != g.face_size(0)) valid.resize(g);
    for (int a = 0; a < 3; ++a) p2g_component(a, p, bins, g, vel[a], valid[a]);
}

}  // namespace flipsim
