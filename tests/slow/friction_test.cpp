// Friction (stages/friction.h): a liquid block released on a 30° slope runs out far less at
// friction 1 than free-slip, in between at 0.25 (Coulomb, μ = 1/3 < tan 30°), and friction 0
// is today's bits.
#include <gtest/gtest.h>

#include <algorithm>

#include "flipsim/core/error.h"
#include "flipsim/sim/simulation.h"
#include "io/scene_json.h"

using namespace flipsim;

namespace {
// A 2 m channel, a plane sloping down at 30° from (0, 0.6) to the floor at x = 1.04, and a
// block of liquid at its top. `f` on the slope and the domain sides; n cells along x.
Scene slope(const std::string& f, int n, double top = 0.68) {
    const std::string res = "[" + std::to_string(n) + "," + std::to_string(n * 7 / 20) + "," + std::to_string(n / 20) + "]";
    return io::parse_scene(R"({"domain": {"min": [0,0,0], "max": [2,0.7,0.1], "resolution": )" + res +
                               (f.empty() ? std::string() : R"(, "friction": )" + f) + R"(},
        "liquids": [{"shape": "box", "min": [0,0.4,0], "max": [0.15,)" + std::to_string(top) + R"(,0.1]}],
        "obstacles": [{"shape": "plane", "point": [0,0.6,0], "normal": [0.5,0.8660254,0])" +
                               (f.empty() ? std::string() : R"(, "friction": )" + f) + R"(}],
        "output": {"fps": 30, "frames": 15}})",
                           "slope.json");
}
double front(const Particles& p) { return *std::max_element(p.x.begin(), p.x.end()); }
// How far the front has run after 0.5 s.
double run_out(const Scene& s) {
    Simulation sim(s);
    const double x0 = front(sim.particles());
    for (int f = 0; f < 15; ++f) sim.advance_frame();
    return front(sim.particles()) - x0;
}
}  // namespace

TEST(Friction, OnASlopeNoSlipHoldsTheFrontBackAndCoulombLiesBetween) {
    for (const int n : {120, 160})
        for (const double top : {0.62, 0.68}) {
            const double free = run_out(slope("0", n, top));
            const double quarter = run_out(slope("0.25", n, top));
            const double stuck = run_out(slope("1", n, top));
            EXPECT_GT(free, 0.5) << n << " cells, top " << top;  // g sin 30° for 0.5 s, and the collapse
            EXPECT_LT(stuck, 0.7 * free) << n << " cells, top " << top;
            EXPECT_LT(quarter, free) << n << " cells, top " << top;
            EXPECT_GT(quarter, stuck) << n << " cells, top " << top;
        }
}

TEST(Friction, ZeroIsFreeSlipBitForBit) {
    Simulation a(slope("", 80)), b(slope("0", 80));
    for (int f = 0; f < 5; ++f) {
        a.advance_frame();
        b.advance_frame();
    }
    ASSERT_EQ(a.particles().size(), b.particles().size());
    for (size_t i = 0; i < a.particles().size(); ++i) {
        ASSERT_EQ(a.particles().x[i], b.particles().x[i]);
        ASSERT_EQ(a.particles().vx[i], b.particles().vx[i]);
    }
}

TEST(Friction, OutOfRangeIsAnErrorNamingTheKey) {
    for (const auto& [text, key] : {std::pair{R"({"domain": {"friction": 1.5}})", "/domain/friction"},
                                    std::pair{R"({"domain": {"friction": -0.1}})", "/domain/friction"},
                                    std::pair{R"({"obstacles": [{"shape": "sphere", "center": [0.5,0.5,0.5], "radius": 0.1, "friction": 2}]})",
                                              "/obstacles/0/friction"}}) {
        try {
            io::parse_scene(text, "bad.json");
            ADD_FAILURE() << text;
        } catch (const InputError& e) {
            EXPECT_NE(std::string(e.what()).find(std::string("bad.json:") + key), std::string::npos) << e.what();
        }
    }
    // A resolved scene with friction reads back as itself.
    const Scene s = slope("0.3", 80);
    EXPECT_EQ(io::scene_to_json(io::parse_scene(io::scene_to_json(s), "scene.json")), io::scene_to_json(s));
}
