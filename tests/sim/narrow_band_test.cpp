// Narrow-band FLIP (stages/narrow_band.h): particles only within the band below the surface,
// the deep liquid carried by the grid. The band from a known surface; a deep pool at rest and
// still water at eight sub-cell heights with the band on; the same bits for any thread count
// and across a state() / restore(); the scene keys' errors.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>

#include "flipsim/core/parallel.h"
#include "flipsim/sim/simulation.h"
#include "flipsim/stages/narrow_band.h"
#include "io/checkpoint.h"
#include "io/scene_json.h"

using namespace flipsim;

TEST(NarrowBand, DeepCellsLieWidthCellsBelowTheSurface) {
    // A flat surface at height h: the grid's liquid is φ ≤ -2 dx, the deep cells those with no
    // cell above -2 dx within width - 2 cells, so deep is φ ≤ -width·dx (cell centres), at any
    // sub-cell height and width.
    GridSpec g;
    g.n = {6, 40, 5};
    g.dx = 0.1;
    for (double width : {3.0, 4.0, 6.0})
        for (double h : {30.0, 30.25, 30.5, 31.93}) {
            Array3<float> phi(g.n);
            for (int k = 0; k < g.n.z; ++k)
                for (int j = 0; j < g.n.y; ++j)
                    for (int i = 0; i < g.n.x; ++i) phi(i, j, k) = float((j + 0.5 - h) * g.dx);
            Array3<uint8_t> band, tmp, near;
            band_cells(phi, g, width, nullptr, {}, band, tmp, near);
            for (int j = 0; j < g.n.y; ++j) {
                const double depth = h - (j + 0.5);  // cells below the surface
                const bool grid = -phi(2, j, 2) >= float(2 * g.dx);
                // The first cell at most -2 dx, then width - 2 more cells.
                const int first_grid = int(std::floor(h - 2.0 - 0.5 + 1e-9));  // highest j with φ ≤ -2 dx
                const bool deep = grid && j <= first_grid - int(width - 2);
                EXPECT_EQ(bool(band(2, j, 2) & kBandGridLiquid), grid) << "h " << h << " j " << j;
                EXPECT_EQ(bool(band(2, j, 2) & kBandDeep), deep) << "width " << width << " h " << h << " j " << j;
                if (deep) {
                    EXPECT_GE(depth, width - 1e-9);
                }
            }
        }
    // An obstacle keeps its neighbourhood's particles: cells within 2 dx of it are not deep.
    Array3<float> phi(g.n, float(-10 * g.dx)), solid(g.n, 1.0f);
    for (int k = 0; k < g.n.z; ++k)
        for (int i = 0; i < g.n.x; ++i) solid(i, 10, k) = -0.05f;
    Array3<uint8_t> band, tmp, near;
    band_cells(phi, g, 4.0, &solid, {}, band, tmp, near);
    EXPECT_FALSE(band(2, 10, 2) & kBandGridLiquid);  // the solid itself
    EXPECT_FALSE(band(2, 12, 2) & kBandDeep);
    EXPECT_TRUE(band(2, 20, 2) & kBandDeep);
}

namespace {
Scene pool(double h_cells, Index3 n, bool band) {
    Scene s = io::parse_scene(R"({"domain": {"min": [0, 0, 0], "max": [0.25, 1, 0.25], "resolution": [16, 64, 16]},
      "liquids": [{"shape": "box", "min": [0, 0, 0], "max": [1, 0.5, 1]}],
      "solver": {"narrow_band": {"enabled": true}}, "output": {"fps": 30}})", "pool.json");
    s.resolution = n;
    s.domain_max = Vec3d(n.x, n.y, n.z) * (1.0 / 64);
    s.liquids[0].shape = Shape::box({0, 0, 0}, {1, h_cells / 64.0, 1});
    s.solver.narrow_band = band;
    return s;
}
}  // namespace

TEST(NarrowBand, ADeepPoolStaysStillWithParticlesOnlyInTheBand) {
    // 60 cells deep: after 1 s nothing moves faster than 1 mm/s, the volume holds, and the
    // particles fill the band exactly: every cell less than width - 1 cells below the surface
    // holds particles, and none lies deeper than width + 1 cells.
    for (const double h : {60.37, 58.5}) {
        const Scene s = pool(h, {16, 64, 16}, true);
        Simulation sim(s);
        const FrameStats f0 = sim.measure();
        FrameStats f;
        while (sim.time() < 1.0 - 1e-9) f = sim.advance_frame();
        const double width = s.solver.narrow_band_width, dx = sim.grid().dx;
        std::printf("h = %.2f cells: %zu particles (%zu without the band), max speed %.2e m/s, volume %.2e\n", h, f.particles,
                    size_t(std::lround(16 * 16 * h * 8)), f.max_speed, f.liquid_volume / f0.liquid_volume - 1);
        EXPECT_LE(f.max_speed, 1e-3);
        EXPECT_LT(std::abs(f.liquid_volume / f0.liquid_volume - 1), 1e-3);
        const Particles& p = sim.particles();
        const double top = h * dx;
        double deepest = 0;
        for (size_t i = 0; i < p.size(); ++i) deepest = std::max(deepest, (top - p.y[i]) / dx);
        EXPECT_LE(deepest, width + 1.0) << "a particle left deep inside";
        std::vector<int> count(64 * 16 * 16, 0);
        for (size_t i = 0; i < p.size(); ++i) {
            const Index3 c = sim.grid().cell_of(p.position(i));
            ++count[sim.grid().cell_index(c.x, c.y, c.z)];
        }
        size_t missing = 0;
        for (int k = 0; k < 16; ++k)
            for (int j = 0; j < 64; ++j)
                for (int i = 0; i < 16; ++i) {
                    const double depth = h - (j + 1);  // of the cell's top face
                    if (depth >= 0 && depth < width - 1) missing += count[sim.grid().cell_index(i, j, k)] < 4;
                }
        EXPECT_EQ(missing, 0u) << "band cells near the surface without particles";
        EXPECT_LT(double(p.size()), 8.0 * 16 * 16 * (width + 1.5));
    }
}

TEST(NarrowBand, StillWaterStaysStillAtEightSubCellHeights) {
    for (int k = 0; k < 8; ++k) {
        const double h = 19 + k / 8.0;
        Scene s = pool(h, {32, 32, 32}, true);
        s.domain_max = {1, 1, 1};
        s.liquids[0].shape = Shape::box({0, 0, 0}, {1, h / 32.0, 1});
        Simulation sim(s);
        const FrameStats f0 = sim.measure();
        FrameStats f;
        while (sim.time() < 1.0 - 1e-9) f = sim.advance_frame();
        std::printf("h = %.3f cells: max speed %.2e m/s, volume drift %.1e, %zu particles of %zu\n", h, f.max_speed,
                    f.liquid_volume / f0.liquid_volume - 1, f.particles, size_t(32 * 32 * h * 8));
        EXPECT_LE(f.max_speed, 1e-3);
        EXPECT_LT(std::abs(f.liquid_volume / f0.liquid_volume - 1), 1e-3);
        EXPECT_LT(f.particles, size_t(0.4 * 32 * 32 * h * 8));  // the band holds about 5 of 19 layers
    }
}

namespace {
Scene splash() {
    return io::parse_scene(R"({"domain": {"max": [1, 1, 0.5], "resolution": [24, 24, 12]},
      "liquids": [{"shape": "box", "min": [0, 0, 0], "max": [0.4, 0.8, 1]}],
      "solver": {"narrow_band": {"enabled": true}, "transfer": "apic"},
      "output": {"fps": 30, "particle_attributes": ["age", "id"]}})", "splash.json");
}
bool same(const Particles& a, const Particles& b) {
    bool eq = a.size() == b.size();
    for (int c = 0; c < Particles::kChannels && eq; ++c) eq = a.channel(c) == b.channel(c);
    for (int c = 0; c < Particles::kAffineChannels && eq; ++c) eq = a.affine[c] == b.affine[c];
    return eq && a.age == b.age && a.id == b.id;
}
template <class T>
bool same_array(const Array3<T>& a, const Array3<T>& b) {
    return a.size() == b.size() && std::equal(a.span().begin(), a.span().end(), b.span().begin());
}
}  // namespace

TEST(NarrowBand, TheSameBitsForAnyThreadCountAndAcrossARestore) {
    // A dam break with the band on (the band moves, particles are removed and seeded): one and
    // two threads give the same bits, and a state taken at frame 4, through a checkpoint's bytes,
    // goes on as the run that never stopped.
    const Scene s = splash();
    auto run = [&](int threads, int frames) {
        ThreadLimit limit(threads);
        auto sim = std::make_unique<Simulation>(s);
        for (int f = 0; f < frames; ++f) sim->advance_frame();
        return sim;
    };
    auto one = run(1, 8), two = run(2, 8);
    EXPECT_TRUE(same(one->particles(), two->particles()));
    EXPECT_TRUE(same_array(one->velocity().u, two->velocity().u));
    auto half = run(2, 4);
    io::Checkpoint ck;
    ck.state = half->state();
    ASSERT_GT(ck.state.band.count(), 0u);
    const io::Checkpoint back = io::decode_checkpoint(io::encode_checkpoint(ck), "test.ckpt");
    EXPECT_TRUE(same_array(back.state.band, ck.state.band));
    for (int a = 0; a < 3; ++a) {  // NaN where not carried: compared by their bits
        const Array3<float>& x = back.state.carried[a];
        const Array3<float>& y = ck.state.carried[a];
        EXPECT_TRUE(x.size() == y.size() && std::memcmp(x.data(), y.data(), x.count() * sizeof(float)) == 0);
    }
    for (const SimulationStart start : {SimulationStart::Seeded, SimulationStart::ForRestore}) {
        Simulation resumed(s, start);
        resumed.restore(back.state);
        for (int f = 4; f < 8; ++f) resumed.advance_frame();
        EXPECT_TRUE(same(resumed.particles(), one->particles()));
    }
    EXPECT_LT(one->particles().size(), size_t(24 * 24 * 12 * 0.4 * 0.8 * 8));
    // A state without a band does not resume a run with one.
    SimulationState none = half->state();
    none.band = Array3<uint8_t>();
    Simulation other(s, SimulationStart::ForRestore);
    EXPECT_THROW(other.restore(none), InputError);
}

TEST(NarrowBand, BadKeysAreRefusedWithThePlace) {
    auto error = [](const std::string& solver) {
        try {
            io::parse_scene(R"({"domain": {"resolution": 16}, "solver": )" + solver + "}", "nb.json");
        } catch (const InputError& e) {
            return std::string(e.what());
        }
        return std::string();
    };
    EXPECT_NE(error(R"({"narrow_band": {"width": 2}})").find("nb.json:/solver/narrow_band/width: expected a number in [3, 64]"),
              std::string::npos) << error(R"({"narrow_band": {"width": 2}})");
    EXPECT_NE(error(R"({"narrow_band": {"enabled": 1}})").find("/solver/narrow_band/enabled: expected true or false"),
              std::string::npos);
    EXPECT_NE(error(R"({"narrow_band": {"wdith": 4}})").find("unknown key 'wdith'"), std::string::npos);
    try {
        io::parse_scene(R"({"domain": {"resolution": 16}, "solver": {"narrow_band": {"enabled": true}},
          "liquids": [{"shape": "box", "min": [0, 0, 0], "max": [1, 0.3, 1], "viscosity": 2},
                      {"shape": "box", "min": [0, 0.3, 0], "max": [1, 0.5, 1]}]})", "nb.json");
        ADD_FAILURE() << "two viscosities accepted";
    } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("nb.json:/solver/narrow_band/enabled: the narrow band's deep liquid carries one viscosity"),
                  std::string::npos) << e.what();
    }
    const std::string no_tracking = error(R"({"narrow_band": {"enabled": true}, "level_set": {"surface_tolerance": 0}})");
    EXPECT_NE(no_tracking.find("/solver/narrow_band/enabled: the narrow band needs the tracked surface"), std::string::npos)
        << no_tracking;
}

TEST(NarrowBand, TwoColouredLiquidsKeepTheirColoursThroughTheDeepLiquid) {
    // A column whose blue core lies deeper than the band (no particle there at the start) under
    // a red skin: as it collapses down a channel the core's liquid comes up into the band, and
    // its new particles must be blue (the grid carried the colour), as the run with every
    // particle has it, and no colour in between.
    const char* text = R"({"domain": {"min": [0, 0, 0], "max": [2, 1, 0.25], "resolution": [64, 32, 8]},
      "liquids": [{"shape": "box", "min": [0, 0, 0], "max": [0.3, 0.5, 1], "color": [0, 0, 1]},
                  {"shape": "box", "min": [0.3, 0, 0], "max": [0.5, 0.8, 1], "color": [1, 0, 0]},
                  {"shape": "box", "min": [0, 0.5, 0], "max": [0.3, 0.8, 1], "color": [1, 0, 0]}],
      "output": {"fps": 20, "particle_attributes": ["color"]}})";
    std::vector<double> blue[2];
    for (const bool band : {false, true}) {
        Scene s = io::parse_scene(text, "colours.json");
        s.solver.narrow_band = band;
        Simulation sim(s);
        const Particles& p0 = sim.particles();
        if (band) {  // the core is deep: no blue particle at the start
            size_t b = 0;
            for (size_t i = 0; i < p0.size(); ++i) b += p0.color[2][i] > 0.5f;
            EXPECT_EQ(b, 0u);
        }
        for (int f = 1; f <= 30; ++f) {
            sim.advance_frame();
            if (f % 10) continue;
            const Particles& p = sim.particles();
            size_t n = 0, b = 0, mixed = 0;
            for (size_t i = 0; i < p.size(); ++i) {
                if (p.x[i] < 0.8f) continue;
                ++n;
                b += p.color[2][i] > 0.5f;
                mixed += std::abs(p.color[2][i] - 0.5f) < 0.45f || std::abs(p.color[0][i] + p.color[2][i] - 1.0f) > 0.05f;
            }
            EXPECT_EQ(mixed, 0u) << "frame " << f;
            blue[band].push_back(double(b) / double(std::max<size_t>(n, 1)));
        }
    }
    for (size_t q = 0; q < blue[0].size(); ++q) {
        std::printf("t = %.1f s: blue share downstream %.3f with every particle, %.3f with the band\n", 0.5 * double(q + 1), blue[0][q],
                    blue[1][q]);
        EXPECT_NEAR(blue[1][q], blue[0][q], 0.05);
    }
    EXPECT_GT(blue[1].back(), 0.25);
}

// With the band the deep cells are never seeded (SeedParams::skip): the simulation starts with
// exactly the particles of the full seeding outside the deep cells, in the same order and with
// the same bits, and the deep liquid's faces carry the liquid's own velocity (a rotation's,
// which varies across the pool) and the liquid's colour waits in its deep cells.
TEST(NarrowBand, TheDeepCellsAreNeverSeeded) {
    for (const double h : {40.3, 47.5}) {
        Scene s = pool(h, {16, 64, 16}, true);
        s.liquids[0].velocity = {0.05, 0, -0.02};
        s.liquids[0].angular_velocity = {0, 0.4, 0};
        s.liquids[0].color = Vec3d(0.9, 0.2, 0.1);
        s.output.particle_attributes = kAttrColor;
        const Simulation sim(s);
        const Particles& p = sim.particles();
        const Array3<uint8_t>& band = sim.band();
        const GridSpec g = sim.grid();
        // The full seeding, filtered by the band's deep cells.
        SeedParams sp;
        sp.particles_per_cell = s.solver.particles_per_cell;
        sp.seed = s.solver.seed;
        sp.jitter = s.solver.jitter;
        sp.attributes = kAttrColor;
        const Particles all = seed_liquids(s.liquids, g, sp, nullptr);
        std::vector<size_t> kept;
        for (size_t q = 0; q < all.size(); ++q) {
            const Index3 c = g.cell_of(all.position(q));
            if (!(band(c.x, c.y, c.z) & kBandDeep)) kept.push_back(q);
        }
        ASSERT_LT(kept.size(), all.size() / 2);  // the pool is mostly deep
        ASSERT_EQ(p.size(), kept.size());
        for (size_t q = 0; q < kept.size(); ++q) {
            ASSERT_EQ(p.x[q], all.x[kept[q]]);
            ASSERT_EQ(p.y[q], all.y[kept[q]]);
            ASSERT_EQ(p.z[q], all.z[kept[q]]);
            ASSERT_EQ(p.vx[q], all.vx[kept[q]]);
            ASSERT_EQ(p.vz[q], all.vz[kept[q]]);
        }
        // Every face between two deep cells: the liquid's velocity there.
        const MacVelocity& v = sim.velocity();
        int faces = 0;
        for (int k = 1; k < g.n.z; ++k)
            for (int j = 0; j < g.n.y; ++j)
                for (int i = 0; i < g.n.x; ++i) {
                    if (!((band(i, j, k) & band(i, j, k - 1)) & kBandDeep)) continue;
                    const Vec3d x = g.face_center(2, i, j, k);
                    EXPECT_NEAR(v.w(i, j, k), s.liquids[0].velocity_at(x).z, 1e-6);
                    ++faces;
                }
        EXPECT_GT(faces, 1000);
        // The colour the deep cells hand to the particles seeded there when the band moves down.
        const SimulationState st = sim.state();
        ASSERT_EQ(st.band_attributes.size(), 3u);
        ASSERT_TRUE(band(8, 10, 8) & kBandDeep);
        EXPECT_EQ(st.band_attributes[0](8, 10, 8), 0.9f);
        EXPECT_EQ(st.band_attributes[2](8, 10, 8), 0.1f);
    }
}
