// Geometry against cases solvable by hand: distances to triangles, winding numbers, the SDF of a
// meshed sphere (also with a hole), primitive SDFs, face fractions, rigid motions.
#include <gtest/gtest.h>

#include <cmath>

#include "flipsim/geometry/mesh_sdf.h"
#include "flipsim/geometry/obstacle.h"
#include "flipsim/geometry/winding.h"
#include "flipsim/stages/solids.h"
#include "../test_util.h"

using namespace flipsim;

TEST(Geometry, PointTriangleDistanceInEveryRegion) {
    const Vec3d a(0, 0, 0), b(1, 0, 0), c(0, 1, 0);
    EXPECT_NEAR(point_triangle_distance({0.2, 0.2, 0.5}, a, b, c), 0.5, 1e-12);   // face
    EXPECT_NEAR(point_triangle_distance({-1, -1, 0}, a, b, c), std::sqrt(2.0), 1e-12);  // vertex a
    EXPECT_NEAR(point_triangle_distance({0.5, -2, 0}, a, b, c), 2.0, 1e-12);     // edge ab
    EXPECT_NEAR(point_triangle_distance({1, 1, 0}, a, b, c), std::sqrt(0.5), 1e-12);  // edge bc
    EXPECT_NEAR(point_triangle_distance({3, 0, 4}, a, b, c), std::sqrt(4.0 + 16.0), 1e-12);  // vertex b
}

TEST(Geometry, WindingNumberIsOneInsideAClosedMeshAndZeroOutside) {
    const TriangleMesh m = test::icosphere({0, 0, 0}, 1.0, 2);
    EXPECT_NEAR(winding_number(m, {0.1, -0.2, 0.3}), 1.0, 1e-9);
    EXPECT_NEAR(winding_number(m, {0.9, 0, 0}), 1.0, 1e-9);
    EXPECT_NEAR(winding_number(m, {2, 1, 0}), 0.0, 1e-9);
    const MeshReport r = inspect_mesh(m);
    EXPECT_EQ(r.boundary_edges, 0u);
    EXPECT_EQ(r.nonmanifold_edges, 0u);
    EXPECT_EQ(r.degenerate_triangles, 0u);
}

TEST(Geometry, FastWindingNumberAgreesWithTheExactSumOnClosedOpenAndSoupMeshes) {
    // A closed sphere, the same with its top cap cut away (open: the winding number takes every
    // value between 0 and 1 near the hole), and two spheres overlapping as one soup (2 inside
    // both). Points from far away to a hair off the surface, in the hole too.
    const Vec3d c(0.5, 0.5, 0.5);
    TriangleMesh closed = test::icosphere(c, 0.3, 5);  // 20,480 triangles
    TriangleMesh open = closed;
    std::erase_if(open.triangles, [&](const auto& t) { return open.vertices[t[0]].y > 0.72; });
    TriangleMesh soup = test::icosphere(c, 0.3, 4);
    const TriangleMesh other = test::icosphere(c + Vec3d(0.2, 0.05, 0), 0.25, 4);
    const uint32_t base = uint32_t(soup.vertices.size());
    soup.vertices.insert(soup.vertices.end(), other.vertices.begin(), other.vertices.end());
    for (auto t : other.triangles) soup.triangles.push_back({t[0] + base, t[1] + base, t[2] + base});
    uint64_t state = 12345;
    auto uniform = [&] { state = state * 6364136223846793005ull + 1442695040888963407ull; return double(state >> 11) * 0x1.0p-53; };
    for (const TriangleMesh* m : {&closed, &open, &soup}) {
        const FastWindingNumber fast(*m);
        double worst = 0;
        int wrong_side = 0;
        for (int s = 0; s < 1200; ++s) {
            // Radii spread so that a third lie within 1 % of the sphere's radius.
            Vec3d dir(uniform() - 0.5, uniform() - 0.5, uniform() - 0.5);
            dir = dir * (1.0 / length(dir));
            const double r = s % 3 == 0 ? 0.3 * (1 + 0.02 * (uniform() - 0.5)) : 1.2 * uniform();
            const Vec3d p = c + dir * r;
            const double exact = winding_number(*m, p), got = fast(p);
            worst = std::max(worst, std::abs(got - exact));
            if ((std::abs(got) > 0.5) != (std::abs(exact) > 0.5) && std::abs(std::abs(exact) - 0.5) > 0.01) ++wrong_side;
        }
        std::printf("fast winding number (%zu triangles): max |fast - exact| %.2e over 1200 points\n", m->triangles.size(), worst);
        EXPECT_LT(worst, 5e-3);
        EXPECT_EQ(wrong_side, 0);
    }
}

namespace {
/// Largest |mesh SDF - analytic| over nodes within `band` of the sphere, and count of nodes
/// farther than `sign_margin` from it whose sign is wrong.
void compare_sphere(const SdfGrid& g, Vec3d c, double r, double band, double sign_margin, double& err,
                    int& wrong_sign, const Vec3d* skip_near = nullptr, double skip_radius = 0) {
    err = 0;
    wrong_sign = 0;
    for (int k = 0; k < g.n.z; ++k)
        for (int j = 0; j < g.n.y; ++j)
            for (int i = 0; i < g.n.x; ++i) {
                const Vec3d p = g.origin + Vec3d(i, j, k) * g.dx;
                if (skip_near && length(p - *skip_near) < skip_radius) continue;
                const double exact = length(p - c) - r, got = g.at(i, j, k);
                if (std::abs(exact) < band) err = std::max(err, std::abs(got - exact));
                if (std::abs(exact) > sign_margin && (got < 0) != (exact < 0)) ++wrong_sign;
            }
}
}  // namespace

TEST(Geometry, MeshSdfOfASphereMatchesTheAnalyticDistance) {
    const Vec3d c(0.5, 0.5, 0.5);
    const double r = 0.3, dx = 1.0 / 32;
    const TriangleMesh m = test::icosphere(c, r, 4);  // 5120 triangles, chord error ~6e-4
    const SdfGrid g = mesh_sdf(m, dx);
    double err;
    int wrong;
    compare_sphere(g, c, r, 2 * dx, 1e-3, err, wrong);
    std::printf("sphere mesh SDF: max error %.2e (%.3f dx) within 2 dx of the surface\n", err, err / dx);
    EXPECT_LT(err, 0.05 * dx);
    EXPECT_EQ(wrong, 0);
    // Far from the surface the propagated distance is still a distance to the sphere's facets.
    compare_sphere(g, c, r, 1e9, 1e-3, err, wrong);
    EXPECT_LT(err, 0.25 * dx);  // sweeping propagates the nearest facet of a neighbour: close, not exact
    // Outside the grid the sample is an upper bound with the right sign.
    EXPECT_GT(g.sample({3, 0.5, 0.5}), 2.5 - r - 1e-3);
}

TEST(Geometry, MeshSdfSignSurvivesASmallHole) {
    const Vec3d c(0.5, 0.5, 0.5);
    const double r = 0.3, dx = 1.0 / 32;
    TriangleMesh m = test::icosphere(c, r, 3);
    // Remove the triangles within 0.05 of the top pole: a hole about 3 cells across.
    const Vec3d pole = c + Vec3d(0, r, 0);
    std::vector<std::array<uint32_t, 3>> kept;
    for (const auto& t : m.triangles) {
        const Vec3d ctr = (m.vertices[t[0]] + m.vertices[t[1]] + m.vertices[t[2]]) / 3.0;
        if (length(ctr - pole) > 0.05) kept.push_back(t);
    }
    ASSERT_LT(kept.size(), m.triangles.size());
    m.triangles = kept;
    EXPECT_GT(inspect_mesh(m).boundary_edges, 0u);
    const SdfGrid g = mesh_sdf(m, dx);
    double err;
    int wrong;
    compare_sphere(g, c, r, 0, dx, err, wrong, &pole, 0.1);
    EXPECT_EQ(wrong, 0) << "nodes with the wrong sign away from the hole";
    EXPECT_LT(g.sample(c), -0.25);  // the centre is still deep inside
}

TEST(Geometry, PrimitiveSdfs) {
    Shape cyl = Shape::cylinder({0, 0, 0}, 1.0, 2.0, 1);
    EXPECT_NEAR(cyl.sdf({0, 0, 0}), -1.0, 1e-12);
    EXPECT_NEAR(cyl.sdf({2, 0, 0}), 1.0, 1e-12);
    EXPECT_NEAR(cyl.sdf({0, 3, 0}), 2.0, 1e-12);
    EXPECT_NEAR(cyl.sdf({4, 5, 0}), 5.0, 1e-12);  // corner: (3, 4) away from the rim
    Shape plane = Shape::plane({0, 1, 0}, {0, 2, 0});
    EXPECT_NEAR(plane.sdf({5, 0.25, 3}), -0.75, 1e-12);
    Shape box = Shape::box({-1, -1, -1}, {1, 1, 1});
    box.set_rotation({0, 0, 45});
    EXPECT_NEAR(box.sdf({std::sqrt(2.0), 0, 0}), 0.0, 1e-12);  // the rotated corner
    EXPECT_NEAR(box.sdf({0, 0, 0}), -1.0, 1e-12);
    Vec3d lo, hi;
    box.bounds(lo, hi);
    EXPECT_NEAR(hi.x, std::sqrt(2.0), 1e-12);
}

TEST(Geometry, OpenAreaFractionOfACutSquare) {
    EXPECT_DOUBLE_EQ(open_area_fraction(1, 1, 1, 1), 1.0);
    EXPECT_DOUBLE_EQ(open_area_fraction(-1, -1, -1, -1), 0.0);
    EXPECT_NEAR(open_area_fraction(-1, -1, 1, 1), 0.5, 1e-12);     // bottom half solid
    EXPECT_NEAR(open_area_fraction(-1, 1, -1, 1), 0.5, 1e-12);     // left half solid
    EXPECT_NEAR(open_area_fraction(-1, 1, 1, 3), 1 - 0.125, 1e-12);  // corner triangle, legs ½
    EXPECT_NEAR(open_area_fraction(1, -1, -1, -3), 0.125, 1e-12);    // the complement
}

TEST(Geometry, ConstantAndKeyframedMotion) {
    Motion spin;
    spin.kind = MotionKind::Constant;
    spin.angular_velocity_degrees = {0, 0, 90};
    spin.velocity = {1, 0, 0};
    const Vec3d pivot(1, 0, 0);
    const RigidTransform T = spin.at(1.0, pivot);
    const Vec3d p = T.apply({2, 0, 0});  // a quarter turn about the pivot, then 1 m along x
    EXPECT_NEAR(p.x, 2, 1e-12);
    EXPECT_NEAR(p.y, 1, 1e-12);
    EXPECT_NEAR(length(T.inverse_apply(p) - Vec3d(2, 0, 0)), 0, 1e-12);
    Motion keys;
    keys.kind = MotionKind::Keyframes;
    keys.keys = {{0.0, {0, 0, 0}, {0, 0, 0}}, {2.0, {2, 0, 0}, {0, 0, 0}}};
    EXPECT_NEAR(keys.at(0.5, {}).apply({0, 0, 0}).x, 0.5, 1e-12);
    EXPECT_NEAR(keys.at(5.0, {}).apply({0, 0, 0}).x, 2.0, 1e-12);  // held after the last key
    // The substep's velocity of a point on a constant mover is its velocity.
    Obstacle o{Shape::sphere({0, 0, 0}, 0.5), spin, {0, 0, 0}};
    o.motion.angular_velocity_degrees = {0, 0, 0};
    const std::vector<Obstacle> list{o};
    const SolidStep step(list, 0.0, 0.01);
    EXPECT_NEAR(step.velocity({0.4, 0, 0}).x, 1.0, 1e-9);
    EXPECT_NEAR(step.phi({1.0, 0, 0}), 0.5 - 0.01, 1e-9);  // at the end of the step
    EXPECT_NEAR(step.max_speed(), 1.0, 1e-9);
}
