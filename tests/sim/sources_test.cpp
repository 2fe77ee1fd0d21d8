// Liquid that comes and goes (stages/sources.h) and force fields (stages/forces.h): each stage
// against a count or a formula worked out by hand, and whole runs that must stay deterministic
// and resume bit for bit with them on. The long physics cases (flux into a tank, bookkeeping of
// the shipped scenes, a river's steady volume) are in tests/slow and the validation suite.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>

#include "flipsim/core/error.h"
#include "flipsim/core/parallel.h"
#include "flipsim/sim/simulation.h"
#include "flipsim/stages/forces.h"
#include "flipsim/stages/sources.h"
#include "io/scene_json.h"
#include "../test_util.h"

using namespace flipsim;

namespace {

Source box_source(Vec3d lo, Vec3d hi, Vec3d v) {
    Source s;
    s.shape = Shape::box(lo, hi);
    s.velocity = v;
    s.pivot = s.shape.center;
    return s;
}

/// Every channel and attribute the same, bit for bit.
bool same_bits(const Particles& a, const Particles& b) {
    if (a.size() != b.size() || a.attributes() != b.attributes()) return false;
    std::vector<std::vector<char>> bytes_a, bytes_b;
    auto bytes = [](std::vector<std::vector<char>>& out) {
        return [&out](const auto& v) {
            out.emplace_back(reinterpret_cast<const char*>(v.data()), reinterpret_cast<const char*>(v.data() + v.size()));
        };
    };
    a.for_each_array(bytes(bytes_a));
    b.for_each_array(bytes(bytes_b));
    return bytes_a == bytes_b;
}

/// What the substep does to the liquid in the sources between the transfers: it moves with
/// them by v dt (the particles binned first, as the simulation's are).
void move_in_sources(const std::vector<Source>& src, double t, double dt, const GridSpec& g, Particles& p) {
    ParticleBins bins;
    BinScratch scratch;
    bin_particles(p, g, bins, scratch);
    InSources in;
    find_in_sources(place_sources(src, t, dt, g), bins, g, p, in);
    move_with_sources(in, dt, p);
}

std::string error_of(const std::string& scene) {
    try {
        io::parse_scene(scene, "s.json", {});
    } catch (const InputError& e) {
        return e.what();
    }
    return "";
}

}  // namespace

// A box of whole cells fills with exactly particles_per_cell particles a cell, all inside it,
// with its velocity; a second call at the same time adds nothing.
TEST(Sources, ABoxSourceFillsItsCellsExactlyOnce) {
    const GridSpec g = test::grid(16, 16, 16, 1.0 / 16);
    for (int ppc : {8, 6, 27}) {
        SCOPED_TRACE(ppc);
        const std::vector<Source> src = {box_source({0.25, 0.5, 0.25}, {0.5, 0.75, 0.5}, {0, -1, 0})};
        SeedParams sp;
        sp.particles_per_cell = ppc;
        Particles p;
        std::vector<uint32_t> from;
        EmitScratch scratch;
        const auto placed = place_sources(src, 0.0, 0.01, g);
        ASSERT_EQ(placed.size(), 1u);
        EmitCounts c = emit_from_sources(placed, g, sp, nullptr, p, from, scratch);
        ASSERT_EQ(p.size(), size_t(4 * 4 * 4 * ppc));
        EXPECT_EQ(c.net[0], int64_t(p.size()));
        EXPECT_EQ(from.size(), p.size());
        for (size_t i = 0; i < p.size(); ++i) {
            ASSERT_TRUE(src[0].shape.contains(p.position(i)));
            ASSERT_EQ(p.vy[i], -1.0f);
        }
        c = emit_from_sources(placed, g, sp, nullptr, p, from, scratch);
        EXPECT_EQ(c.net[0], 0);
        EXPECT_EQ(p.size(), size_t(4 * 4 * 4 * ppc));
    }
}

// Liquid that moves through the source at its velocity leaves room for exactly the volume
// that entered: after the particles moved by v·t (as move_with_sources moves them), the
// source adds area · v·t · ppc / dx³ particles, whatever part of a sub-cell v·t is.
TEST(Sources, WhatASourceAddsIsItsFluxTimesTheTime) {
    const GridSpec g = test::grid(16, 32, 16, 1.0 / 16);
    const double v = 0.8;
    const std::vector<Source> src = {box_source({0.25, 1.25, 0.25}, {0.75, 1.75, 0.75}, {0, -v, 0})};
    SeedParams sp;
    Particles p;
    std::vector<uint32_t> from;
    EmitScratch scratch;
    emit_from_sources(place_sources(src, 0.0, 0.01, g), g, sp, nullptr, p, from, scratch);
    double t = 0, added = 0;
    for (double dt : {0.003, 0.0117, 0.0071, 0.02, 0.0049, 0.013}) {
        move_in_sources(src, t, dt, g, p);
        t += dt;
        added += double(emit_from_sources(place_sources(src, t, dt, g), g, sp, nullptr, p, from, scratch).net[0]);
    }
    const double expected = 0.5 * 0.5 * v * t * sp.particles_per_cell / (g.dx * g.dx * g.dx);
    EXPECT_NEAR(added, expected, 0.02 * expected) << "added " << added << " of " << expected;
}

// Liquid that splashes into a source does not crowd it: a sub-cell inside holds one particle.
TEST(Sources, AnOverfullSourceIsThinnedToItsSeedingDensity) {
    const GridSpec g = test::grid(8, 8, 8, 1.0 / 8);
    const std::vector<Source> src = {box_source({0.25, 0.25, 0.25}, {0.5, 0.5, 0.5}, {0, 0, 0})};
    SeedParams sp;
    Particles p;
    std::vector<uint32_t> from;
    EmitScratch scratch;
    emit_from_sources(place_sources(src, 0.0, 0.01, g), g, sp, nullptr, p, from, scratch);
    const size_t full = p.size();
    Particles twice = p;
    for (int c = 0; c < Particles::kChannels; ++c) twice.channel(c).insert(twice.channel(c).end(), p.channel(c).begin(), p.channel(c).end());
    const EmitCounts c = emit_from_sources(place_sources(src, 0.0, 0.01, g), g, sp, nullptr, twice, from, scratch);
    EXPECT_EQ(c.net[0], -int64_t(full));
    EXPECT_TRUE(same_bits(twice, p)) << "the first of each pair stays";
}

TEST(Sources, SeedingIsTheSameForAnyThreadCount) {
    const GridSpec g = test::grid(24, 24, 24, 1.0 / 24);
    Source cyl;
    cyl.shape = Shape::cylinder({0.5, 0.6, 0.5}, 0.2, 0.3, 1);
    cyl.velocity = {0.3, -1, 0.1};
    cyl.pivot = cyl.shape.center;
    std::vector<Particles> out;
    for (int threads : {1, 2, 4}) {
        ThreadLimit limit(threads);
        Particles p;
        std::vector<uint32_t> from;
        EmitScratch scratch;
        SeedParams sp;
        for (double t : {0.0, 0.01, 0.025}) {
            move_in_sources({cyl}, t, 0.01, g, p);
            emit_from_sources(place_sources({cyl}, t, 0.01, g), g, sp, nullptr, p, from, scratch);
        }
        out.push_back(p);
    }
    EXPECT_GT(out[0].size(), 1000u);
    EXPECT_TRUE(same_bits(out[0], out[1]));
    EXPECT_TRUE(same_bits(out[0], out[2]));
}

// Only between start and end; a moving source is where its motion puts it, and its velocity
// turns with it.
TEST(Sources, ActiveWindowAndMotion) {
    const GridSpec g = test::grid(16, 16, 16, 1.0 / 16);
    Source s = box_source({0.1, 0.1, 0.1}, {0.3, 0.3, 0.3}, {1, 0, 0});
    s.start = 0.5;
    s.end = 1.0;
    EXPECT_TRUE(place_sources({s}, 0.49, 0.01, g).empty());
    EXPECT_EQ(place_sources({s}, 0.5, 0.01, g).size(), 1u);
    EXPECT_TRUE(place_sources({s}, 1.0, 0.01, g).empty());
    s.start = 0;
    s.end = kForever;
    s.motion.kind = MotionKind::Constant;
    s.motion.velocity = {0.5, 0, 0};
    s.motion.angular_velocity_degrees = {0, 0, 90};  // a quarter turn a second about z
    const PlacedRegion r = place_sources({s}, 1.0, 0.01, g)[0];
    EXPECT_TRUE(r.contains({0.7, 0.2, 0.2}));   // moved by 0.5 in x
    EXPECT_FALSE(r.contains({0.2, 0.2, 0.2}));
    EXPECT_NEAR(r.velocity.x, 0.0, 1e-12);       // [1, 0, 0] turned by 90° about z
    EXPECT_NEAR(r.velocity.y, 1.0, 1e-12);
    s.add_motion_velocity = true;
    const PlacedRegion m = place_sources({s}, 1.0, 0.01, g)[0];
    // At the pivot the motion adds only its translation.
    const Vec3d v = m.velocity_at(s.motion.at(1.0, s.pivot).apply(s.pivot));
    EXPECT_NEAR(v.x, 0.5, 1e-9);
    EXPECT_NEAR(v.y, 1.0, 1e-9);
}

TEST(Sinks, DrainRemovesWhatIsInsideAndOpensItsCellsToAir) {
    const GridSpec g = test::grid(8, 8, 8, 1.0 / 8);
    Sink sink;
    sink.shape = Shape::box({0, 0, 0}, {0.25, 0.25, 1});
    Particles p;
    for (int i = 0; i < 8; ++i) p.push_back({(i + 0.5) / 8, 0.1, 0.5}, {0, 0, 0});
    const auto placed = place_sinks({sink}, 0.0, g);
    EXPECT_EQ(drain_sinks(placed, p), 2u);
    ASSERT_EQ(p.size(), 6u);
    EXPECT_FLOAT_EQ(p.x[0], 2.5f / 8);
    Array3<float> phi(g.n, -1.0f);
    CellLabels labels(g.n, uint8_t(kFluid));
    open_sinks(placed, g, {&phi}, labels);
    EXPECT_EQ(labels(0, 0, 4), kAir);
    EXPECT_NEAR(phi(0, 0, 4), 1.0 / 16, 1e-6);  // the cell centre is 1/16 inside the sink
    EXPECT_EQ(labels(2, 0, 4), kFluid);
    EXPECT_EQ(phi(2, 0, 4), -1.0f);
}

TEST(ForceFields, PointVortexAndDragFollowTheirFormulas) {
    ForceField point;
    point.kind = ForceKind::Point;
    point.center = {1, 0, 0};
    point.strength = 2;
    Vec3d a = point.acceleration({0, 0, 0});
    EXPECT_NEAR(a.x, 2, 1e-12);
    EXPECT_NEAR(length(a), 2, 1e-12);
    point.falloff = 4;  // linear: 1 - r/R = 0.75 at r = 1
    EXPECT_NEAR(point.acceleration({0, 0, 0}).x, 1.5, 1e-12);
    EXPECT_EQ(length(point.acceleration({1, 0, 0})), 0.0);  // no direction at the centre
    point.region = Shape::sphere({1, 0, 0}, 0.5);
    EXPECT_EQ(length(point.acceleration({0, 0, 0})), 0.0);  // outside its region
    ForceField vortex;
    vortex.kind = ForceKind::Vortex;
    vortex.axis = {0, 1, 0};
    vortex.strength = 3;
    a = vortex.acceleration({1, 5, 0});  // ŷ × x̂ = -ẑ
    EXPECT_NEAR(a.z, -3, 1e-12);
    EXPECT_NEAR(a.x, 0, 1e-12);
    // Drag: u relaxes toward the wind exactly, at any rate.
    const GridSpec g = test::grid(4, 4, 4, 0.25);
    CellLabels labels(g.n, uint8_t(kFluid));
    const FaceWeights w(g, 1.0f);
    MacVelocity vel(g);
    vel.u.fill(1.0f);
    ForceField drag;
    drag.kind = ForceKind::Drag;
    drag.wind = {3, 0, 0};
    drag.rate = 1e4;
    apply_force_fields({drag}, 0, 0.5, labels, w, g, vel);
    EXPECT_FLOAT_EQ(vel.u(1, 1, 1), 3.0f);
    drag.rate = 2;
    vel.u.fill(1.0f);
    apply_force_fields({drag}, 0, 0.25, labels, w, g, vel);
    EXPECT_NEAR(vel.u(1, 1, 1), 3 - 2 * std::exp(-0.5), 1e-6);
    drag.start = 1;  // not yet
    vel.u.fill(1.0f);
    apply_force_fields({drag}, 0.5, 0.25, labels, w, g, vel);
    EXPECT_EQ(vel.u(1, 1, 1), 1.0f);
}

namespace {
const char* kComesAndGoes = R"({"name": "cg", "domain": {"resolution": 16,
    "sides": {"x_min": {"type": "inflow", "velocity": [0.5, 0, 0], "level": 0.3}, "x_max": "open"}},
  "liquids": [{"shape": "box", "min": [0, 0, 0], "max": [1, 0.25, 1]}],
  "sources": [{"shape": "sphere", "center": [0.5, 0.7, 0.5], "radius": 0.1, "velocity": [0, -1, 0], "end": 0.2,
               "motion": {"type": "constant", "velocity": [0.2, 0, 0]}, "add_motion_velocity": true}],
  "sinks": [{"shape": "box", "min": [0.4, 0, 0.4], "max": [0.6, 0.1, 0.6], "start": 0.05}],
  "forces": [{"type": "vortex", "center": [0.5, 0, 0.5], "axis": [0, 1, 0], "strength": 2, "falloff": 0.5},
             {"type": "drag", "wind": [0, 0, 1], "rate": 0.5, "region": {"shape": "box", "min": [0, 0, 0], "max": [0.5, 1, 1]}}],
  "solver": {"color_diffusion": 0.002},
  "output": {"fps": 30, "particle_attributes": ["age", "source", "id", "color"]}})";
}  // namespace

TEST(Sources, RunWithSourcesSinksInflowAndForcesIsTheSameForAnyThreadCount) {
    const Scene s = io::parse_scene(kComesAndGoes, "cg.json", {});
    std::vector<Particles> out;
    std::vector<FrameStats> last;
    for (int threads : {1, 2, 4}) {
        ThreadLimit limit(threads);
        Simulation sim(s);
        FrameStats f;
        for (int k = 0; k < 8; ++k) f = sim.advance_frame();
        out.push_back(sim.particles());
        last.push_back(f);
    }
    EXPECT_GT(last[0].inflow, 0);
    EXPECT_GT(last[0].drained, 0u);
    EXPECT_TRUE(same_bits(out[0], out[1]));
    EXPECT_TRUE(same_bits(out[0], out[2]));
}

TEST(Sources, RunWithSourcesResumesBitForBit) {
    const Scene s = io::parse_scene(kComesAndGoes, "cg.json", {});
    Simulation whole(s);
    for (int k = 0; k < 7; ++k) whole.advance_frame();
    Simulation first(s);
    for (int k = 0; k < 3; ++k) first.advance_frame();
    Simulation resumed(s);
    resumed.restore(first.state());
    for (int k = 3; k < 7; ++k) resumed.advance_frame();
    EXPECT_TRUE(same_bits(resumed.particles(), whole.particles()));
    EXPECT_EQ(resumed.volume_target(), whole.volume_target());
    EXPECT_EQ(resumed.tracked_target(), whole.tracked_target());
    EXPECT_GT(whole.tracked_target(), 0.0);
    EXPECT_EQ(resumed.state().next_id, whole.state().next_id);
}

// Ages grow by each substep's dt from 0 at seeding; ids are unique for the run; a particle's
// source is its liquid's index, or the number of liquids plus its source's (and inflow sides
// after the sources); colours are their source's, or the default blue.
TEST(Attributes, AgesIdsSourcesAndColoursFollowTheParticles) {
    Scene s = io::parse_scene(kComesAndGoes, "cg.json", {});
    s.sources[0].color = Vec3d(1, 0, 0);
    Simulation sim(s);
    for (int k = 0; k < 6; ++k) sim.advance_frame();
    const Particles& p = sim.particles();
    ASSERT_EQ(p.attributes(), uint32_t(kAttrAge | kAttrId | kAttrSource | kAttrColor));
    std::vector<uint32_t> ids = p.id;
    std::sort(ids.begin(), ids.end());
    EXPECT_EQ(std::adjacent_find(ids.begin(), ids.end()), ids.end()) << "ids are unique";
    size_t initial = 0, from_source = 0, from_inflow = 0;
    for (size_t i = 0; i < p.size(); ++i) {
        ASSERT_LE(p.age[i], sim.time() * (1 + 1e-6));
        if (p.source[i] == 0) {
            ++initial;
            // Seeded at t = 0 (or reseeded from such a particle): as old as the run.
            EXPECT_NEAR(p.age[i], sim.time(), 1e-5) << i;
            EXPECT_FLOAT_EQ(p.color[2][i], 0.8f);
        } else if (p.source[i] == 1) {
            ++from_source;
            EXPECT_FLOAT_EQ(p.color[0][i], 1.0f);
            EXPECT_FLOAT_EQ(p.color[1][i], 0.0f);
        } else {
            ASSERT_EQ(p.source[i], 2u);  // the inflow side
            ++from_inflow;
        }
    }
    EXPECT_GT(initial, 1000u);
    EXPECT_GT(from_source, 10u);
    EXPECT_GT(from_inflow, 10u);
}

TEST(Sources, BadSourcesSinksForcesAndSidesNameTheKey) {
    const std::string head = R"({"domain": {"resolution": 8}, )";
    const std::pair<std::string, std::string> cases[] = {
        {R"("sources": [{"shape": "sphere", "center": [3, 0.5, 0.5], "radius": 0.1}]})",
         "s.json:/sources/0: the source lies outside the domain"},
        {R"("sources": [{"shape": "sphere", "center": [0.5, 0.5, 0.5], "radius": 0.1, "start": 2, "end": 1}]})",
         "s.json:/sources/0/end: expected end > start (2 s), got 1"},
        {R"("sources": [{"shape": "sphere", "center": [0.5, 0.5, 0.5], "radius": 0.1, "color": [0.5, 1.5, 0]}]})",
         "s.json:/sources/0/color/1: expected a number in [0, 1], got 1.5"},
        {R"("sources": [{"shape": "plane", "point": [0.5, 0.5, 0.5], "normal": [0, 1, 0]}]})",
         "s.json:/sources/0/shape: a source cannot be a plane"},
        {R"("sinks": [{"shape": "box", "min": [0, -2, 0], "max": [1, -1, 1]}]})", "s.json:/sinks/0: the sink lies outside the domain"},
        {R"("forces": [{"type": "drag", "rate": -1}]})", "s.json:/forces/0/rate: expected a number in [0, 1000000], got -1"},
        {R"("forces": [{"type": "point", "center": [0, 0, 0], "strength": "x"}]})", "s.json:/forces/0/strength: expected a number"},
        {R"("forces": [{"type": "gust"}]})", "s.json:/forces/0/type: expected one of \"point\", \"vortex\", \"drag\""},
        {R"("forces": [{"type": "vortex", "center": [0, 0, 0], "strength": 1, "axis": [0, 0, 0]}]})",
         "s.json:/forces/0/axis: expected a non-zero axis vector"},
        {R"("forces": [{"type": "drag", "rate": 1, "region": {"shape": "cylinder"}}]})",
         "s.json:/forces/0/region/shape: expected one of \"box\", \"sphere\""},
        {R"("output": {"particle_attributes": ["colour"]}})",
         "s.json:/output/particle_attributes/0: expected one of \"affine\", \"age\", \"source\", \"id\", \"color\", got a string \"colour\""},
        {R"("liquids": [{"shape": "sphere", "center": [0.5, 0.5, 0.5], "radius": 0.1, "color": [0, 0, -1]}]})",
         "s.json:/liquids/0/color/2: expected a number in [0, 1], got -1"},
        {R"("solver": {"color_diffusion": -1}})", "s.json:/solver/color_diffusion: expected a number in [0, 10], got -1"},
        {R"("output": {"vtk": "yes"}})", "s.json:/output/vtk: expected true or false"},
    };
    for (const auto& [tail, message] : cases) {
        SCOPED_TRACE(tail);
        const std::string e = error_of(head + tail);
        EXPECT_NE(e.find(message), std::string::npos) << e;
    }
    std::string e = error_of(R"({"domain": {"resolution": 8, "sides": {"x_min": {"type": "inflow", "velocity": [1, 0, 0], "level": 1.5}}}})");
    EXPECT_NE(e.find("s.json:/domain/sides/x_min/level: expected a level within the domain, at most 1 m above its lowest point, got 1.5"),
              std::string::npos) << e;
    e = error_of(R"({"gravity": [0, 0, 0], "domain": {"sides": {"x_min": {"type": "inflow", "velocity": [1, 0, 0], "level": 0.5}}}})");
    EXPECT_NE(e.find("s.json:/domain/sides/x_min/level: an inflow's level is measured against gravity"), std::string::npos) << e;
    e = error_of(R"({"domain": {"sides": {"x_min": {"type": "inflow", "level": 0.5}}}})");
    EXPECT_NE(e.find("s.json:/domain/sides/x_min/velocity: missing required key 'velocity'"), std::string::npos) << e;
    e = error_of(R"({"domain": {"sides": {"x_min": {"type": "inflow", "velocity": [1, 0, 0], "lvl": 0.5}}}})");
    EXPECT_NE(e.find("s.json:/domain/sides/x_min/lvl: unknown key 'lvl' (did you mean 'level'?)"), std::string::npos) << e;
}

// The resolved scene reads back to itself (scene.json, resume).
TEST(Sources, ResolvedSceneWithSourcesReadsBackToTheSameText) {
    const Scene s = io::parse_scene(kComesAndGoes, "cg.json", {});
    const std::string once = io::scene_to_json(s);
    EXPECT_EQ(io::scene_to_json(io::parse_scene(once, "cg.json", {})), once);
    EXPECT_NE(once.find("\"sources\""), std::string::npos);
    EXPECT_NE(once.find("\"type\": \"inflow\""), std::string::npos);
    // Without them, no such keys: older resolved scenes read as they were.
    EXPECT_EQ(io::scene_to_json(io::default_scene()).find("\"sources\""), std::string::npos);
}

// Colour diffusion (stages/color_diffusion.h): nothing changes without it; the cell sums of a
// channel are kept (the Laplacian has no flux out of the liquid); one very long step mixes a
// connected body of liquid to its mean; liquid that touches no other keeps its colour.
TEST(Attributes, ColorDiffusionKeepsTheCellSumsAndMixesTowardTheMean) {
    const GridSpec g = test::grid(8, 1, 1, 0.125);
    Particles p;
    p.set_attributes(kAttrColor);
    for (int i = 0; i < 8; ++i)
        if (i != 6)  // cell 6 empty: cell 7 is on its own
            for (int q = 0; q < 2; ++q) {
                p.push_back({(i + 0.25 + 0.5 * q) * 0.125, 0.06, 0.06}, {0, 0, 0});
                p.color[0].back() = i < 3 ? 1.0f : 0.0f;
            }
    ParticleBins bins;
    BinScratch scratch;
    bin_particles(p, g, bins, scratch);
    ColorDiffusionScratch cs;
    const Particles before = p;
    EXPECT_EQ(diffuse_colors(g, 0.0, 0.1, bins, p, cs), 0);
    EXPECT_EQ(p.color[0], before.color[0]);
    diffuse_colors(g, 1e-3, 0.05, bins, p, cs);
    double sum = 0;
    for (float c : p.color[0]) sum += c;
    EXPECT_NEAR(sum, 6.0, 1e-4) << "3 red cells of 2 particles";
    EXPECT_GT(p.color[0][6], 0.0f) << "red has reached cell 3";
    diffuse_colors(g, 1e6, 1.0, bins, p, cs);
    for (size_t i = 0; i + 2 < p.size(); ++i) EXPECT_NEAR(p.color[0][i], 0.5, 1e-4) << i;  // 6 cells, 3 of them red
    EXPECT_EQ(p.color[0][p.size() - 1], 0.0f);
}
