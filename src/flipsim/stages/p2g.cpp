#include "flipsim/stages/p2g.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include "flipsim/core/parallel.h"

namespace flipsim {

namespace {
constexpr int kTile = 8;  // face rows per tile along y and z
}  // namespace

// One pass over the particles for all three components: a tile of face rows [y0,y1)x[z0,z1)
// gathers the particles of the cells that can reach any of its faces (one cell of halo on
// each side) and scatters each into the tile-local sums of every component it reaches. Per
// face the particles are added in the same (cell, then bin) order whatever the tiling, so the
// result does not depend on the thread count.
void particles_to_grid(const Particles& p, const ParticleBins& bins, const GridSpec& g,
                       MacVelocity& vel, FaceFlags& valid) {
    if (vel.u.size() != g.face_size(0)) vel.resize(g);
    if (valid.u.size() != g.face_size(0)) valid.resize(g);
    const Index3 n = g.n;
    const int tiles_y = (n.y + 1 + kTile - 1) / kTile, tiles_z = (n.z + 1 + kTile - 1) / kTile;
    const double inv_dx = 1.0 / g.dx;

    parallel_for_each(size_t(tiles_y) * size_t(tiles_z), [&](size_t t) {
        const int y0 = int(t % size_t(tiles_y)) * kTile, z0 = int(t / size_t(tiles_y)) * kTile;
        thread_local std::vector<double> acc[3];
        int ya[3], za[3], ty[3], tz[3], fx[3];
        for (int a = 0; a < 3; ++a) {
            const Index3 fs = g.face_size(a);
            ya[a] = std::min(y0 + kTile, fs.y);
            za[a] = std::min(z0 + kTile, fs.z);
            ty[a] = std::max(ya[a] - y0, 0);
            tz[a] = std::max(za[a] - z0, 0);
            fx[a] = fs.x;
            acc[a].assign(size_t(fs.x) * size_t(ty[a]) * size_t(tz[a]) * 2, 0.0);
        }
        const int cy0 = std::max(y0 - 1, 0), cy1 = std::min(y0 + kTile + 1, n.y);
        const int cz0 = std::max(z0 - 1, 0), cz1 = std::min(z0 + kTile + 1, n.z);
        for (int ck = cz0; ck < cz1; ++ck)
            for (int cj = cy0; cj < cy1; ++cj) {
                const uint32_t b = bins.begin(g.cell_index(0, cj, ck));
                const uint32_t e = bins.end(g.cell_index(n.x - 1, cj, ck));
                for (uint32_t q = b; q < e; ++q) {
                    const double Xc = (p.x[q] - g.origin.x) * inv_dx;
                    const double Yc = (p.y[q] - g.origin.y) * inv_dx;
                    const double Zc = (p.z[q] - g.origin.z) * inv_dx;
                    const double vq[3] = {p.vx[q], p.vy[q], p.vz[q]};
                    for (int a = 0; a < 3; ++a) {
                        if (ty[a] == 0 || tz[a] == 0) continue;
                        // Face a sits at the cell centre on the other two axes.
                        const double X = Xc - (a == 0 ? 0.0 : 0.5);
                        const double Y = Yc - (a == 1 ? 0.0 : 0.5);
                        const double Z = Zc - (a == 2 ? 0.0 : 0.5);
                        const int bx = int(std::floor(X)), by = int(std::floor(Y)), bz = int(std::floor(Z));
                        if (bz + 1 < z0 || bz >= za[a] || by + 1 < y0 || by >= ya[a]) continue;
                        const double fxx = X - bx, fy = Y - by, fz = Z - bz;
                        const double wx[2] = {1 - fxx, fxx}, wy[2] = {1 - fy, fy}, wz[2] = {1 - fz, fz};
                        const double v = vq[a];
                        for (int dk = 0; dk < 2; ++dk) {
                            const int iz = bz + dk;
                            if (iz < z0 || iz >= za[a]) continue;
                            for (int dj = 0; dj < 2; ++dj) {
                                const int iy = by + dj;
                                if (iy < y0 || iy >= ya[a]) continue;
                                const double wyz = wy[dj] * wz[dk];
                                double* row = &acc[a][(size_t(iy - y0) + size_t(ty[a]) * size_t(iz - z0)) *
                                                      size_t(fx[a]) * 2];
                                for (int di = 0; di < 2; ++di) {
                                    const int ix = bx + di;
                                    if (ix < 0 || ix >= fx[a]) continue;
                                    const double w = wx[di] * wyz;
                                    row[2 * ix] += w * v;
                                    row[2 * ix + 1] += w;
                                }
                            }
                        }
                    }
                }
            }
        for (int a = 0; a < 3; ++a)
            for (int k = z0; k < za[a]; ++k)
                for (int j = y0; j < ya[a]; ++j) {
                    const double* row = &acc[a][(size_t(j - y0) + size_t(ty[a]) * size_t(k - z0)) * size_t(fx[a]) * 2];
                    for (int i = 0; i < fx[a]; ++i) {
                        const double w = row[2 * i + 1];
                        // Tiny weights come from particles almost a cell away; treat them as unknown.
                        const bool ok = w > 1e-6;
                        vel[a](i, j, k) = ok ? float(row[2 * i] / w) : 0.0f;
                        valid[a](i, j, k) = ok ? 1 : 0;
                    }
                }
    }, 1);
}

}  // namespace flipsim
