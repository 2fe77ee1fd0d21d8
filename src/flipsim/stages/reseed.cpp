#include "flipsim/stages/reseed.h"

#include "flipsim/core/heap.h"
#include "flipsim/core/parallel.h"
#include "flipsim/grid/sample.h"
#include "flipsim/particles/seeding.h"

namespace flipsim {

void find_donors(const GridSpec& g, const ParticleBins& bins, const std::vector<CellCount>& add,
                 const std::vector<uint8_t>& keep, std::vector<uint32_t>& donor) {
    const Index3 n = g.n;
    donor.assign(add.size(), UINT32_MAX);
    parallel_for_each(add.size(), [&](size_t e) {
        const size_t c = add[e].cell;
        const auto [i, j, k] = unflat_index(n, c);
        for (int q = 0; q < 27 && donor[e] == UINT32_MAX; ++q) {
            const int o = (q + 13) % 27;  // the cell itself first
            const int ni = i + o % 3 - 1, nj = j + (o / 3) % 3 - 1, nk = k + o / 9 - 1;
            if (ni < 0 || nj < 0 || nk < 0 || ni >= n.x || nj >= n.y || nk >= n.z) continue;
            const size_t c2 = g.cell_index(ni, nj, nk);
            for (uint32_t idx = bins.begin(c2); idx < bins.end(c2); ++idx)
                if (keep[idx]) {
                    donor[e] = idx;
                    break;
                }
        }
    }, 64);
}

void remap_donors(const std::vector<uint8_t>& keep, std::vector<uint32_t>& kept_before, std::vector<uint32_t>& donor) {
    resize_tight(kept_before, keep.size());
    uint32_t k = 0;
    for (size_t q = 0; q < keep.size(); ++q) {
        kept_before[q] = k;
        k += keep[q];
    }
    for (uint32_t& d : donor)
        if (d != UINT32_MAX) d = kept_before[d];
}

size_t new_particle_offsets(const std::vector<CellCount>& add, std::vector<uint32_t>& offset) {
    offset.resize(add.size() + 1);
    offset[0] = 0;
    for (size_t e = 0; e < add.size(); ++e) offset[e + 1] = offset[e] + add[e].count;
    return offset.back();
}

void place_new_particle(const GridSpec& g, const MacVelocity& vel, uint64_t key, size_t c, uint64_t stream, uint32_t q,
                        size_t o, Particles& p) {
    const auto [i, j, k] = unflat_index(g.n, c);
    const uint64_t id = stream + 3 * uint64_t(q);
    const Vec3d u(0.02 + 0.96 * hash_uniform(key, c, id), 0.02 + 0.96 * hash_uniform(key, c, id + 1),
                  0.02 + 0.96 * hash_uniform(key, c, id + 2));
    const Vec3d x = g.origin + (Vec3d(i, j, k) + u) * g.dx;
    const Vec3d v = sample_velocity(vel, g, x);
    p.x[o] = float(x.x); p.y[o] = float(x.y); p.z[o] = float(x.z);
    p.vx[o] = float(v.x); p.vy[o] = float(v.y); p.vz[o] = float(v.z);
    if (p.affine_enabled()) {
        const VelocityStencil vs = velocity_stencil(g, x);
        for (int comp = 0; comp < 3; ++comp) {
            double grad[3];
            sample_component_gradient(vel[comp], comp, vs, grad);
            for (int d = 0; d < 3; ++d) p.affine[3 * comp + d][o] = float(grad[d] / g.dx);
        }
    }
}

}  // namespace flipsim
