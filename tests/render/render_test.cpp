// The preview renderer on scenes whose picture is known, the figure's layout, and PNG files.
#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>

#include "../test_util.h"
#include <tbb/global_control.h>
#include <tbb/task_arena.h>

#include "flipsim/core/parallel.h"
#include "render/camera.h"
#include "render/figure.h"
#include "render/image.h"
#include "render/preview.h"

using namespace flipsim;
using namespace flipsim::render;

namespace {

constexpr double kPi = 3.14159265358979323846;

/// A UV sphere as the surfacing writes meshes: outward normals, counter-clockwise from outside.
surface::SurfaceMesh sphere(Vec3d c, double r, int rings = 48, int segs = 96) {
    surface::SurfaceMesh m;
    for (int i = 0; i <= rings; ++i)
        for (int k = 0; k <= segs; ++k) {
            const double th = kPi * i / rings, ph = 2 * kPi * k / segs;
            const Vec3d n{std::sin(th) * std::cos(ph), std::cos(th), std::sin(th) * std::sin(ph)};
            const Vec3d p = c + n * r;
            m.positions.push_back({float(p.x), float(p.y), float(p.z)});
            m.normals.push_back({float(n.x), float(n.y), float(n.z)});
        }
    for (int i = 0; i < rings; ++i)
        for (int k = 0; k < segs; ++k) {
            const uint32_t a = uint32_t(i * (segs + 1) + k), b = a + 1, cc = a + uint32_t(segs + 1), d = cc + 1;
            m.triangles.push_back({a, b, d});
            m.triangles.push_back({a, d, cc});
        }
    return m;
}

/// A 1 m tank seen from the front, a little above, with a fixed camera.
Scene tank(int w = 160, int h = 100) {
    Scene s;
    s.domain_min = {0, 0, 0};
    s.domain_max = {1, 1, 1};
    s.resolution = {32, 32, 32};
    s.output.preview.width = w;
    s.output.preview.height = h;
    s.output.preview.samples = 2;
    s.output.preview.camera_position = Vec3d{0.5, 0.7, 3.0};
    s.output.preview.camera_target = Vec3d{0.5, 0.4, 0.5};
    s.output.preview.fov = 30;
    return s;
}

/// The two contents the renderer draws, for tests that run both: a ball of liquid (kind 0)
/// and, without a surface, 400 particles of different speeds (kind 1).
struct BallOrDrops {
    surface::SurfaceMesh ball = sphere({0.4, 0.3, 0.55}, 0.25);
    Particles drops;
    BallOrDrops() {
        for (int k = 0; k < 400; ++k) drops.push_back({0.2 + 0.0015 * k, 0.6 + 0.3 * std::sin(0.1 * k), 0.5}, {0.01 * k, 0, 0});
    }
    PreviewContent content(int kind) const {
        PreviewContent c;
        if (kind == 0) c.liquid = &ball;
        else c.particles = &drops;
        return c;
    }
    static const char* name(int kind) { return kind ? "particles" : "liquid"; }
};

int differing(const Image& a, const Image& b) {
    int n = 0;
    for (int y = 0; y < a.height; ++y)
        for (int x = 0; x < a.width; ++x) n += a.at(x, y) != b.at(x, y);
    return n;
}

}  // namespace

TEST(Render, SphereOfLiquidIsWaterColouredWhereItProjectsAndTheRestIsUnchanged) {
    const Scene s = tank();
    const PreviewRenderer r(s);
    const Vec3d c{0.5, 0.35, 0.5};
    const double radius = 0.2;
    const surface::SurfaceMesh ball = sphere(c, radius);
    PreviewContent with;
    with.liquid = &ball;
    const Image img = r.render(with, 0.0), empty = r.render({}, 0.0);
    double cx = 0, cy = 0, ex = 0, ey = 0;
    ASSERT_TRUE(r.camera().project(c, cx, cy));
    ASSERT_TRUE(r.camera().project(c + r.camera().right * radius, ex, ey));
    const double rpx = std::hypot(ex - cx, ey - cy);
    ASSERT_GT(rpx, 10.0);
    int inside = 0, watery = 0, changed_inside = 0, far = 0, unchanged_far = 0;
    for (int y = 0; y < img.height; ++y)
        for (int x = 0; x < img.width; ++x) {
            const double d = std::hypot(x + 0.5 - cx, y + 0.5 - cy);
            const Rgb8 p = img.at(x, y);
            if (d < 0.7 * rpx) {
                ++inside;
                // Water absorbs red first: what is seen through the sphere turns blue-green.
                const Rgb8 e = empty.at(x, y);
                watery += (int(p.b) - int(p.r)) > (int(e.b) - int(e.r)) + 20 && int(p.g) > int(p.r);
                changed_inside += p != empty.at(x, y);
            } else if (d > 2.2 * rpx) {
                ++far;
                unchanged_far += p == empty.at(x, y);
            }
        }
    EXPECT_GT(watery, 0.9 * inside) << watery << " of " << inside;
    EXPECT_EQ(changed_inside, inside);
    // Away from the sphere and its shadow the picture is the empty tank's, pixel for pixel.
    EXPECT_GT(unchanged_far, 0.97 * far) << unchanged_far << " of " << far;
}

TEST(Render, SameBitsTwiceAndAtOneTwoAndEightThreads) {
    // Water, particles and a mesh obstacle (a cube read from a file), at 4 rays per pixel.
    const std::string d = test::temp_dir("render_threads");
    test::write_text(d + "/cube.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n"
                                      "f 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 4 8 7 3\nf 1 5 8 4\nf 2 3 7 6\n");
    Scene s = tank(120, 80);
    s.output.preview.samples = 4;
    Obstacle o;
    o.shape.kind = ShapeKind::Mesh;
    o.shape.placement.path = d + "/cube.obj";
    o.shape.placement.scale = {0.2, 0.3, 0.2};
    o.shape.placement.translate = {0.65, 0.0, 0.35};
    s.obstacles.push_back(o);
    const BallOrDrops both;
    for (int kind = 0; kind < 2; ++kind) {
        const PreviewContent c = both.content(kind);
        const PreviewRenderer r(s);
        const Image a = r.render(c, 0.0), b = r.render(c, 0.0);
        EXPECT_EQ(a, b);
        for (int threads : {1, 2, 8}) {
            // An arena of its own, and the limit raised: 8 workers even on a machine with fewer cores.
            tbb::global_control allow(tbb::global_control::max_allowed_parallelism, size_t(threads));
            tbb::task_arena arena(threads);
            Image img;
            arena.execute([&] { img = PreviewRenderer(s).render(c, 0.0); });
            EXPECT_EQ(differing(img, a), 0) << threads << " threads, " << BallOrDrops::name(kind);
        }
    }
}

TEST(Render, EveryPacketWidthGivesTheSameImage) {
    // The camera rays go through Embree as packets (16, 8 or 4 rays, whatever it traces
    // natively here) or one by one. 120 pixels a row is no multiple of 16, and the adaptive
    // second pass gathers each row's refined pixels: packets with idle lanes in both passes.
    // Packets of any width find the same hits; single rays differ only at ties between
    // triangles, a pixel or two.
    Scene s = tank(120, 80);
    s.output.preview.samples = 3;
    const BallOrDrops both;
    for (int kind = 0; kind < 2; ++kind) {
        const PreviewContent c = both.content(kind);
        PreviewRenderer r(s);
        EXPECT_TRUE(r.packet_width() == 16 || r.packet_width() == 8 || r.packet_width() == 4 || r.packet_width() == 1);
        r.set_packet_width(1);
        const Image one = r.render(c, 0.0);
        int widths = 0;
        Image widest;
        for (int w : {16, 8, 4}) {
            try {
                r.set_packet_width(w);
            } catch (const std::invalid_argument&) {
                continue;  // not native on this processor
            }
            ++widths;
            const Image img = r.render(c, 0.0);
            EXPECT_LE(differing(img, one), 3) << w << " wide, " << BallOrDrops::name(kind);
            if (widest.width == 0) widest = img;
            else EXPECT_EQ(differing(img, widest), 0) << w << " wide against the widest, " << BallOrDrops::name(kind);
        }
        EXPECT_GE(widths, 1);  // every x86-64 processor has SSE, so Embree traces 4 wide at least
        EXPECT_THROW(r.set_packet_width(5), std::invalid_argument);
    }
}

TEST(Render, EveryKindOfObstacleIsDrawn) {
    const std::string d = test::temp_dir("render_obstacles");
    test::write_text(d + "/tetra.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n");
    Obstacle mesh;
    mesh.shape.kind = ShapeKind::Mesh;
    mesh.shape.placement.path = d + "/tetra.obj";
    mesh.shape.placement.scale = {0.25, 0.25, 0.25};
    mesh.shape.placement.translate = {0.1, 0.5, 0.5};
    Obstacle box, ball, cyl, slope, missing;
    box.shape = Shape::box({0.1, 0.05, 0.5}, {0.3, 0.25, 0.7});
    ball.shape = Shape::sphere({0.5, 0.55, 0.5}, 0.1);
    cyl.shape = Shape::cylinder({0.8, 0.2, 0.5}, 0.08, 0.3, 1);
    slope.shape = Shape::plane({0.5, 0.02, 0.5}, {0, 1, 0.4});  // a ramp just above the floor
    missing.shape = Shape::plane({0, 5, 0}, {0, 1, 0});        // misses the domain: nothing to draw
    // Where to look for each: a point on its surface that faces the camera.
    const std::vector<std::pair<Obstacle, Vec3d>> cases = {
        {box, {0.2, 0.15, 0.7}}, {ball, {0.5, 0.55, 0.6}}, {cyl, {0.8, 0.2, 0.58}},
        {slope, {0.5, 0.01, 0.55}}, {mesh, {0.15, 0.55, 0.55}}};
    auto obstacle_coloured = [](Rgb8 p) { return int(p.r) > int(p.b) + 40; };
    for (const auto& [o, at] : cases) {
        Scene s = tank();
        s.obstacles = {o, missing};
        const PreviewRenderer r(s);
        const Image img = r.render({}, 0.0), empty = PreviewRenderer(tank()).render({}, 0.0);
        double x = 0, y = 0;
        ASSERT_TRUE(r.camera().project(at, x, y));
        EXPECT_TRUE(obstacle_coloured(img.at(int(x), int(y)))) << int(o.shape.kind);
        EXPECT_FALSE(obstacle_coloured(empty.at(int(x), int(y)))) << int(o.shape.kind);
    }
}

// The ground shadows' penumbrae at the default 2 samples a pixel are smooth: the grain (mean
// |discrete Laplacian| of the grey level) on the ground right of the tank, where the walls'
// shadow and its wide penumbra fall in the automatic view, is 6.0 grey levels (the lit ground
// alone has about 4); one sun ray a sample left it at 10.2.
TEST(Render, PenumbraeAreCleanAtTheDefaultSamples) {
    Scene s;  // the default 640 x 360, 2 samples
    const surface::SurfaceMesh ball = sphere({0.3, 0.25, 0.3}, 0.25);
    PreviewContent c;
    c.liquid = &ball;
    const Image img = PreviewRenderer(s).render(c, 0.0);
    auto grey = [&](int x, int y) { const Rgb8 p = img.at(x, y); return (int(p.r) + int(p.g) + int(p.b)) / 3.0; };
    double sum = 0, lo = 255, hi = 0;
    int n = 0;
    for (int y = img.height / 2; y < img.height * 9 / 10; ++y)
        for (int x = img.width * 72 / 100; x < img.width * 97 / 100; ++x) {
            const double g = grey(x, y);
            lo = std::min(lo, g), hi = std::max(hi, g);
            sum += std::abs(4 * g - grey(x - 1, y) - grey(x + 1, y) - grey(x, y - 1) - grey(x, y + 1));
            ++n;
        }
    std::printf("ground right of the tank: grey %.0f to %.0f, grain %.2f\n", lo, hi, sum / n);
    EXPECT_GT(hi - lo, 60) << "the shadow falls there";
    EXPECT_LT(sum / n, 8.0);
}

TEST(Render, AutomaticCameraFramesTheWholeDomainFromAThreeQuarterView) {
    for (const Vec3d& hi : {Vec3d{1, 1, 1}, Vec3d{3, 1, 1}, Vec3d{1, 2, 0.5}}) {
        Scene s;
        s.domain_max = hi;
        const Camera cam = Camera::for_scene(s);
        for (int n = 0; n < 8; ++n) {
            const Vec3d p{(n & 1) ? hi.x : 0, (n & 2) ? hi.y : 0, (n & 4) ? hi.z : 0};
            double px = 0, py = 0;
            ASSERT_TRUE(cam.project(p, px, py));
            EXPECT_GE(px, 0.04 * cam.width);
            EXPECT_LE(px, 0.96 * cam.width);
            EXPECT_GE(py, 0.04 * cam.height);
            EXPECT_LE(py, 0.96 * cam.height);
        }
        // From above, in front and to the side: not along an axis.
        const Vec3d d = cam.position - hi * 0.5;
        EXPECT_GT(d.y, 0);
        EXPECT_GT(std::abs(d.x), 0.2 * length(d));
        EXPECT_GT(std::abs(d.z), 0.2 * length(d));
        double px = 0, py = 0;
        ASSERT_TRUE(cam.project(cam.target, px, py));
        EXPECT_NEAR(px, 0.5 * cam.width, 1e-6);
        EXPECT_NEAR(py, 0.5 * cam.height, 1e-6);
        // The ray through a point's image goes through the point.
        const Vec3d p{0.3 * hi.x, 0.8 * hi.y, 0.1 * hi.z};
        ASSERT_TRUE(cam.project(p, px, py));
        const Vec3d dir = cam.ray_direction(px, py), to = (p - cam.position) / length(p - cam.position);
        EXPECT_NEAR(dot(dir, to), 1.0, 1e-12);
    }
}

TEST(Render, ParticlesWithoutASurfaceAreSpheresColouredBySpeed) {
    Scene s = tank();
    const PreviewRenderer r(s);
    Particles slow, fast;
    for (int k = 0; k < 12; ++k)
        for (int j = 0; j < 12; ++j)
            for (int i = 0; i < 12; ++i) {
                const Vec3d p{0.4 + 0.018 * i, 0.3 + 0.018 * j, 0.5 + 0.018 * k};
                slow.push_back(p, {0, 0, 0});
                fast.push_back(p, {0, -4.5, 0});  // the free-fall speed from 1 m
            }
    PreviewContent a, b;
    a.particles = &slow;
    b.particles = &fast;
    const Image ia = r.render(a, 0), ib = r.render(b, 0);
    double cx = 0, cy = 0;
    ASSERT_TRUE(r.camera().project({0.5, 0.4, 0.6}, cx, cy));
    const Rgb8 pa = ia.at(int(cx), int(cy)), pb = ib.at(int(cx), int(cy));
    EXPECT_GT(int(pa.b), int(pa.r) + 40) << "at rest: blue";
    EXPECT_GT(int(pb.r), int(pb.b) + 40) << "fast: red";
}

TEST(Render, ObstaclesAreDrawnWhereTheirMotionPutsThem) {
    Scene s = tank();
    Obstacle o;
    o.shape = Shape::box({0.1, 0.2, 0.4}, {0.3, 0.4, 0.6});
    o.pivot = o.shape.center;
    o.motion.kind = MotionKind::Constant;
    o.motion.velocity = {0.5, 0, 0};  // 0.5 m to the right after 1 s
    s.obstacles.push_back(o);
    const PreviewRenderer r(s);
    const Image t0 = r.render({}, 0.0), t1 = r.render({}, 1.0);
    double x0 = 0, y0 = 0, x1 = 0, y1 = 0;
    ASSERT_TRUE(r.camera().project({0.2, 0.3, 0.6}, x0, y0));
    ASSERT_TRUE(r.camera().project({0.7, 0.3, 0.6}, x1, y1));
    auto obstacle_coloured = [](Rgb8 p) { return int(p.r) > int(p.b) + 40; };  // terracotta
    EXPECT_TRUE(obstacle_coloured(t0.at(int(x0), int(y0))));
    EXPECT_FALSE(obstacle_coloured(t0.at(int(x1), int(y1))));
    EXPECT_FALSE(obstacle_coloured(t1.at(int(x0), int(y0))));
    EXPECT_TRUE(obstacle_coloured(t1.at(int(x1), int(y1))));
}

TEST(Figure, FourImagesAreLaidOutWithTheirLabels) {
    const std::vector<std::string> cols = {"flip_ratio 0.0", "flip_ratio 0.3", "flip_ratio 0.6", "flip_ratio 1.0"};
    const std::vector<std::string> rows = {"t = 0.40 s", "t = 1.20 s"};
    std::vector<std::vector<Image>> panels(2);
    for (int r = 0; r < 2; ++r)
        for (int c = 0; c < 4; ++c) {
            Image p(24, 14, {uint8_t(40 * c + 10), uint8_t(100 + 50 * r), 200});
            p.set(c, r, {1, 2, 3});  // a marker that tells the panels apart
            panels[size_t(r)].push_back(p);
        }
    const Image fig = compose_figure(panels, cols, rows, "Figure 1");
    const FigureLayout L = figure_layout(24, 14, cols, rows, "Figure 1");
    ASSERT_EQ(fig.width, L.width);
    ASSERT_EQ(fig.height, L.height);
    std::vector<uint8_t> covered(size_t(fig.width) * size_t(fig.height), 0);
    auto cover = [&](const Rect& b) {
        for (int y = b.y; y < b.y + b.h; ++y)
            for (int x = b.x; x < b.x + b.w; ++x) covered[size_t(y) * size_t(fig.width) + size_t(x)] = 1;
    };
    // Each panel is copied exactly into its place, left to right and top to bottom.
    for (int r = 0; r < 2; ++r)
        for (int c = 0; c < 4; ++c) {
            const Rect& b = L.panels[size_t(r)][size_t(c)];
            ASSERT_EQ(b.w, 24);
            if (c > 0) {
                EXPECT_GT(b.x, L.panels[size_t(r)][size_t(c - 1)].x + 24);
            }
            if (r > 0) {
                EXPECT_GT(b.y, L.panels[0][size_t(c)].y + 14);
            }
            for (int y = 0; y < 14; ++y)
                for (int x = 0; x < 24; ++x) ASSERT_EQ(fig.at(b.x + x, b.y + y), panels[size_t(r)][size_t(c)].at(x, y));
            cover(b);
        }
    // Every label has text in its box: above its column, left of its row; nothing else is drawn.
    auto has_text = [&](const Rect& b) {
        int n = 0;
        for (int y = b.y; y < b.y + b.h; ++y)
            for (int x = b.x; x < b.x + b.w; ++x) n += fig.at(x, y) == kFigureText;
        return n;
    };
    for (int c = 0; c < 4; ++c) {
        const Rect& b = L.column_labels[size_t(c)];
        EXPECT_GT(has_text(b), 10) << cols[size_t(c)];
        EXPECT_LE(b.y + b.h, L.panels[0][size_t(c)].y);
        EXPECT_LT(std::abs((b.x + b.w / 2) - (L.panels[0][size_t(c)].x + 12)), 2);
        cover(b);
    }
    for (int r = 0; r < 2; ++r) {
        const Rect& b = L.row_labels[size_t(r)];
        EXPECT_GT(has_text(b), 10) << rows[size_t(r)];
        EXPECT_LE(b.x + b.w, L.panels[size_t(r)][0].x);
        cover(b);
    }
    EXPECT_GT(has_text(L.title), 10);
    cover(L.title);
    for (int y = 0; y < fig.height; ++y)
        for (int x = 0; x < fig.width; ++x)
            if (!covered[size_t(y) * size_t(fig.width) + size_t(x)]) {
                ASSERT_EQ(fig.at(x, y), kFigureBackground) << x << "," << y;
            }
    // Panels of different sizes are refused.
    panels[1][2] = Image(23, 14);
    EXPECT_THROW(compose_figure(panels, cols, rows, ""), std::invalid_argument);
}

TEST(Image, PngRoundTripsExactly) {
    Image img(37, 21);
    for (int y = 0; y < img.height; ++y)
        for (int x = 0; x < img.width; ++x) img.set(x, y, {uint8_t(x * 7), uint8_t(y * 11), uint8_t((x * y) & 255)});
    const std::string d = test::temp_dir("png");
    test::write_text(d + "/a.png", encode_png(img));
    int w = 0, h = 0;
    ASSERT_TRUE(png_size(d + "/a.png", w, h));
    EXPECT_EQ(w, 37);
    EXPECT_EQ(h, 21);
    EXPECT_EQ(read_png(d + "/a.png"), img);
    test::write_text(d + "/b.png", "not a png");
    EXPECT_FALSE(png_size(d + "/b.png", w, h));
    EXPECT_THROW(read_png(d + "/b.png"), InputError);
}
