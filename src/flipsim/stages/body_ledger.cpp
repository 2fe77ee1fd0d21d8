#include "flipsim/stages/body_ledger.h"

#include <algorithm>
#include <cmath>

#include "flipsim/core/parallel.h"

namespace flipsim {

void open_body_ledger(const SolidStep& solids, const std::vector<size_t>& bodies, const GridSpec& g,
                      const MacVelocity& p2g, const MacArrays<float>& weight_sums, double particle_mass, BodyLedger& L) {
    L.bodies = bodies;
    L.faces.clear();
    L.owed.assign(bodies.size(), Vec3d());
    const double reach = kLedgerReach * g.dx, inv_dx = 1.0 / g.dx;
    std::vector<Vec3d> lo(bodies.size()), hi(bodies.size());
    for (size_t b = 0; b < bodies.size(); ++b) solids.bounds(bodies[b], lo[b], hi[b]);
    // Whether body b is the nearest to x within reach (the lowest index on a tie).
    auto nearest_is = [&](size_t b, const Vec3d& x) {
        const double mine = solids.phi_of(bodies[b], x);
        if (!(mine < reach)) return false;
        for (size_t o = 0; o < bodies.size(); ++o) {
            if (o == b) continue;
            bool near = true;
            for (int d = 0; d < 3; ++d) near = near && x[d] > lo[o][d] - reach && x[d] < hi[o][d] + reach;
            if (!near) continue;
            const double other = solids.phi_of(bodies[o], x);
            if (other < mine || (other == mine && o < b)) return false;
        }
        return true;
    };
    // Per body and axis, rows of its box in parallel, each row's faces in order: the same list
    // for any thread count.
    for (size_t b = 0; b < bodies.size(); ++b) {
        for (int a = 0; a < 3; ++a) {
            const Index3 fs = g.face_size(a);
            Index3 first, last;
            for (int d = 0; d < 3; ++d) {
                const double off = d == a ? 0.0 : 0.5;
                first[d] = std::clamp(int(std::floor((lo[b][d] - reach - g.origin[d]) * inv_dx - off)), 0, fs[d] - 1);
                last[d] = std::clamp(int(std::ceil((hi[b][d] + reach - g.origin[d]) * inv_dx - off)), 0, fs[d] - 1);
            }
            const int ny = last.y - first.y + 1, nz = last.z - first.z + 1;
            std::vector<std::vector<BodyLedger::Face>> rows(size_t(ny) * size_t(nz));
            parallel_rows(ny, nz, [&](int jj, int kk) {
                const int j = first.y + jj, k = first.z + kk;
                auto& row = rows[size_t(kk) * size_t(ny) + size_t(jj)];
                const float* w = &weight_sums[a](0, j, k);
                for (int i = first.x; i <= last.x; ++i) {
                    if (!(w[i] > 0.0f)) continue;  // no particle reaches it: G2P hands nothing through it
                    if (!nearest_is(b, g.face_center(a, i, j, k))) continue;
                    row.push_back({flat_index(fs, i, j, k), uint32_t(b), uint8_t(a), p2g[a](i, j, k),
                                   double(w[i]) * particle_mass});
                }
            });
            for (const auto& row : rows) L.faces.insert(L.faces.end(), row.begin(), row.end());
        }
    }
}

void charge_projection(const FaceWeights& weights, const CellLabels& labels, const PoissonSystem& A,
                       const MacVelocity& vel, const MacVelocity& saved, const GridSpec& g, double density,
                       BodyLedger& L) {
    const double dx3 = g.dx * g.dx * g.dx;
    for (const BodyLedger::Face& f : L.faces) {
        const int a = f.axis;
        const double w = weights[a][f.index];
        if (w <= 0.0) continue;
        const Index3 at = unflat_index(g.face_size(a), f.index);
        Index3 c0 = at;
        c0[a] -= 1;
        if (c0[a] < 0 || at[a] >= g.n[a]) continue;  // a domain side
        const uint8_t l0 = labels(c0.x, c0.y, c0.z), l1 = labels(at.x, at.y, at.z);
        // The projection's mass of the face: θ = 1 between two FLUID cells, the ghost fluid's
        // liquid fraction at the surface (the value its gradient update read), none elsewhere.
        auto theta_of = [&](const Index3& c, int side) {
            const int32_t u = A.unknown_of_cell[g.cell_index(c.x, c.y, c.z)];
            return u >= 0 ? double(A.theta[a][side][size_t(u)]) : 0.0;
        };
        double theta = 0.0;
        if (l0 == kFluid && l1 == kFluid) theta = 1.0;
        else if (l0 == kFluid && l1 == kAir) theta = theta_of(c0, 1);
        else if (l0 == kAir && l1 == kFluid) theta = theta_of(at, 0);
        if (theta <= 0.0) continue;
        const double change = double(vel[a][f.index]) - double(saved[a][f.index]);
        L.owed[f.body][a] += density * w * theta * dx3 * change;
    }
}

void charge_transfer(const MacVelocity& vel, const MacVelocity& saved, double flip_ratio, BodyLedger& L) {
    for (const BodyLedger::Face& f : L.faces) {
        const int a = f.axis;
        const double given = double(vel[a][f.index]) - flip_ratio * double(saved[a][f.index]) -
                             (1.0 - flip_ratio) * double(f.p2g);
        L.owed[f.body][a] -= f.mass * given;
    }
}

void charge_push_out(const std::vector<Vec3d>& impulses, BodyLedger& L) {
    for (size_t b = 0; b < L.bodies.size(); ++b)
        if (L.bodies[b] < impulses.size()) L.owed[b] -= impulses[L.bodies[b]];
}

}  // namespace flipsim
