// Particle <-> grid transfers: P2G then G2P must return a uniform field unchanged.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "flipsim/particles/binning.h"
#include "flipsim/particles/seeding.h"
#include "flipsim/stages/extrapolate.h"
#include "flipsim/stages/g2p.h"
#include "flipsim/stages/p2g.h"
#include "../test_util.h"

using namespace flipsim;

namespace {
struct Fixture {
    GridSpec g = test::grid(12, 10, 8, 0.1);
    Particles p;
    ParticleBins bins;
    BinScratch scratch;
    MacVelocity vel;
    FaceFlags valid;
    FaceFlags tmp;
    Vec3d u0{1.0, -2.0, 0.5};

    Fixture() {
        SeedParams sp;
        p = seed_liquids({{Shape::sphere({0.6, 0.5, 0.4}, 0.33), u0}}, g, sp);
        bin_particles(p, g, bins, scratch);
        particles_to_grid(p, bins, g, vel, valid);
        extrapolate_velocity(3, g, valid, vel, tmp);
    }
};
}  // namespace

TEST(Transfer, BinningIsAStableSortByCell) {
    Fixture s;
    size_t seen = 0;
    for (size_t c = 0; c < s.g.cell_count(); ++c)
        for (uint32_t q = s.bins.begin(c); q < s.bins.end(c); ++q) {
            const Index3 cell = s.g.cell_of(s.p.position(q));
            EXPECT_EQ(s.g.cell_index(cell.x, cell.y, cell.z), c);
            ++seen;
        }
    EXPECT_EQ(seen, s.p.size());
}

TEST(Transfer, P2GOfUniformVelocityIsUniformOnEveryTouchedFace) {
    Fixture s;
    size_t touched = 0;
    for (int a = 0; a < 3; ++a)
        for (size_t f = 0; f < s.vel[a].count(); ++f) {
            if (!s.valid[a][f]) continue;  // beyond the extrapolation layers
            EXPECT_NEAR(s.vel[a][f], s.u0[a], 1e-6);  // touched and extrapolated faces alike
            touched += 1;
        }
    EXPECT_GT(touched, 1000u);
}

// P2G works in tiles of face rows, each gathering the particles of its cells and a halo: on a
// grid of several tiles (partial ones too), with random velocities and particles also just
// outside the domain, every face gets what one pass over all particles with the trilinear hat
// weights gives, and is valid exactly where its weight is not negligible.
TEST(Transfer, P2GTilesGiveWhatOnePassOverAllParticlesGives) {
    const GridSpec g = test::grid(37, 41, 45, 0.05, {0.2, -0.1, 0.3});
    std::mt19937 rng(5);
    std::uniform_real_distribution<double> u(0.0, 1.0), vel(-2.0, 2.0);
    Particles p;
    for (int i = 0; i < 120000; ++i) {
        Vec3d x;
        for (int a = 0; a < 3; ++a) x[a] = g.origin[a] + (-0.8 + (g.n[a] + 1.6) * u(rng)) * g.dx;
        p.push_back(x, {vel(rng), vel(rng), vel(rng)});
    }
    ParticleBins bins;
    BinScratch scratch;
    bin_particles(p, g, bins, scratch);
    MacVelocity v;
    FaceFlags valid;
    particles_to_grid(p, bins, g, v, valid);
    size_t checked = 0;
    for (int a = 0; a < 3; ++a) {
        const Index3 fs = g.face_size(a);
        std::vector<double> wv(v[a].count(), 0.0), w(v[a].count(), 0.0);
        const float* vc = a == 0 ? p.vx.data() : a == 1 ? p.vy.data() : p.vz.data();
        for (size_t q = 0; q < p.size(); ++q) {
            // Grid units on component a's lattice: faces along a, cell centres along the others.
            double X[3];
            const float* pos[3] = {p.x.data(), p.y.data(), p.z.data()};
            for (int d = 0; d < 3; ++d) X[d] = (pos[d][q] - g.origin[d]) / g.dx - (d == a ? 0.0 : 0.5);
            int lo[3];
            for (int d = 0; d < 3; ++d) lo[d] = int(std::floor(X[d]));
            for (int dk = 0; dk < 2; ++dk)
                for (int dj = 0; dj < 2; ++dj)
                    for (int di = 0; di < 2; ++di) {
                        const int f[3] = {lo[0] + di, lo[1] + dj, lo[2] + dk};
                        if (f[0] < 0 || f[1] < 0 || f[2] < 0 || f[0] >= fs.x || f[1] >= fs.y || f[2] >= fs.z) continue;
                        double wt = 1.0;
                        for (int d = 0; d < 3; ++d) wt *= std::max(0.0, 1.0 - std::abs(X[d] - f[d]));
                        const size_t c = size_t(f[0]) + size_t(fs.x) * (size_t(f[1]) + size_t(fs.y) * size_t(f[2]));
                        wv[c] += wt * vc[q];
                        w[c] += wt;
                    }
        }
        for (size_t c = 0; c < w.size(); ++c) {
            if (w[c] > 0.5e-6 && w[c] < 2e-6) continue;  // too near the validity threshold (1e-6) to call
            ASSERT_EQ(bool(valid[a][c]), w[c] > 1e-6) << "component " << a << ", face " << c << ", weight " << w[c];
            if (!valid[a][c]) continue;
            ASSERT_NEAR(v[a][c], wv[c] / w[c], 2e-5 * (1.0 + std::abs(wv[c] / w[c])) / std::min(1.0, w[c]))
                << "component " << a << ", face " << c;
            ++checked;
        }
    }
    EXPECT_GT(checked, 200000u);
}

TEST(Transfer, PicRoundTripReturnsUniformVelocity) {
    Fixture s;
    Particles q = s.p;
    for (size_t i = 0; i < q.size(); ++i) q.vx[i] = q.vy[i] = q.vz[i] = 0;  // PIC ignores them
    grid_to_particles(s.vel, s.vel, 0.0, s.g, q);
    for (size_t i = 0; i < q.size(); ++i) {
        ASSERT_NEAR(q.vx[i], 1.0, 1e-6);
        ASSERT_NEAR(q.vy[i], -2.0, 1e-6);
        ASSERT_NEAR(q.vz[i], 0.5, 1e-6);
    }
}

TEST(Transfer, FlipAddsExactlyTheGridChange) {
    Fixture s;
    MacVelocity changed = s.vel;
    const Vec3d d(0.0, -0.327, 0.01);  // e.g. one substep of gravity
    for (int a = 0; a < 3; ++a)
        for (size_t f = 0; f < changed[a].count(); ++f) changed[a][f] += float(d[a]);
    for (double ratio : {1.0, 0.95, 0.5}) {
        Particles q = s.p;
        grid_to_particles(changed, s.vel, ratio, s.g, q);
        for (size_t i = 0; i < q.size(); ++i) {
            ASSERT_NEAR(q.vx[i], s.u0.x + d.x, 2e-6);
            ASSERT_NEAR(q.vy[i], s.u0.y + d.y, 2e-6);
            ASSERT_NEAR(q.vz[i], s.u0.z + d.z, 2e-6);
        }
    }
}

TEST(Transfer, SeedingFillsBoxesWithParticlesPerCell) {
    const GridSpec g = test::grid(10, 10, 10, 0.1);
    SeedParams sp;
    sp.particles_per_cell = 8;
    const Particles p = seed_liquids({{Shape::box({0, 0, 0}, {0.5, 0.3, 1.0}), {0, 0, 0}}}, g, sp);
    EXPECT_EQ(p.size(), size_t(5 * 3 * 10 * 8));  // box edges on cell faces: exact count
    const Particles again = seed_liquids({{Shape::box({0, 0, 0}, {0.5, 0.3, 1.0}), {0, 0, 0}}}, g, sp);
    EXPECT_EQ(p.x, again.x);  // reproducible from the seed
    sp.seed = 2;
    const Particles other = seed_liquids({{Shape::box({0, 0, 0}, {0.5, 0.3, 1.0}), {0, 0, 0}}}, g, sp);
    EXPECT_NE(p.x, other.x);
}

// The incremental re-sort (the default) against a full counting sort of the same particles:
// the same order, channel for channel, and the same bins, whether few or many particles changed
// cells, some jumped far, or the array was shuffled in between.
TEST(Transfer, IncrementalSortGivesExactlyTheFullSortsOrder) {
    const GridSpec g = test::grid(23, 17, 19, 0.1, {0.3, -0.1, 0.2});
    std::mt19937 rng(99);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    Particles base;
    for (int i = 0; i < 40000; ++i)
        base.push_back({0.3 + 2.3 * u(rng), -0.1 + 1.7 * u(rng), 0.2 + 1.9 * u(rng)}, {u(rng), u(rng), u(rng)});
    struct Case { double fraction, reach; bool shuffle; };
    const Case cases[] = {{0.0, 0, false}, {0.002, 1.2, false}, {0.01, 0.6, false}, {0.02, 3.0, false},
                          {0.3, 0.8, false}, {0.01, 0.5, true}};
    size_t incremental = 0;
    for (const Case& c : cases) {
        SCOPED_TRACE("fraction " + std::to_string(c.fraction) + (c.shuffle ? ", shuffled" : ""));
        Particles p = base;
        ParticleBins bins;
        BinScratch scratch;
        bin_particles(p, g, bins, scratch);  // sorted; `bins` now fit these particles
        std::uniform_real_distribution<double> step(-c.reach * g.dx, c.reach * g.dx);
        for (size_t i = 0; i < p.size(); ++i)
            if (u(rng) < c.fraction) {
                p.x[i] += float(step(rng));
                p.y[i] += float(step(rng));
                p.z[i] += float(step(rng));
            }
        if (c.shuffle)  // the same count, another order: every particle may count as a mover
            for (size_t i = 0; i + 1 < p.size(); i += 2)
                if (u(rng) < 0.01)
                    for (int ch = 0; ch < Particles::kChannels; ++ch) std::swap(p.channel(ch)[i], p.channel(ch)[i + 1]);
        Particles full = p;
        ParticleBins full_bins;
        BinScratch full_scratch;
        bin_particles(full, g, full_bins, full_scratch, BinMode::Full);
        bin_particles(p, g, bins, scratch, BinMode::Incremental);
        incremental += scratch.last_movers >= 0;
        ASSERT_EQ(bins.cell_start, full_bins.cell_start);
        for (int ch = 0; ch < Particles::kChannels; ++ch) ASSERT_EQ(p.channel(ch), full.channel(ch)) << "channel " << ch;
    }
    EXPECT_GE(incremental, 4u);  // the small changes took the incremental path
}

TEST(Transfer, LinearFirstLayerExtendsALinearFieldExactly) {
    // Valid faces inside a ball, a linear field on them: the linear first layer (APIC's, after
    // the projection) extends it exactly by one face; the constant one misses by a gradient.
    const GridSpec g = test::grid(16, 16, 16, 0.1);
    auto field = [](int a, const Vec3d& x) { return 0.3 * a + 1.5 * x.y - 2.0 * x.x + 0.7 * x.z * (a + 1); };
    for (const bool linear : {true, false}) {
        MacVelocity vel(g);
        FaceFlags valid;
        valid.resize(g);
        for (int a = 0; a < 3; ++a) {
            const Index3 n = vel[a].size();
            for (int k = 0; k < n.z; ++k)
                for (int j = 0; j < n.y; ++j)
                    for (int i = 0; i < n.x; ++i) {
                        const Vec3d x = g.face_center(a, i, j, k);
                        const bool in = length(x - Vec3d(0.8, 0.8, 0.8)) < 0.45;
                        valid[a](i, j, k) = in;
                        vel[a](i, j, k) = in ? float(field(a, x)) : 0.0f;
                    }
        }
        const FaceFlags before = valid;
        FaceFlags tmp;
        extrapolate_velocity(2, g, valid, vel, tmp, linear);
        double first = 0, second = 0;
        size_t n1 = 0;
        for (int a = 0; a < 3; ++a) {
            const Index3 n = vel[a].size();
            for (int k = 0; k < n.z; ++k)
                for (int j = 0; j < n.y; ++j)
                    for (int i = 0; i < n.x; ++i) {
                        if (before[a](i, j, k) || !valid[a](i, j, k)) continue;
                        const Vec3d x = g.face_center(a, i, j, k);
                        // First layer: a face beside an originally valid one.
                        bool beside = false;
                        for (int d = 0; d < 3; ++d)
                            for (int s = -1; s <= 1; s += 2) {
                                Index3 q{i, j, k};
                                q[d] += s;
                                beside |= before[a].in_bounds(q.x, q.y, q.z) && before[a](q.x, q.y, q.z);
                            }
                        const double err = std::abs(vel[a](i, j, k) - field(a, x));
                        if (beside) { first = std::max(first, err); ++n1; }
                        else second = std::max(second, err);
                    }
        }
        SCOPED_TRACE(linear ? "linear" : "constant");
        EXPECT_GT(n1, 500u);
        if (linear) EXPECT_LT(first, 1e-5);
        else EXPECT_GT(first, 0.05);
        EXPECT_GT(second, 0.05);  // later layers stay constant extensions
    }
}
