// The particle level set: calibrated so a seeded slab's surface is where the slab ends, and its
// volume estimate reads the seeded volume.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <utility>
#include <vector>

#include "flipsim/particles/binning.h"
#include "flipsim/particles/seeding.h"
#include "flipsim/stages/level_set.h"
#include "../test_util.h"

using namespace flipsim;

namespace {
struct Built {
    GridSpec g;
    Particles p;
    ParticleBins bins;
    CellLabels labels;
    Array3<float> phi, fraction;
};
Built build(const std::vector<LiquidSource>& src, GridSpec g, uint64_t seed = 1) {
    Built b;
    b.g = g;
    SeedParams sp;
    sp.seed = seed;
    b.p = seed_liquids(src, g, sp);
    BinScratch s;
    bin_particles(b.p, g, b.bins, s);
    label_cells(b.bins, g, b.labels);
    build_liquid_phi(b.p, b.bins, b.labels, g, LevelSetParams{}, 8, b.phi, &b.fraction);
    return b;
}

/// The face band's definition cell by cell: a face neighbour inside the grid differs from the
/// cell in being FLUID.
bool face_neighbour_differs(const CellLabels& labels, int i, int j, int k) {
    const bool f = labels(i, j, k) == kFluid;
    const int d[6][3] = {{-1, 0, 0}, {1, 0, 0}, {0, -1, 0}, {0, 1, 0}, {0, 0, -1}, {0, 0, 1}};
    for (const auto& o : d) {
        const int a = i + o[0], b = j + o[1], c = k + o[2];
        if (labels.in_bounds(a, b, c) && (labels(a, b, c) == kFluid) != f) return true;
    }
    return false;
}

/// liquid_face_band_row on every row of `labels` against face_neighbour_differs; adds the cells
/// in the band to `in_band`.
void check_face_band_rows(const CellLabels& labels, size_t& in_band) {
    const Index3 n = labels.size();
    std::vector<uint8_t> band(size_t(n.x));
    for (int k = 0; k < n.z; ++k)
        for (int j = 0; j < n.y; ++j) {
            liquid_face_band_row(labels, j, k, band.data());
            for (int i = 0; i < n.x; ++i) {
                ASSERT_EQ(bool(band[size_t(i)]), face_neighbour_differs(labels, i, j, k))
                    << n.x << "x" << n.y << "x" << n.z << ": " << i << " " << j << " " << k;
                in_band += band[size_t(i)];
            }
        }
}
}  // namespace

TEST(LevelSet, SlabSurfaceSitsAtTheSlabFace) {
    // Slab y < 0.5 on a 16^3 unit grid: the surface is the face between rows 7 and 8.
    const Built b = build({{Shape::box({0, 0, 0}, {1, 0.5, 1}), {}}}, test::grid(16, 16, 16, 1.0 / 16));
    double mean_theta = 0;
    int n = 0;
    for (int k = 0; k < 16; ++k)
        for (int i = 0; i < 16; ++i) {
            const double a = b.phi(i, 7, k), c = b.phi(i, 8, k);
            ASSERT_LT(a, 0.0);
            ASSERT_GT(c, 0.0);
            mean_theta += a / (a - c);
            ++n;
        }
    EXPECT_NEAR(mean_theta / n, 0.5, 0.1);  // θ = ½ (surface on the shared face) to dx/10
}

TEST(LevelSet, VolumeOfSeededShapesIsTheirVolume) {
    const GridSpec g = test::grid(32, 32, 32, 1.0 / 32);
    const Built box = build({{Shape::box({0.1, 0, 0.2}, {0.6, 0.7, 0.9}), {}}}, g);
    EXPECT_NEAR(liquid_volume(box.fraction, g) / (0.5 * 0.7 * 0.7), 1.0, 0.01);
    const Built ball = build({{Shape::sphere({0.5, 0.5, 0.5}, 0.3), {}}}, g);
    EXPECT_NEAR(liquid_volume(ball.fraction, g) / (4.0 / 3.0 * 3.14159265 * 0.027), 1.0, 0.02);
}

TEST(LevelSet, AnIsolatedParticleCountsItsOwnVolume) {
    const GridSpec g = test::grid(8, 8, 8, 0.125);
    Built b;
    b.g = g;
    b.p.push_back({0.51, 0.47, 0.53}, {0, 0, 0});
    BinScratch s;
    bin_particles(b.p, g, b.bins, s);
    label_cells(b.bins, g, b.labels);
    build_liquid_phi(b.p, b.bins, b.labels, g, LevelSetParams{}, 8, b.phi, &b.fraction);
    const Index3 c = g.cell_of({0.51, 0.47, 0.53});
    EXPECT_EQ(b.labels(c.x, c.y, c.z), kFluid);
    // Its cell's φ is the distance to a sphere of the particle's own volume around it.
    const double r = std::cbrt(3.0 / (4.0 * 3.14159265 * 8)) * g.dx;
    EXPECT_NEAR(b.phi(c.x, c.y, c.z), length(g.cell_center(c.x, c.y, c.z) - Vec3d(0.51, 0.47, 0.53)) - r, 1e-3 * g.dx);
    const double vp = g.dx * g.dx * g.dx / 8;
    EXPECT_NEAR(liquid_volume(b.fraction, g) / vp, 1.0, 0.1);  // its own volume, not a cell's
}

TEST(LevelSet, RowWiseSurfaceBandMatchesTheCellTest) {
    // liquid_surface_row is the band the level set evaluates; it must agree with
    // at_liquid_surface everywhere, domain edges included.
    const Index3 n{13, 7, 9};
    CellLabels labels(n, uint8_t(kAir));
    // A blob touching the x = 0 side, a few stray droplets and some solid cells.
    for (int k = 0; k < n.z; ++k)
        for (int j = 0; j < n.y; ++j)
            for (int i = 0; i < n.x; ++i) {
                const double r = hash_uniform(11, flat_index(n, i, j, k), 0);
                const bool blob = i * i + (j - 3) * (j - 3) + (k - 4) * (k - 4) < 20;
                labels(i, j, k) = blob || r < 0.02 ? kFluid : (r > 0.95 ? kSolid : kAir);
            }
    std::vector<uint8_t> band(size_t(n.x));
    size_t in_band = 0;
    for (int k = 0; k < n.z; ++k)
        for (int j = 0; j < n.y; ++j) {
            liquid_surface_row(labels, j, k, band.data());
            for (int i = 0; i < n.x; ++i) {
                ASSERT_EQ(bool(band[size_t(i)]), at_liquid_surface(labels, i, j, k)) << i << " " << j << " " << k;
                in_band += band[size_t(i)];
            }
        }
    EXPECT_GT(in_band, 0u);
    EXPECT_LT(in_band, n.count());

    // The face band: a face neighbour differs in being FLUID; it lies inside the full band.
    size_t in_face_band = 0;
    ASSERT_NO_FATAL_FAILURE(check_face_band_rows(labels, in_face_band));
    for (int k = 0; k < n.z; ++k)
        for (int j = 0; j < n.y; ++j)
            for (int i = 0; i < n.x; ++i)
                if (face_neighbour_differs(labels, i, j, k)) {
                    EXPECT_TRUE(at_liquid_surface(labels, i, j, k)) << i << " " << j << " " << k;
                }
    EXPECT_GT(in_face_band, 0u);
    EXPECT_LT(in_face_band, in_band);
}

// liquid_face_band_row on rows one, two and three cells long (its row ends are done apart from
// the branch-free loop between them), against the per-cell definition.
TEST(LevelSet, FaceBandRowMatchesTheCellTestOnShortRows) {
    for (const Index3 n : {Index3{1, 5, 4}, Index3{2, 6, 3}, Index3{3, 4, 5}, Index3{17, 3, 2}}) {
        CellLabels labels(n, uint8_t(kAir));
        for (int k = 0; k < n.z; ++k)
            for (int j = 0; j < n.y; ++j)
                for (int i = 0; i < n.x; ++i) {
                    const double r = hash_uniform(12, flat_index(n, i, j, k), uint64_t(n.x));
                    labels(i, j, k) = r < 0.45 ? kFluid : (r > 0.9 ? kSolid : kAir);
                }
        size_t in_band = 0;
        ASSERT_NO_FATAL_FAILURE(check_face_band_rows(labels, in_band));
        EXPECT_GT(in_band, 0u);
    }
}

TEST(LevelSet, FaceBandGivesTheSamePhiWhereThePressureReadsIt) {
    const GridSpec g = test::grid(16, 16, 16, 1.0 / 16);
    Built full = build({{Shape::sphere({0.5, 0.45, 0.5}, 0.3), {0, 0, 0}}}, g);
    Array3<float> narrow;
    build_liquid_phi(full.p, full.bins, full.labels, g, LevelSetParams{}, 8, narrow, nullptr, true);
    std::vector<uint8_t> band(16);
    size_t checked = 0;
    for (int k = 0; k < 16; ++k)
        for (int j = 0; j < 16; ++j) {
            liquid_face_band_row(full.labels, j, k, band.data());
            for (int i = 0; i < 16; ++i)
                if (band[size_t(i)]) {
                    EXPECT_EQ(narrow(i, j, k), full.phi(i, j, k));
                    ++checked;
                }
        }
    EXPECT_GT(checked, 100u);
}

TEST(LevelSet, RowsAlongXGiveParticlePhiRowsSpansForEveryPoint) {
    // The surface mesher's per-row cache of rows(): for points inside, near the walls and
    // outside the domain (mirror images), reaches that are and are not whole numbers, grids
    // with one cell along an axis, and an origin away from 0, the same spans in the same order.
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    for (const Index3 n : {Index3{12, 9, 7}, Index3{1, 10, 6}, Index3{8, 1, 5}, Index3{5, 6, 1}, Index3{33, 17, 20}}) {
        GridSpec g;
        g.n = n;
        g.dx = 0.037;
        g.origin = {-0.31, 0.117, 2.9};
        Particles p;
        for (int q = 0; q < 6 * int(n.count()); ++q)
            p.push_back({g.origin.x + u(rng) * n.x * g.dx, g.origin.y + u(rng) * n.y * g.dx, g.origin.z + u(rng) * n.z * g.dx},
                        {0, 0, 0});
        ParticleBins bins;
        BinScratch scratch;
        bin_particles(p, g, bins, scratch);
        const ParticlePhi phi(g, LevelSetParams{}, 8);
        size_t spans = 0;
        RowsAlongX cache;  // set again for every point, as the mesher's per-thread ones are
        for (const double kr : {1.0, 2.0, 2.4330127, 3.0, 0.7}) {
            for (int t = 0; t < 300; ++t) {
                // Cell centres (float-rounded, as the mesher has them), cell corners (the row
                // extents' boundaries) and arbitrary points, up to kr + 1 cells outside the domain.
                Vec3d x;
                for (int a = 0; a < 3; ++a) {
                    const double span = n[a] + 2 * (kr + 1);
                    double c = -(kr + 1) + u(rng) * span;
                    if (t % 3 == 0) c = std::floor(c) + 0.5;
                    if (t % 3 == 1) c = std::floor(c);
                    x[a] = t % 3 == 1 ? g.origin[a] + c * g.dx : double(float(g.origin[a] + c * g.dx));
                }
                std::vector<std::pair<uint32_t, uint32_t>> want, got;
                phi.rows(bins, x, kr, [&](uint32_t b, uint32_t e) { want.emplace_back(b, e); });
                cache.set(g, x.y, x.z, kr);
                cache.rows(bins, x.x, [&](uint32_t b, uint32_t e) { got.emplace_back(b, e); });
                ASSERT_EQ(got, want) << "n " << n.x << "x" << n.y << "x" << n.z << ", kr " << kr << ", x " << x.x << " " << x.y << " " << x.z;
                spans += want.size();
            }
        }
        EXPECT_GT(spans, 1000u);  // the points did reach particles
    }
}
