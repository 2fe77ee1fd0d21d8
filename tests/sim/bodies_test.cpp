// Rigid bodies (geometry/rigid_body.h, stages/bodies.h): mass properties against their formulas,
// the coupled operator symmetric and positive, wall contacts, a body held on every axis the same
// bits as a static obstacle, momentum shared between a body and a free ball of liquid, contacts
// between bodies, a body in a viscous liquid, and the same bits for any thread count (a body at its draft staying put:
// tests/slow/bodies_test.cpp).
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "flipsim/core/error.h"
#include "flipsim/core/parallel.h"
#include "flipsim/geometry/rigid_body.h"
#include "flipsim/pressure/poisson.h"
#include "flipsim/sim/simulation.h"
#include "io/scene_json.h"
#include "../test_util.h"
#include "body_momentum_case.h"

using namespace flipsim;

namespace {
constexpr double kPi = 3.14159265358979323846;

std::string error_of(const std::string& text) {
    try {
        io::parse_scene(text, "scenes/bad.json");
    } catch (const InputError& e) {
        return e.what();
    }
    return "(no error)";
}

// A tank 0.4 m across (32 cells) filled to `level`, with one obstacle.
std::string tank(double level, const std::string& obstacle, const std::string& extra = "") {
    return R"({"domain": {"min": [0,0,0], "max": [0.4,0.4,0.4], "resolution": 32},)" + extra +
           R"("liquids": [{"shape": "box", "min": [0,0,0], "max": [0.4,)" + std::to_string(level) + R"(,0.4]}],
              "obstacles": [)" + obstacle + R"(],
              "output": {"fps": 30, "frames": 60}})";
}

using test::momentum;
}  // namespace

TEST(RigidBody, MassPropertiesOfTheAnalyticShapesAreTheirFormulas) {
    const double rho = 700;
    const MassProperties box = mass_properties(Shape::box({0, 0, 0}, {0.2, 0.1, 0.4}), rho);
    EXPECT_NEAR(box.mass, rho * 0.2 * 0.1 * 0.4, 1e-12);
    EXPECT_NEAR(box.inertia.m[0][0], box.mass * (0.01 + 0.16) / 12, 1e-12);
    EXPECT_NEAR(box.inertia.m[2][2], box.mass * (0.04 + 0.01) / 12, 1e-12);
    const MassProperties ball = mass_properties(Shape::sphere({1, 2, 3}, 0.3), rho);
    EXPECT_NEAR(ball.mass, rho * 4.0 / 3.0 * kPi * 0.027, 1e-9);
    EXPECT_NEAR(ball.inertia.m[1][1], 0.4 * ball.mass * 0.09, 1e-12);
    EXPECT_EQ(ball.center, Vec3d(1, 2, 3));
    const MassProperties cyl = mass_properties(Shape::cylinder({0, 0, 0}, 0.1, 0.5, 2), rho);
    EXPECT_NEAR(cyl.inertia.m[2][2], 0.5 * cyl.mass * 0.01, 1e-12);
    EXPECT_NEAR(cyl.inertia.m[0][0], cyl.mass * (3 * 0.01 + 0.25) / 12, 1e-12);
    // A rotated box: the inertia tensor turns with it; its trace and determinant do not change.
    Shape turned = Shape::box({0, 0, 0}, {0.2, 0.1, 0.4});
    turned.set_rotation({30, 10, 50});
    const MassProperties t = mass_properties(turned, rho);
    const auto trace = [](const Mat3& m) { return m.m[0][0] + m.m[1][1] + m.m[2][2]; };
    EXPECT_NEAR(trace(t.inertia), trace(box.inertia), 1e-12);
    EXPECT_GT(std::abs(t.inertia.m[0][1]), 1e-6);  // no longer diagonal
    EXPECT_NEAR(t.inertia.m[0][1], t.inertia.m[1][0], 1e-15);
}

TEST(RigidBody, SupportPointsAndWallContactsKeepABodyInside) {
    RigidBodySpec spec;
    spec.density = 500;
    const Shape box = Shape::box({0.1, 0.1, 0.1}, {0.3, 0.2, 0.3});
    spec.set_shape(box);
    RigidBodyState s = initial_state(spec);
    s.q = quat_from_rotation_vector({0, 0, 0.3});
    const Vec3d low = support_point(box, spec, s, {0, -1, 0});
    // The lowest corner of the box turned by 0.3 rad about z.
    EXPECT_NEAR(low.y, 0.15 - (0.1 * std::sin(0.3) + 0.05 * std::cos(0.3)), 1e-12);
    // Falling into the floor: it ends on the floor, no longer approaching it.
    s.x.y = 0.05;
    s.v = {0.3, -1.0, 0};
    EXPECT_TRUE(collide_with_walls(box, spec, {0, 0, 0}, {1, 1, 1}, s));
    EXPECT_NEAR(support_point(box, spec, s, {0, -1, 0}).y, 0.0, 1e-12);
    const Vec3d c = support_point(box, spec, s, {0, -1, 0});
    EXPECT_GE((s.v + cross(s.w, c - s.x)).y, -1e-12);
}

TEST(RigidBody, TheCoupledOperatorIsSymmetricAndPositive) {
    // A 6³ block of liquid under air, with two bodies of random J and SPD K.
    const Index3 n{6, 6, 6};
    CellLabels labels(n, kFluid);
    Array3<float> phi(n, -1.0f);
    for (int k = 0; k < 6; ++k)
        for (int i = 0; i < 6; ++i) { labels(i, 5, k) = kAir; phi(i, 5, k) = 0.5f; }
    MacArrays<float> w;
    w.resize(test::grid(6, 6, 6, 1.0));
    for (int a = 0; a < 3; ++a) w[a].fill(1.0f);
    PoissonSystem A;
    build_poisson(labels, phi, w, PoissonOptions{}, A);
    std::mt19937 rng(3);
    std::uniform_real_distribution<double> u(-1, 1);
    for (int b = 0; b < 2; ++b) {
        BodyCoupling c;
        for (int32_t x = b; x < int32_t(A.size()); x += 7) {
            c.unknowns.push_back(x);
            std::array<double, 6> j;
            for (double& v : j) v = u(rng);
            c.j.push_back(j);
        }
        double L[6][6] = {};
        for (auto& row : L)
            for (double& v : row) v = u(rng);
        for (int r = 0; r < 6; ++r)
            for (int d = 0; d < 6; ++d)
                for (int e = 0; e < 6; ++e) c.K[r][d] += 0.1 * L[r][e] * L[d][e];
        A.bodies.push_back(c);
    }
    std::vector<double> x(A.size()), y(A.size()), Ax(A.size()), Ay(A.size());
    for (double& v : x) v = u(rng);
    for (double& v : y) v = u(rng);
    apply_poisson(A, x, Ax);
    apply_poisson(A, y, Ay);
    double xAy = 0, yAx = 0, xAx = 0;
    for (size_t i = 0; i < A.size(); ++i) { xAy += x[i] * Ay[i]; yAx += y[i] * Ax[i]; xAx += x[i] * Ax[i]; }
    EXPECT_NEAR(xAy, yAx, 1e-10 * std::abs(xAy));
    EXPECT_GT(xAx, 0);
    // The coupling adds what it should: x·(J K Jᵀ) x ≥ 0 on top of the stencil.
    A.bodies.clear();
    std::vector<double> Ax0(A.size());
    apply_poisson(A, x, Ax0);
    double x0 = 0;
    for (size_t i = 0; i < A.size(); ++i) x0 += x[i] * Ax0[i];
    EXPECT_GT(xAx, x0);
}

TEST(RigidBody, BadInputNamesTheKey) {
    const std::string sphere = R"({"shape": "sphere", "center": [0.2,0.3,0.2], "radius": 0.05, "motion": )";
    EXPECT_NE(error_of(tank(0.2, sphere + R"({"type": "rigid", "density": 0}})")).find("/obstacles/0/motion/density"), std::string::npos);
    EXPECT_NE(error_of(tank(0.2, sphere + R"({"type": "rigid", "density": -3}})")).find("/obstacles/0/motion/density"), std::string::npos);
    EXPECT_NE(error_of(tank(0.2, sphere + R"({"type": "rigid"}})")).find("missing required key 'density'"), std::string::npos);
    EXPECT_NE(error_of(tank(0.2, sphere + R"({"type": "rigid", "density": 500, "friction": 1.5}})")).find("/obstacles/0/motion/friction"), std::string::npos);
    EXPECT_NE(error_of(tank(0.2, sphere + R"({"type": "rigid", "density": 500, "restitution": -1}})")).find("/obstacles/0/motion/restitution"), std::string::npos);
    EXPECT_NE(error_of(tank(0.2, sphere + R"({"type": "rigid", "density": 500, "fixed_axes": ["w"]}})")).find("/obstacles/0/motion/fixed_axes/0"), std::string::npos);
    EXPECT_NE(error_of(tank(0.2, R"({"shape": "sphere", "center": [0.2,0.38,0.2], "radius": 0.05, "motion": {"type": "rigid", "density": 500}})"))
                  .find("must start inside the domain"), std::string::npos);
    EXPECT_NE(error_of(tank(0.2, R"({"shape": "sphere", "center": [0.2,0.3,0.2], "radius": 0.05, "pivot": [0,0,0], "motion": {"type": "rigid", "density": 500}})"))
                  .find("/obstacles/0/pivot"), std::string::npos);
    // A resolved scene reads back as itself.
    const Scene s = io::parse_scene(tank(0.2, sphere + R"({"type": "rigid", "density": 500, "fixed_rotation": ["x", "z"], "velocity": [0.1, 0, 0]}})"), "x.json");
    const Scene t = io::parse_scene(io::scene_to_json(s), "scene.json");
    EXPECT_EQ(io::scene_to_json(s), io::scene_to_json(t));
    EXPECT_TRUE(t.obstacles[0].motion.rigid.fixed_rotation[0] && !t.obstacles[0].motion.rigid.fixed_rotation[1]);
}

TEST(RigidBody, ABodyHeldOnEveryAxisIsTheStaticObstacleBitForBit) {
    const std::string ball = R"({"shape": "sphere", "center": [0.2,0.23,0.2], "radius": 0.05, "motion": )";
    Simulation a(io::parse_scene(tank(0.17, ball + R"({"type": "static"}})"), "a.json"));
    Simulation b(io::parse_scene(tank(0.17, ball + R"({"type": "rigid", "density": 300, "fixed_axes": ["x","y","z"], "fixed_rotation": true}})"), "b.json"));
    for (int f = 0; f < 4; ++f) {
        a.advance_frame();
        b.advance_frame();
    }
    ASSERT_EQ(a.particles().size(), b.particles().size());
    for (size_t i = 0; i < a.particles().size(); ++i) {
        ASSERT_EQ(a.particles().x[i], b.particles().x[i]);
        ASSERT_EQ(a.particles().vy[i], b.particles().vy[i]);
    }
    EXPECT_EQ(b.bodies()[0].state.v, Vec3d());
}

TEST(RigidBody, ABodyAndAFreeBallOfLiquidShareTheirMomentum) {
    // At 32³ (the body 3.2 cells in radius) in two directions; 40³ and 48³ are in the slow
    // label (tests/slow/bodies_test.cpp).
    for (const char* v : {"[0.04, 0, 0]", "[0.04, 0.01, 0]"}) test::expect_body_momentum_held(32, v);
}

TEST(RigidBody, AViscousLiquidCarriesABodyWithTheMomentumHeld) {
    // Zero gravity, APIC, μ = 20 Pa·s: a ball set moving towards the centre of a free viscous
    // ball of liquid. The body takes part in the viscous solve, so the stress on it is the
    // liquid's reaction: the total holds (36 % gained in 1 s when the body did not feel it) and
    // both end up moving together at P/(m_body + m_liquid).
    Simulation sim(io::parse_scene(R"({"domain": {"min": [0,0,0], "max": [0.4,0.4,0.4], "resolution": 32},
        "gravity": [0,0,0], "solver": {"transfer": "apic"},
        "liquids": [{"shape": "sphere", "center": [0.2,0.2,0.2], "radius": 0.12, "viscosity": 20}],
        "obstacles": [{"shape": "sphere", "center": [0.15,0.2,0.2], "radius": 0.04,
                       "motion": {"type": "rigid", "density": 1000, "velocity": [0.04, 0, 0]}}],
        "output": {"fps": 20, "frames": 30}})", "viscous_momentum.json"));
    const double m = sim.particle_mass();
    const double mb = sim.scene().obstacles[0].motion.rigid.mass.mass;
    auto total = [&] { return momentum(sim.particles(), m) + sim.bodies()[0].state.v * mb; };
    const Vec3d p0 = total();
    const Vec3d common = p0 / (mb + m * double(sim.particles().size()));
    for (int f = 0; f < 30; ++f) sim.advance_frame();
    EXPECT_LT(length(total() - p0), 0.02 * length(p0));
    EXPECT_LT(length(sim.bodies()[0].state.v - common), 0.05 * length(common));
    EXPECT_LT(sim.bodies()[0].state.v.x, 0.1 * 0.04);  // it did slow down
}

TEST(RigidBody, AViscousSolveWithABodyHasTheSameBitsForAnyThreadCount) {
    const std::string box = R"({"shape": "box", "min": [0.15,0.22,0.12], "max": [0.25,0.27,0.22], "rotate": [0, 0, 20],
                                "motion": {"type": "rigid", "density": 600, "angular_velocity": [0, 40, 0]}})";
    std::string scene = tank(0.2, box);
    scene.replace(scene.find("0.4]}]"), 6, "0.4], \"viscosity\": 5}]");
    RigidBodyState first;
    for (const int threads : {1, 3}) {
        ThreadLimit limit(threads);
        Simulation sim(io::parse_scene(scene, "viscous_threads.json"));
        ASSERT_TRUE(sim.viscous());
        for (int f = 0; f < 4; ++f) sim.advance_frame();
        if (threads == 1) first = sim.bodies()[0].state;
        else EXPECT_EQ(sim.bodies()[0].state, first);
        EXPECT_GT(length(sim.bodies()[0].state.v), 0.0);
    }
}

TEST(RigidBody, TheSameBitsForAnyThreadCount) {
    const std::string ball = R"({"shape": "box", "min": [0.15,0.22,0.12], "max": [0.25,0.27,0.22], "rotate": [0, 0, 20],
                                 "motion": {"type": "rigid", "density": 600, "angular_velocity": [0, 40, 0]}})";
    std::vector<BodyRow> first;
    Particles ref;
    for (const int threads : {1, 2, 3}) {
        ThreadLimit limit(threads);
        Simulation sim(io::parse_scene(tank(0.2, ball), "threads.json"));
        for (int f = 0; f < 6; ++f) sim.advance_frame();
        if (threads == 1) {
            first = sim.bodies();
            ref = sim.particles();
            continue;
        }
        EXPECT_EQ(sim.bodies()[0].state, first[0].state) << threads << " threads";
        ASSERT_EQ(sim.particles().size(), ref.size());
        for (size_t i = 0; i < ref.size(); ++i) ASSERT_EQ(sim.particles().vx[i], ref.vx[i]) << threads << " threads";
    }
}

TEST(RigidBody, BodiesDoNotPassThroughEachOtherOrObstacles) {
    // A heavy box dropped onto a ball resting on the floor, beside a static sphere, in a little
    // water: at no frame does a surface point of one lie more than a third of a cell inside
    // another.
    Simulation sim(io::parse_scene(R"({"domain": {"min": [0,0,0], "max": [0.4,0.4,0.4], "resolution": 24},
        "liquids": [{"shape": "box", "min": [0,0,0], "max": [0.4,0.03,0.4]}],
        "obstacles": [{"shape": "sphere", "center": [0.2,0.05,0.2], "radius": 0.04, "motion": {"type": "rigid", "density": 2000}},
                      {"shape": "box", "min": [0.18,0.2,0.18], "max": [0.24,0.23,0.24], "rotate": [10, 0, 0],
                       "motion": {"type": "rigid", "density": 3000}},
                      {"shape": "sphere", "center": [0.26,0.05,0.27], "radius": 0.04}],
        "output": {"fps": 30, "frames": 20}})", "stack.json"));
    const Scene& sc = sim.scene();
    const double dx = sim.grid().dx;
    double worst = 0;
    for (int f = 0; f < 20; ++f) {
        sim.advance_frame();
        const std::vector<BodyRow> b = sim.bodies();
        for (int i = 0; i < 2; ++i) {
            const Obstacle& o = sc.obstacles[b[size_t(i)].obstacle];
            const Obstacle& other = sc.obstacles[b[size_t(1 - i)].obstacle];
            const Mat3 R = rotation_of(b[size_t(i)].state.q);
            for (const Vec3d& h : o.motion.rigid.hull) {
                const Vec3d p = b[size_t(i)].state.x + R * (h - o.motion.rigid.mass.center);
                worst = std::min(worst, body_sdf(other.shape, other.motion.rigid, b[size_t(1 - i)].state, p));
                worst = std::min(worst, sc.obstacles[2].shape.sdf(p));
                worst = std::min(worst, p.y);
            }
        }
    }
    EXPECT_GT(worst, -dx / 3);
    // The box did land on the ball and was thrown off it, not through it.
    EXPECT_GT(sim.bodies()[1].state.x.y, 0.0);
}

TEST(RigidBody, ABoxLandsFlatOnAStaticBallWithoutSwallowingIt) {
    // The ball meets the middle of the box's bottom face, where no corner is.
    Simulation sim(io::parse_scene(R"({"domain": {"min": [0,0,0], "max": [0.4,0.4,0.4], "resolution": 24},
        "liquids": [{"shape": "box", "min": [0,0,0], "max": [0.4,0.02,0.4]}],
        "obstacles": [{"shape": "sphere", "center": [0.2,0.08,0.2], "radius": 0.04},
                      {"shape": "box", "min": [0.12,0.2,0.12], "max": [0.28,0.23,0.28], "motion": {"type": "rigid", "density": 800}}],
        "output": {"fps": 30, "frames": 12}})", "ledge.json"));
    double lowest = 1;
    for (int f = 0; f < 12; ++f) {
        sim.advance_frame();
        lowest = std::min(lowest, sim.bodies()[0].state.x.y);
    }
    // Its centre stays above the ball's top (0.12 m) by about its half height (0.015 m).
    EXPECT_GT(lowest, 0.12 + 0.015 - sim.grid().dx / 3);
}
