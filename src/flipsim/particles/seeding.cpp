#include "flipsim/particles/seeding.h"

#include <cmath>

#include "flipsim/core/parallel.h"

namespace flipsim {

uint64_t hash_mix(uint64_t z) {
    z += 0x9e3779b97f4a7c15ull;
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
}

double hash_uniform(uint64_t seed, uint64_t a, uint64_t b) {
    const uint64_t h = hash_mix(hash_mix(hash_mix(seed) ^ a) ^ b);
    return double(h >> 11) * (1.0 / 9007199254740992.0);
}

int seed_strata(int particles_per_cell) {
    const int s = int(std::lround(std::cbrt(double(particles_per_cell))));
    return s * s * s == particles_per_cell ? s : 0;
}

Vec3d seed_candidate(const GridSpec& g, int i, int j, int k, int q, const SeedParams& prm, uint64_t seed) {
    const int s = seed_strata(prm.particles_per_cell);
    const uint64_t cell = g.cell_index(i, j, k);
    // A particle jittered onto a cell face (u → 1) can round, in double or in the float it is
    // stored as, into the next cell or out of a box that ends there; a full surface cell one
    // particle short is read as part-filled and still water starts to move. Keep a margin.
    const double jitter = prm.jitter * (1.0 - 1e-3);
    const Vec3d u(hash_uniform(seed, cell, uint64_t(q) * 3 + 0), hash_uniform(seed, cell, uint64_t(q) * 3 + 1),
                  hash_uniform(seed, cell, uint64_t(q) * 3 + 2));
    Vec3d local;
    if (s > 0) {
        const Vec3d sub(q % s, (q / s) % s, q / (s * s));
        local = (sub + Vec3d(0.5, 0.5, 0.5) + (u - Vec3d(0.5, 0.5, 0.5)) * jitter) * (1.0 / s);
    } else {
        local = Vec3d(0.5, 0.5, 0.5) + (u - Vec3d(0.5, 0.5, 0.5)) * jitter;
    }
    return g.origin + (Vec3d(i, j, k) + local) * g.dx;
}

namespace {
/// Calls emit(i, j, k, position, source) for every seeding candidate inside a source and outside
/// the obstacles, row by row (rows in parallel; candidates in cell order within a row).
template <class Emit>
void for_each_seed(const std::vector<LiquidSource>& sources, const GridSpec& g, const SeedParams& prm,
                   const SolidStep* solids, Emit&& emit) {
    const int ppc = prm.particles_per_cell;
    parallel_rows(g.n.y, g.n.z, [&](int j, int k) {
        for (int i = 0; i < g.n.x; ++i) {
            if (prm.skip && ((*prm.skip)(i, j, k) & prm.skip_bits)) continue;
            for (int q = 0; q < ppc; ++q) {
                const Vec3d p = seed_candidate(g, i, j, k, q, prm, prm.seed);
                if (solids && solids->may_touch(p, p, 0.0) && !(solids->phi(p, 0) > 0.0)) continue;
                if (const LiquidSource* src = liquid_at(sources, p)) emit(j, k, p, *src);
            }
        }
    });
}
}  // namespace

Particles seed_liquids(const std::vector<LiquidSource>& sources, const GridSpec& g,
                       const SeedParams& prm, const SolidStep* solids) {
    Particles out;
    out.set_affine(prm.affine);
    out.set_attributes(prm.attributes);
    if (sources.empty()) return out;
    // Per x-row buffers keep the cell order (and so the output) independent of scheduling.
    std::vector<Particles> row_out(size_t(g.n.y) * size_t(g.n.z));
    for (Particles& r : row_out) {
        r.set_affine(prm.affine);
        r.set_attributes(prm.attributes);
    }
    for_each_seed(sources, g, prm, solids, [&](int j, int k, const Vec3d& p, const LiquidSource& src) {
        Particles& row = row_out[size_t(j) + size_t(g.n.y) * size_t(k)];
        row.push_back(p, src.velocity_at(p));
        if (prm.affine) {
            float grad[9];
            src.velocity_gradient(grad);
            for (int c = 0; c < 9; ++c) row.affine[c].back() = grad[c];
        }
        if (row.has(kAttrSource)) row.source.back() = uint32_t(&src - sources.data());
        if (row.has(kAttrColor))
            for (int c = 0; c < 3; ++c) row.color[c].back() = liquid_color(src, c);
    });
    size_t total = 0;
    for (const auto& r : row_out) total += r.size();
    out.reserve(total);
    for (const auto& r : row_out) out.append(r);
    return out;
}

size_t count_seeded(const std::vector<LiquidSource>& sources, const GridSpec& g, const SeedParams& prm,
                    const SolidStep* solids) {
    if (sources.empty()) return 0;
    std::vector<size_t> per_row(size_t(g.n.y) * size_t(g.n.z), 0);
    for_each_seed(sources, g, prm, solids, [&](int j, int k, const Vec3d&, const LiquidSource&) {
        ++per_row[size_t(j) + size_t(g.n.y) * size_t(k)];
    });
    size_t total = 0;
    for (size_t n : per_row) total += n;
    return total;
}

}  // namespace flipsim
