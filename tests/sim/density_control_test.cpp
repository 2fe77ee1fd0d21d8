// Particle density control (stages/density_control.h): a fast jet into a corner drains the
// region it leaves and crowds the corner; every frame ends with interior cells at or above the
// minimum and every cell at or below the maximum, and the run is bitwise the same for any
// thread count.
#include <gtest/gtest.h>

#include <algorithm>

#include "flipsim/core/parallel.h"
#include "flipsim/particles/binning.h"
#include "flipsim/sim/simulation.h"
#include "flipsim/stages/density_control.h"
#include "io/scene_json.h"
#include "../test_util.h"

using namespace flipsim;

namespace {
Scene jet_scene() {
    // A block of water shot at 6 m/s into the corner x = 1, z = 1 of a shallow pool.
    return io::parse_scene(R"({"domain": {"resolution": 24},
      "liquids": [{"shape": "box", "min": [0, 0, 0], "max": [1, 0.3, 1]},
                  {"shape": "box", "min": [0.2, 0.3, 0.2], "max": [0.5, 0.6, 0.5], "velocity": [6, -2, 6]}],
      "output": {"fps": 30}})", "jet.json");
}

/// Sorts `p` into `bins` and labels the cells that hold particles, as the simulation does
/// before density control.
void bin_and_label(Particles& p, const GridSpec& g, ParticleBins& bins, CellLabels& labels) {
    BinScratch scratch;
    bin_particles(p, g, bins, scratch);
    label_cells(bins, g, labels);
}

struct Bounds {
    uint32_t fewest_interior = ~0u, most = 0;
    size_t interior_cells = 0;
};

/// The counts the control promises, read from the particles as they are.
Bounds measure(const Simulation& sim) {
    const GridSpec& g = sim.grid();
    Particles p = sim.particles();
    ParticleBins bins;
    CellLabels labels;
    bin_and_label(p, g, bins, labels);
    Bounds b;
    for (int k = 0; k < g.n.z; ++k)
        for (int j = 0; j < g.n.y; ++j)
            for (int i = 0; i < g.n.x; ++i) {
                const uint32_t n = bins.count(g.cell_index(i, j, k));
                b.most = std::max(b.most, n);
                // Interior, as the control defines it (and half a cell deeper, so the check
                // does not hinge on the last bits of the surface).
                if (n == 0 || sim.surface_phi()(i, j, k) > -2.0 * g.dx || at_liquid_surface(labels, i, j, k)) continue;
                b.fewest_interior = std::min(b.fewest_interior, n);
                ++b.interior_cells;
            }
    return b;
}
}  // namespace

TEST(DensityControl, JetIntoACornerKeepsEveryCellWithinTheBounds) {
    Scene s = jet_scene();
    const int lo = s.solver.resolved_min_particles(), hi = s.solver.resolved_max_particles();
    ASSERT_EQ(lo, 4);
    ASSERT_EQ(hi, 16);
    Simulation sim(s);
    size_t reseeded = 0, thinned = 0;
    for (int f = 0; f < 20; ++f) {
        const FrameStats st = sim.advance_frame();
        reseeded += st.reseeded;
        thinned += st.thinned;
        const Bounds b = measure(sim);
        EXPECT_LE(b.most, uint32_t(hi)) << "frame " << st.frame;
        if (b.interior_cells) {
            EXPECT_GE(b.fewest_interior, uint32_t(lo)) << "frame " << st.frame;
        }
        EXPECT_EQ(st.particles, sim.particles().size());
    }
    std::printf("jet into a corner, 20 frames: %zu particles reseeded, %zu thinned\n", reseeded, thinned);
    EXPECT_GT(reseeded, 0u);
    EXPECT_GT(thinned, 0u);

    // The same scene without the control does leave cells outside the bounds.
    s.solver.density_control = false;
    Simulation plain(s);
    uint32_t most = 0, fewest = ~0u;
    for (int f = 0; f < 20; ++f) {
        plain.advance_frame();
        const Bounds b = measure(plain);
        most = std::max(most, b.most);
        fewest = std::min(fewest, b.fewest_interior);
    }
    std::printf("without density control: fullest cell %u, emptiest interior cell %u particles\n", most, fewest);
    EXPECT_TRUE(most > uint32_t(hi) || fewest < uint32_t(lo));
}

TEST(DensityControl, RunIsBitwiseTheSameForAnyThreadCount) {
    const Scene s = jet_scene();
    std::vector<Particles> results;
    size_t changed = 0;
    for (int threads : {1, 2, 4}) {
        ThreadLimit limit(threads);
        Simulation sim(s);
        for (int f = 0; f < 8; ++f) {
            const FrameStats st = sim.advance_frame();
            if (threads == 1) changed += st.reseeded + st.thinned;
        }
        results.push_back(sim.particles());
    }
    EXPECT_GT(changed, 0u);  // the control did act
    for (size_t r = 1; r < results.size(); ++r)
        for (int c = 0; c < Particles::kChannels; ++c)
            EXPECT_EQ(results[r].channel(c), results[0].channel(c)) << "run " << r << " channel " << c;
}

TEST(DensityControl, ThinsAndReseedsExactlyToTheBounds) {
    // By hand: a 3x3x3 block of full cells whose centre holds 1 particle and one corner 30.
    const GridSpec g = test::grid(5, 5, 5, 0.2);
    Particles p;
    for (int k = 1; k <= 3; ++k)
        for (int j = 1; j <= 3; ++j)
            for (int i = 1; i <= 3; ++i) {
                const int n = (i == 2 && j == 2 && k == 2) ? 1 : (i == 1 && j == 1 && k == 1) ? 30 : 8;
                for (int q = 0; q < n; ++q)
                    p.push_back(g.origin + (Vec3d(i, j, k) + Vec3d(0.1 + 0.8 * (q % 5) / 4.0, 0.5, 0.1 + 0.8 * q / 30.0)) * g.dx,
                                {1, 2, 3});
            }
    ParticleBins bins;
    CellLabels labels;
    bin_and_label(p, g, bins, labels);
    Array3<float> phi(g.n, -1.0f);  // all deep inside
    const MacVelocity vel = test::fill_faces(g, [](const Vec3d&) { return Vec3d(0.5, -1, 0.25); });
    DensityControlParams prm;  // 4 .. 16
    DensityControlScratch scratch;
    const size_t before = p.size();
    const DensityControlStats st = control_particle_density(g, prm, bins, labels, phi, vel, p, scratch);
    EXPECT_EQ(st.thinned, 14u);
    EXPECT_EQ(st.reseeded, 3u);
    EXPECT_EQ(p.size(), before - 14 + 3);
    // New particles (appended) take the grid velocity.
    for (size_t q = p.size() - 3; q < p.size(); ++q) {
        EXPECT_FLOAT_EQ(p.vx[q], 0.5f);
        EXPECT_FLOAT_EQ(p.vy[q], -1.0f);
        EXPECT_FLOAT_EQ(p.vz[q], 0.25f);
    }
    bin_and_label(p, g, bins, labels);
    EXPECT_EQ(bins.count(g.cell_index(1, 1, 1)), 16u);
    EXPECT_EQ(bins.count(g.cell_index(2, 2, 2)), 4u);
}

TEST(DensityControl, ReseededApicParticlesTakeTheGridsGradient) {
    // The same block, with APIC particles in a linear velocity field: the new particles get the
    // field's value and gradient, the kept ones keep theirs.
    const GridSpec g = test::grid(5, 5, 5, 0.2);
    Particles p;
    p.set_affine(true);
    for (int k = 1; k <= 3; ++k)
        for (int j = 1; j <= 3; ++j)
            for (int i = 1; i <= 3; ++i) {
                const int n = (i == 2 && j == 2 && k == 2) ? 1 : 8;
                for (int q = 0; q < n; ++q) {
                    p.push_back(g.origin + (Vec3d(i, j, k) + Vec3d(0.1 + 0.8 * (q % 5) / 4.0, 0.5, 0.1 + 0.1 * q)) * g.dx, {1, 2, 3});
                    p.affine[4].back() = 7.0f;
                }
            }
    ParticleBins bins;
    CellLabels labels;
    bin_and_label(p, g, bins, labels);
    Array3<float> phi(g.n, -1.0f);
    const MacVelocity vel = test::fill_faces(g, [](const Vec3d& x) { return Vec3d(0.5 + 2 * x.y, -1 + 3 * x.z, 0.25 - x.x); });
    DensityControlParams prm;
    DensityControlScratch scratch;
    const size_t before = p.size();
    const DensityControlStats st = control_particle_density(g, prm, bins, labels, phi, vel, p, scratch);
    ASSERT_EQ(st.reseeded, 3u);
    ASSERT_EQ(p.size(), before + 3);
    const float want[9] = {0, 2, 0, 0, 0, 3, -1, 0, 0};  // ∂u_a/∂x_d of the field
    for (size_t q = before; q < p.size(); ++q)
        for (int c = 0; c < 9; ++c) EXPECT_NEAR(p.affine[c][q], want[c], 1e-4) << "particle " << q << ", entry " << c;
    for (size_t q = 0; q < before; ++q) ASSERT_EQ(p.affine[4][q], 7.0f);
}

TEST(DensityControl, AHugePileIsThinnedToTheMaximumExactly) {
    const GridSpec g = test::grid(3, 3, 3, 0.1);
    Particles p;
    for (int q = 0; q < 300; ++q) p.push_back(g.origin + Vec3d(1.1 + 0.8 * q / 300.0, 1.5, 1.5) * g.dx, {});
    ParticleBins bins;
    CellLabels labels;
    bin_and_label(p, g, bins, labels);
    DensityControlScratch scratch;
    const DensityControlStats st =
        control_particle_density(g, DensityControlParams{}, bins, labels, Array3<float>(g.n, 1.0f), MacVelocity(g), p, scratch);
    EXPECT_EQ(st.thinned, 284u);
    EXPECT_EQ(p.size(), 16u);
}

// The cells density control and the narrow band fill or thin are gathered as lists
// (stages/reseed.h gather_cells): in cell order, exactly the cells a serial scan finds, the same
// for any thread count, on grids whose row count is not a multiple of a task's rows.
TEST(DensityControl, GatheredCellListsAreInCellOrderForAnyThreadCount) {
    for (const Index3 n : {Index3{7, 5, 3}, Index3{33, 17, 9}, Index3{1, 1, 1}}) {
        auto pick = [&](size_t c) { return uint32_t((c * 2654435761u) % 7 == 0 ? 1 + c % 5 : 0); };
        std::vector<CellCount> serial_a, serial_b;
        for (size_t c = 0; c < n.count(); ++c) {
            if (pick(c)) serial_a.push_back({uint32_t(c), pick(c)});
            if (c % 11 == 3) serial_b.push_back({uint32_t(c), 2});
        }
        for (int threads : {1, 2, 3}) {
            ThreadLimit limit(threads);
            std::vector<CellCount> a{{99, 99}}, b;  // stale entries are cleared
            gather_cells<2>(n, [&](int i, int j, int k, size_t c, std::array<std::vector<CellCount>, 2>& lists) {
                EXPECT_EQ(c, size_t(i) + size_t(n.x) * (size_t(j) + size_t(n.y) * size_t(k)));
                if (pick(c)) lists[0].push_back({uint32_t(c), pick(c)});
                if (c % 11 == 3) lists[1].push_back({uint32_t(c), 2});
            }, {&a, &b});
            ASSERT_EQ(a.size(), serial_a.size());
            ASSERT_EQ(b.size(), serial_b.size());
            for (size_t e = 0; e < a.size(); ++e) EXPECT_TRUE(a[e].cell == serial_a[e].cell && a[e].count == serial_a[e].count);
            for (size_t e = 0; e < b.size(); ++e) EXPECT_EQ(b[e].cell, serial_b[e].cell);
            std::vector<uint32_t> offset;
            size_t total = 0;
            for (const CellCount& x : serial_a) total += x.count;
            EXPECT_EQ(new_particle_offsets(a, offset), total);
            EXPECT_EQ(offset.size(), a.size() + 1);
        }
    }
}
