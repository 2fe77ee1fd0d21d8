#include "flipsim/stages/p2g.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include "flipsim/core/parallel.h"
#include "flipsim/simd/particle_kernels.h"
#include "flipsim/simd/simd.h"

namespace flipsim {

namespace {
// Face rows per tile along y and z. A tile also reads a halo of one cell row on each side:
// 16 x 16 reads 1.27 times the particles, 8 x 16 (before) 1.41 times; P2G 8 % faster in the
// 64³ splash, and at 64³ still 25 tiles for the threads to share.
constexpr int kTileY = 16, kTileZ = 16;

/// Lower sample index and weight fraction along one axis of a particle at X (grid units on
/// that lattice), clamped so that even a particle just outside the domain writes only into the
/// tile's padded buffer; its weight then lands on faces outside the grid, which are dropped.
inline void lower_sample(float X, int faces, int& b, float& f) {
    X = std::clamp(X, -1.0f, float(faces));
    // Floor by truncation (std::floor is a library call without SSE4.1): X + 2 >= 1, and in
    // double the sum is exact for any float X, so truncating it is exactly floor(X) + 2.
    b = std::min(int(double(X) + 2.0) - 2, faces - 1);
    f = X - float(b);
}

/// The scalar reference of simd::p2g_scatter: particles [b, e) into the tile's buffers.
void scatter_scalar(const simd::P2GTile& t, uint32_t b, uint32_t e) {
    for (uint32_t q = b; q < e; ++q) {
        const float Xc[3] = {(t.x[q] - t.origin[0]) * t.inv_dx, (t.y[q] - t.origin[1]) * t.inv_dx,
                             (t.z[q] - t.origin[2]) * t.inv_dx};
        const float vq[3] = {t.vx[q], t.vy[q], t.vz[q]};
        // Per axis: the lower sample on the face lattice (offset 0, n + 1 samples) and on the
        // cell-centre lattice (offset ½, n samples); component a uses the face lattice along a
        // and the centre lattice along the other two.
        int bf[3], bc[3];
        float ff[3], fc[3];
        for (int d = 0; d < 3; ++d) {
            lower_sample(Xc[d], t.n[d] + 1, bf[d], ff[d]);
            lower_sample(Xc[d] - 0.5f, t.n[d], bc[d], fc[d]);
        }
        for (int a = 0; a < 3; ++a) {
            if (!t.has(a)) continue;
            int bi[3];
            float fr[3];
            for (int d = 0; d < 3; ++d) {
                bi[d] = d == a ? bf[d] : bc[d];
                fr[d] = d == a ? ff[d] : fc[d];
            }
            float* corner = t.corner(a, bi);
            if (!corner) continue;
            float gs[3];
            if (t.affine[0]) simd::affine_step(t, a, q, t.dx, gs);
            simd::add_rows_scalar(t, a, corner, fr, vq[a], t.affine[0] ? gs : nullptr);
        }
    }
}
}  // namespace

// One pass over the particles for all three components: a tile of face rows [y0,y1)x[z0,z1)
// gathers the particles of the cells that can reach any of its faces (one cell of halo on
// each side) and scatters each into a tile-local buffer padded by one face on every side, so
// the 2x2x2 stencil needs no bounds tests. Per face the particles are added in the same
// (cell, then bin) order whatever the tiling, so the result does not depend on the thread
// count. Sums are single precision: a face gathers a few dozen weights at most.
void particles_to_grid(const Particles& p, const ParticleBins& bins, const GridSpec& g,
                       MacVelocity& vel, FaceFlags& valid, MacArrays<float>* weight_sums) {
    if (vel.u.size() != g.face_size(0)) vel.resize(g);
    if (weight_sums && weight_sums->u.size() != g.face_size(0)) weight_sums->resize(g);
    if (valid.u.size() != g.face_size(0)) valid.resize(g);
    const Index3 n = g.n;
    const int tiles_y = (n.y + 1 + kTileY - 1) / kTileY, tiles_z = (n.z + 1 + kTileZ - 1) / kTileZ;
    const float inv_dx = float(1.0 / g.dx);
    const float origin[3] = {float(g.origin.x), float(g.origin.y), float(g.origin.z)};

    parallel_for_each(size_t(tiles_y) * size_t(tiles_z), [&](size_t t) {
        const int y0 = int(t % size_t(tiles_y)) * kTileY, z0 = int(t / size_t(tiles_y)) * kTileZ;
        thread_local std::vector<float> acc[3];
        // Per component: face range of the tile [y0, ya) x [z0, za), the padded buffer's row
        // length (px faces x 2 floats) and rows along y (py).
        int ya[3], za[3], fx[3], px[3], py[3];
        for (int a = 0; a < 3; ++a) {
            const Index3 fs = g.face_size(a);
            ya[a] = std::min(y0 + kTileY, fs.y);
            za[a] = std::min(z0 + kTileZ, fs.z);
            fx[a] = fs.x;
            px[a] = fs.x + 2;
            py[a] = std::max(ya[a] - y0, 0) + 2;
            const int pz = std::max(za[a] - z0, 0) + 2;
            acc[a].assign(size_t(px[a]) * size_t(py[a]) * size_t(pz) * 2, 0.0f);
        }
        simd::P2GTile tile;
        tile.x = p.x.data(); tile.y = p.y.data(); tile.z = p.z.data();
        tile.vx = p.vx.data(); tile.vy = p.vy.data(); tile.vz = p.vz.data();
        for (int d = 0; d < 3; ++d) {
            tile.origin[d] = origin[d];
            tile.n[d] = n[d];
            tile.ya[d] = ya[d]; tile.za[d] = za[d];
            tile.px[d] = px[d]; tile.py[d] = py[d];
            tile.acc[d] = acc[d].data();
        }
        tile.inv_dx = inv_dx;
        tile.dx = float(g.dx);
        if (p.affine_enabled())
            for (int c = 0; c < 9; ++c) tile.affine[c] = p.affine[c].data();
        tile.y0 = y0;
        tile.z0 = z0;
#if FLIPSIM_HAVE_HWY
        const bool vectorized = simd_enabled();
#endif
        const int cy0 = std::max(y0 - 1, 0), cy1 = std::min(y0 + kTileY + 1, n.y);
        const int cz0 = std::max(z0 - 1, 0), cz1 = std::min(z0 + kTileZ + 1, n.z);
        for (int ck = cz0; ck < cz1; ++ck)
            for (int cj = cy0; cj < cy1; ++cj) {
                const uint32_t b = bins.begin(g.cell_index(0, cj, ck));
                const uint32_t e = bins.end(g.cell_index(n.x - 1, cj, ck));
#if FLIPSIM_HAVE_HWY
                if (vectorized) {
                    simd::p2g_scatter(tile, b, e);
                    continue;
                }
#endif
                scatter_scalar(tile, b, e);
            }
        for (int a = 0; a < 3; ++a)
            for (int k = z0; k < za[a]; ++k)
                for (int j = y0; j < ya[a]; ++j) {
                    const float* row = &acc[a][((size_t(j - y0 + 1) + size_t(py[a]) * size_t(k - z0 + 1)) *
                                                    size_t(px[a]) + 1) * 2];
                    for (int i = 0; i < fx[a]; ++i) {
                        const float w = row[2 * i + 1];
                        // Tiny weights come from particles almost a cell away; treat them as unknown.
                        const bool ok = w > 1e-6f;
                        vel[a](i, j, k) = ok ? row[2 * i] / w : 0.0f;
                        valid[a](i, j, k) = ok ? 1 : 0;
                    }
                    if (weight_sums) {
                        float* out = &(*weight_sums)[a](0, j, k);
                        for (int i = 0; i < fx[a]; ++i) out[i] = row[2 * i + 1];
                    }
                }
    }, 1);
}

}  // namespace flipsim
