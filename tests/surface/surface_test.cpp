// The output surface (src/surface): a closed mesh with outward normals that keeps a sphere's
// volume, a flat top on a resting pool at any fill height, no liquid inside obstacles, and
// .vdb files that read back with the expected grids.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <set>
#include <algorithm>

#include "flipsim/particles/binning.h"
#include "flipsim/sim/simulation.h"
#include "flipsim/simd/simd.h"
#include "flipsim/stages/level_set.h"
#include "io/scene_json.h"
#include "surface/frame_outputs.h"
#include "surface/mesh_file.h"
#include "surface/mesh_normals.h"
#include "surface/sheets.h"
#include "surface/surface.h"

using namespace flipsim;
using surface::SurfaceMesh;

namespace {

constexpr double kPi = 3.14159265358979323846;

std::string test_read(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), {});
}

Scene scene_with(const std::string& liquids, const std::string& extra = "") {
    return io::parse_scene(R"({"domain": {"resolution": 32}, "liquids": [)" + liquids + "]" + extra + "}", "surface.json");
}

/// Every edge shared by exactly two triangles, used once in each direction (consistent winding).
bool closed_and_consistent(const SurfaceMesh& m) {
    std::map<std::pair<uint32_t, uint32_t>, int> directed;
    for (const auto& t : m.triangles)
        for (int e = 0; e < 3; ++e) ++directed[{t[size_t(e)], t[size_t((e + 1) % 3)]}];
    for (const auto& [edge, count] : directed) {
        if (count != 1) return false;
        auto back = directed.find({edge.second, edge.first});
        if (back == directed.end() || back->second != 1) return false;
    }
    return true;
}

}  // namespace

TEST(Surface, SphereOfRestingParticlesGivesAClosedMeshWithItsVolume) {
    // Radius 8 cells at 32³, off the grid's symmetry, several seeds.
    const double r = 8.0 / 32.0;
    const std::array<double, 3> c{0.503, 0.49, 0.517};
    for (uint64_t seed : {1u, 2u, 3u}) {
        Scene s = scene_with(R"({"shape": "sphere", "center": [0.503, 0.49, 0.517], "radius": 0.25})",
                             R"(, "gravity": [0, 0, 0], "solver": {"seed": )" + std::to_string(seed) + "}");
        Simulation sim(s);
        const surface::LiquidSurface ls(sim.particles(), s, 0);
        const SurfaceMesh m = ls.mesh();
        ASSERT_GT(m.triangles.size(), 1000u);
        EXPECT_TRUE(closed_and_consistent(m));
        const double exact = 4.0 / 3.0 * kPi * r * r * r;
        const double v = surface::mesh_volume(m);
        std::printf("seed %llu: %zu vertices, %zu triangles, volume %.5f (sphere %.5f, error %+.2f %%)\n",
                    (unsigned long long)seed, m.positions.size(), m.triangles.size(), v, exact, 100 * (v / exact - 1));
        EXPECT_NEAR(v / exact, 1.0, 0.03);
        // Normals point out of the liquid: away from the centre, and agree with the faces.
        size_t inward = 0;
        double worst_radius = 0;
        for (size_t i = 0; i < m.positions.size(); ++i) {
            double d[3], dot = 0, len = 0;
            for (int a = 0; a < 3; ++a) d[a] = m.positions[i][size_t(a)] - c[size_t(a)];
            for (int a = 0; a < 3; ++a) { dot += d[a] * m.normals[i][size_t(a)]; len += d[a] * d[a]; }
            if (dot <= 0.9 * std::sqrt(len)) ++inward;
            worst_radius = std::max(worst_radius, std::abs(std::sqrt(len) - r));
        }
        EXPECT_EQ(inward, 0u) << "vertex normals more than 25 degrees off the outward radial";
        EXPECT_LT(worst_radius, 0.5 / 32.0) << "a vertex half a cell off the sphere";
    }
}

TEST(Surface, RestingPoolHasAFlatTopAtAnyFillHeight) {
    const double dx = 1.0 / 32.0;
    for (double h_cells : {11.0, 13.3, 17.77, 20.5}) {
        for (uint64_t seed : {1u, 7u}) {
            Scene s = scene_with(R"({"shape": "box", "min": [0, 0, 0], "max": [1, 0.5, 1]})",
                                 R"(, "solver": {"seed": )" + std::to_string(seed) + "}");
            s.liquids[0].shape = Shape::box({0, 0, 0}, {1, h_cells * dx, 1});
            Simulation sim(s);
            const surface::LiquidSurface ls(sim.particles(), s, 0);
            const SurfaceMesh m = ls.mesh();
            std::vector<double> y;
            for (size_t i = 0; i < m.positions.size(); ++i) {
                const auto& p = m.positions[i];
                // The top, away from the walls (where the mesh turns down the wall).
                if (p[1] < 0.5 * h_cells * dx || p[0] < 2 * dx || p[0] > 1 - 2 * dx || p[2] < 2 * dx || p[2] > 1 - 2 * dx) continue;
                y.push_back(p[1] / dx);
            }
            ASSERT_GT(y.size(), 1000u);
            double mean = 0, var = 0;
            for (double v : y) mean += v / double(y.size());
            for (double v : y) var += (v - mean) * (v - mean) / double(y.size());
            const auto [lo, hi] = std::minmax_element(y.begin(), y.end());
            std::printf("h = %.2f cells, seed %llu: top at %.4f cells, rms %.4f dx, range %.4f dx (%zu vertices)\n", h_cells,
                        (unsigned long long)seed, mean, std::sqrt(var), *hi - *lo, y.size());
            // Jittered particles leave waves of the kernel's size (4 dx) on the averaged surface:
            // their rms stays below 0.05 dx; the range over thousands of vertices is 5-8 rms.
            EXPECT_LT(std::sqrt(var), 0.05);
            EXPECT_LT(*hi - *lo, 0.35);
            EXPECT_NEAR(mean, h_cells, 0.15) << "the top sits at the fill height";
            EXPECT_TRUE(closed_and_consistent(m));
        }
    }
}

namespace {
/// The top of a surface mesh away from the walls (where it turns down them), in cells.
std::vector<double> top_heights(const SurfaceMesh& m, double dx, double below) {
    std::vector<double> y;
    for (const auto& p : m.positions) {
        if (p[1] < below || p[0] < 2 * dx || p[0] > 1 - 2 * dx || p[2] < 2 * dx || p[2] > 1 - 2 * dx) continue;
        y.push_back(p[1] / dx);
    }
    return y;
}
}  // namespace

// The calm pool of the flatness requirement: after a few frames of a run, at fill heights on no
// cell face, a hair above one (13.02), mid-cell (17.5) and elsewhere, two seeds, two
// resolutions, the mesh blended with the tracked surface has a top flat to 0.05 dx (max − min);
// the particles alone leave 0.2-0.3 dx (printed: the before).
TEST(Surface, CalmPoolIsFlatWithTheTrackedSurface) {
    for (const int res : {32, 48}) {
        const double dx = 1.0 / res;
        for (const double h_cells : {11.3, 13.02, 17.5, 20.71}) {
            for (const uint64_t seed : {1u, 7u}) {
                Scene s = scene_with(R"({"shape": "box", "min": [0, 0, 0], "max": [1, 0.5, 1]})",
                                     R"(, "solver": {"seed": )" + std::to_string(seed) + R"(}, "output": {"fps": 30})");
                s.resolution = Index3{res, res, res};
                s.liquids[0].shape = Shape::box({0, 0, 0}, {1, h_cells * dx, 1});
                Simulation sim(s);
                for (int f = 0; f < 3; ++f) sim.advance_frame();
                const auto tracked = surface::tracked_surface(sim.surface_phi(), s);
                ASSERT_TRUE(tracked);
                const SurfaceMesh m = surface::LiquidSurface(sim.particles(), s, 3, tracked.get()).mesh();
                const std::vector<double> y = top_heights(m, dx, 0.5 * h_cells * dx);
                ASSERT_GT(y.size(), 1000u);
                const auto [lo, hi] = std::minmax_element(y.begin(), y.end());
                const std::vector<double> before = top_heights(surface::LiquidSurface(sim.particles(), s, 3).mesh(), dx, 0.5 * h_cells * dx);
                const auto [blo, bhi] = std::minmax_element(before.begin(), before.end());
                std::printf("%d³, h = %.2f cells, seed %llu: top %.4f–%.4f cells, range %.4f dx (particles alone %.4f dx)\n", res,
                            h_cells, (unsigned long long)seed, *lo, *hi, *hi - *lo, *bhi - *blo);
                EXPECT_LE(*hi - *lo, 0.05);
                EXPECT_NEAR(0.5 * (*lo + *hi), h_cells, 0.05) << "the top sits at the fill height";
                EXPECT_TRUE(closed_and_consistent(m));
            }
        }
    }
}

// Where the liquid is not resolved on the simulation's cells (a drop of 1.5 cells, a sheet one
// cell thick) the surface is the particles' alone: the same mesh with or without the tracked
// surface. A ball of 8 cells takes both, and keeps its volume.
TEST(Surface, DropsAndSheetsKeepTheParticlesSurface) {
    for (const char* liquid : {R"({"shape": "sphere", "center": [0.503, 0.49, 0.517], "radius": 0.047})",
                               R"({"shape": "box", "min": [0.2, 0.5, 0.2], "max": [0.8, 0.53125, 0.8]})"}) {
        Scene s = scene_with(liquid, R"(, "gravity": [0, 0, 0])");
        Simulation sim(s);
        const auto tracked = surface::tracked_surface(sim.surface_phi(), s);
        ASSERT_TRUE(tracked);
        const SurfaceMesh a = surface::LiquidSurface(sim.particles(), s, 0).mesh();
        const SurfaceMesh b = surface::LiquidSurface(sim.particles(), s, 0, tracked.get()).mesh();
        ASSERT_GT(a.triangles.size(), 50u) << liquid;
        EXPECT_EQ(a.positions, b.positions) << liquid;
        EXPECT_EQ(a.triangles, b.triangles) << liquid;
    }
    const double r = 0.25;
    for (uint64_t seed : {1u, 2u, 3u}) {
        Scene s = scene_with(R"({"shape": "sphere", "center": [0.503, 0.49, 0.517], "radius": 0.25})",
                             R"(, "gravity": [0, 0, 0], "solver": {"seed": )" + std::to_string(seed) + "}");
        Simulation sim(s);
        const auto tracked = surface::tracked_surface(sim.surface_phi(), s);
        const SurfaceMesh m = surface::LiquidSurface(sim.particles(), s, 0, tracked.get()).mesh();
        const double v = surface::mesh_volume(m), exact = 4.0 / 3.0 * kPi * r * r * r;
        std::printf("ball of 8 cells, seed %llu: volume error %+.3f %%\n", (unsigned long long)seed, 100 * (v / exact - 1));
        EXPECT_NEAR(v / exact, 1.0, 0.003);
        EXPECT_TRUE(closed_and_consistent(m));
    }
}

namespace {
/// Connected components of a mesh, and its genus summed over them (2C − χ)/2: the holes.
std::pair<int, long> components_and_holes(const SurfaceMesh& m) {
    std::vector<uint32_t> parent(m.positions.size());
    for (uint32_t i = 0; i < parent.size(); ++i) parent[i] = i;
    auto root = [&](uint32_t x) { while (parent[x] != x) x = parent[x] = parent[parent[x]]; return x; };
    std::set<std::pair<uint32_t, uint32_t>> edges;
    std::set<uint32_t> used;
    for (const auto& t : m.triangles)
        for (int k = 0; k < 3; ++k) {
            const uint32_t a = t[size_t(k)], b = t[size_t((k + 1) % 3)];
            edges.insert({std::min(a, b), std::max(a, b)});
            used.insert(a);
            parent[root(b)] = root(a);
        }
    int c = 0;
    for (uint32_t v : used) c += root(v) == v;
    const long chi = long(used.size()) - long(edges.size()) + long(m.triangles.size());
    return {c, (2L * c - chi) / 2};
}
}  // namespace

namespace {
/// A 0.4 m square sheet `thick` cells thick (one particle layer at 0.5, two at 1), its particles
/// spread sideways to `stretch` times the seeding's spacing, as a splash stretches it: its mesh's
/// pieces and holes, and its volume over the particles' own.
struct SheetMeasure {
    int pieces;
    long holes;
    double volume_ratio;
    bool closed;
};
SheetMeasure measure_sheet(double thick, double stretch, int seed, bool thin_sheets) {
    Scene s = scene_with(R"({"shape": "box", "min": [0.3, 0.5, 0.3], "max": [0.7, )" + std::to_string(0.5 + thick / 32) + R"(, 0.7]})",
                         R"(, "gravity": [0, 0, 0], "solver": {"seed": )" + std::to_string(seed) + "}");
    s.output.surface.thin_sheets = thin_sheets;
    Simulation sim(s);
    Particles& q = sim.particles();
    for (size_t i = 0; i < q.size(); ++i) {
        q.x[i] = float(0.5 + (q.x[i] - 0.5) * stretch);
        q.z[i] = float(0.5 + (q.z[i] - 0.5) * stretch);
    }
    sim.measure();
    const auto tracked = surface::tracked_surface(sim.surface_phi(), s);
    const SurfaceMesh m = surface::LiquidSurface(sim.particles(), s, 0, tracked.get()).mesh();
    const auto [pieces, holes] = components_and_holes(m);
    const double dx = 1.0 / 32, particle_volume = dx * dx * dx / 8;
    return {pieces, holes, surface::mesh_volume(m) / (double(q.size()) * particle_volume), closed_and_consistent(m)};
}
}  // namespace

// Thin sheets stay whole: a sheet one particle layer thick (half a cell at 8 a cell) or two,
// spread sideways up to twice the seeding's spacing (1 dx between particles), meshes as one
// closed piece, two seeds. The single layer has no hole up to 2 times; two layers none up to 1.6
// times and at most a few from 1.8 (against 15 at 2 times with isotropic kernels). With
// output.surface.thin_sheets off (Zhu & Bridson's isotropic φ) the single layer tears at 1.8
// times: the measure before and after.
TEST(Surface, ThinSheetsStayWhole) {
    for (const double thick : {0.5, 1.0})
        for (const double stretch : {1.0, 1.3, 1.6, 1.8, 2.0})
            for (const int seed : {1, 2}) {
                const SheetMeasure on = measure_sheet(thick, stretch, seed, true);
                std::printf("sheet %.1f cells, stretched %.1f, seed %d: %d pieces, %ld holes, volume %.2f × the particles'\n", thick,
                            stretch, seed, on.pieces, on.holes, on.volume_ratio);
                const std::string what = std::to_string(thick) + " cells, stretched " + std::to_string(stretch) + ", seed " + std::to_string(seed);
                EXPECT_TRUE(on.closed) << what;
                EXPECT_LT(on.volume_ratio, 5.0) << what << ": a whole sheet is a thickened one, not a slab";
                EXPECT_LE(on.pieces, thick < 0.75 || stretch < 1.9 ? 1 : 2) << what;
                EXPECT_LE(on.holes, thick < 0.75 || stretch < 1.7 ? 0 : stretch < 1.9 ? 2 : 10) << what;
                if (stretch > 1.7 && thick < 0.75) {
                    const SheetMeasure off = measure_sheet(thick, stretch, seed, false);
                    std::printf("  isotropic: %d pieces, %ld holes, volume %.2f\n", off.pieces, off.holes, off.volume_ratio);
                    EXPECT_GT(off.holes, 5) << what << ": the case tests what thin_sheets changes";
                }
            }
}

// The sheets' anisotropy leaves what is not a sheet alone: a drop of 1.5 cells, a ball of 8
// cells and a pool's bulk surface (seeds 1 and 2) enclose the same volume with it as without
// it, to 0.05 %.
TEST(Surface, ThinSheetsLeaveDropsBallsAndPoolsAlone) {
    for (const char* liquid : {R"({"shape": "sphere", "center": [0.503, 0.49, 0.517], "radius": 0.047})",
                               R"({"shape": "sphere", "center": [0.503, 0.49, 0.517], "radius": 0.25})",
                               R"({"shape": "box", "min": [0, 0, 0], "max": [1, 0.41, 1]})"})
        for (const int seed : {1, 2}) {
            Scene s = scene_with(liquid, R"(, "gravity": [0, 0, 0], "solver": {"seed": )" + std::to_string(seed) + "}");
            Simulation sim(s);
            const double on = surface::mesh_volume(surface::LiquidSurface(sim.particles(), s, 0).mesh());
            s.output.surface.thin_sheets = false;
            const double off = surface::mesh_volume(surface::LiquidSurface(sim.particles(), s, 0).mesh());
            std::printf("%s, seed %d: volume with thin_sheets / without %.6f\n", liquid, seed, on / off);
            EXPECT_NEAR(on / off, 1.0, 5e-4) << liquid << ", seed " << seed;
        }
}

// The closed-form eigenvalues of a symmetric 3×3 matrix: R diag(l) Rᵀ for rotations R gives l
// back, sorted, and lo's eigenvector; where lo is not simple there is no answer.
TEST(Surface, SmallestEigenOfSymmetricMatrices) {
    auto rotated = [](const std::array<double, 3>& l, double ax, double ay, std::array<Vec3d, 3>& basis) {
        // An orthonormal basis from two rotations; A = Σ l_i b_i b_iᵀ.
        const Vec3d e0(std::cos(ax), std::sin(ax) * std::cos(ay), std::sin(ax) * std::sin(ay));
        const Vec3d e1(-std::sin(ax), std::cos(ax) * std::cos(ay), std::cos(ax) * std::sin(ay));
        const Vec3d e2(0, -std::sin(ay), std::cos(ay));
        basis = {e0, e1, e2};
        std::array<double, 6> a{};
        for (int i = 0; i < 3; ++i) {
            const Vec3d& b = basis[size_t(i)];
            a[0] += l[size_t(i)] * b.x * b.x; a[1] += l[size_t(i)] * b.y * b.y; a[2] += l[size_t(i)] * b.z * b.z;
            a[3] += l[size_t(i)] * b.x * b.y; a[4] += l[size_t(i)] * b.x * b.z; a[5] += l[size_t(i)] * b.y * b.z;
        }
        return a;
    };
    for (const std::array<double, 3> l : {std::array<double, 3>{0.1, 2, 5}, {5, 0.1, 2}, {3, 3, 0.01}, {1e-3, 0.4, 0.4}, {-1, 2, 7}})
        for (const double ax : {0.0, 0.3, 1.1, 2.9})
            for (const double ay : {0.0, 0.7, 2.0}) {
                std::array<Vec3d, 3> basis;
                const std::array<double, 6> a = rotated(l, ax, ay, basis);
                double lo, mid, hi;
                Vec3d v;
                ASSERT_TRUE(surface::smallest_eigen(a.data(), lo, mid, hi, v));
                std::array<double, 3> sorted = l;
                std::sort(sorted.begin(), sorted.end());
                // lo to round-off; a repeated mid and hi to √ε (acos near its end).
                EXPECT_NEAR(lo, sorted[0], 1e-12 * sorted[2]);
                EXPECT_NEAR(mid, sorted[1], 1e-7 * sorted[2]);
                EXPECT_NEAR(hi, sorted[2], 1e-7 * sorted[2]);
                const size_t which = size_t(std::min_element(l.begin(), l.end()) - l.begin());
                EXPECT_NEAR(std::abs(dot(v, basis[which])), 1.0, 1e-9);
            }
    double lo, mid, hi;
    Vec3d v;
    std::array<Vec3d, 3> basis;
    EXPECT_FALSE(surface::smallest_eigen(rotated({2, 2, 2}, 0.3, 0.7, basis).data(), lo, mid, hi, v)) << "a multiple of I";
    EXPECT_FALSE(surface::smallest_eigen(rotated({1, 1, 4}, 0.3, 0.7, basis).data(), lo, mid, hi, v)) << "lo repeated";
    EXPECT_FALSE(surface::smallest_eigen(rotated({0, 0, 4}, 0.3, 0.7, basis).data(), lo, mid, hi, v)) << "rank 1: a line";
    const double zero[6] = {0, 0, 0, 0, 0, 0};
    EXPECT_FALSE(surface::smallest_eigen(zero, lo, mid, hi, v));
}

// A cell's sheet frame: particles on a plane (jittered across it by a tenth of R) are a sheet,
// with the plane's normal; a line, a ball, a half-space and three particles are not.
TEST(Surface, SheetFrameFindsPlanesOnly) {
    const float R = 2.0f, inv_R2 = 1.0f / (R * R);
    std::vector<float> x, y, z;
    auto frame = [&]() {  // the list padded as the mesher's, with far-away entries
        std::vector<float> px = x, py = y, pz = z;
        while (px.size() % kKernelSumPad) { px.push_back(1e12f); py.push_back(1e12f); pz.push_back(1e12f); }
        return surface::sheet_frame(px.data(), py.data(), pz.data(), px.size(), inv_R2);
    };
    auto fill = [&](auto&& keep) {
        x.clear(), y.clear(), z.clear();
        uint64_t h = 12345;
        auto jitter = [&]() { h = h * 6364136223846793005ull + 1442695040888963407ull; return float((h >> 40) & 0xffff) / 65536.0f - 0.5f; };
        for (float a = -2; a <= 2; a += 0.5f)
            for (float b = -2; b <= 2; b += 0.5f)
                for (float c = -2; c <= 2; c += 0.5f) {
                    const float px = a + 0.2f * jitter(), py = b + 0.2f * jitter(), pz = c + 0.2f * jitter();
                    if (keep(px, py, pz)) { x.push_back(px); y.push_back(py); z.push_back(pz); }
                }
    };
    // A plane tilted about x: normal (0, -sin θ, cos θ); its layer of points within 0.2 of it.
    const float th = 0.4f, ny = -std::sin(th), nz = std::cos(th);
    fill([&](float, float py, float pz) { return std::abs(ny * py + nz * pz) < 0.2f; });
    surface::SheetFrame f = frame();
    EXPECT_NEAR(f.beta, surface::kSheetBeta, 1e-12) << "a plane";
    EXPECT_NEAR(std::abs(f.normal.y * ny + f.normal.z * nz), 1.0, 0.02);
    fill([](float, float, float) { return true; });
    EXPECT_EQ(frame().beta, 1.0) << "a ball";
    fill([](float, float py, float) { return py < 0.0f; });
    EXPECT_EQ(frame().beta, 1.0) << "a half-space";
    x = {0, 0.5f, 1.0f, 1.5f, -0.5f}, y = {0, 0, 0, 0, 0}, z = {0, 0, 0, 0, 0};
    EXPECT_EQ(frame().beta, 1.0) << "a line";
    x = {0, 0.5f, 0}, y = {0, 0, 0.5f}, z = {0, 0, 0};
    EXPECT_EQ(frame().beta, 1.0) << "three particles";
}

// The mesh carries each vertex's velocity (PLY vx vy vz, after the normals) for motion blur:
// a ball moving at (0.7, -0.2, 0.1) m/s has that velocity at every vertex, from the particles
// at frame 0 and from the simulation's grid after a frame; it reads back as written.
TEST(Surface, VerticesCarryTheLiquidsVelocity) {
    const std::string dir = (std::filesystem::temp_directory_path() / "flipsim_vertex_velocity").string();
    std::filesystem::remove_all(dir);
    std::filesystem::create_directories(dir + "/surface");
    std::filesystem::create_directories(dir + "/vdb");
    Scene s = scene_with(R"({"shape": "sphere", "center": [0.5, 0.5, 0.5], "radius": 0.2, "velocity": [0.7, -0.2, 0.1]})",
                         R"(, "gravity": [0, 0, 0])");
    Simulation sim(s);
    for (int frame = 0; frame < 2; ++frame) {
        if (frame == 1) sim.advance_frame();
        const surface::CellVelocity grid = surface::cell_velocity(sim.velocity(), sim.liquid_phi(), sim.grid());
        const SurfaceMesh written = surface::write_surface_frame(dir, sim.particles(), s, frame, frame ? &grid : nullptr);
        const std::string path = dir + "/surface/frame_000" + std::to_string(frame) + ".ply";
        const SurfaceMesh m = surface::read_mesh_ply(path);
        ASSERT_EQ(m.velocities.size(), m.positions.size());
        EXPECT_EQ(m.velocities, written.velocities);
        double worst = 0;
        for (const auto& v : m.velocities)
            worst = std::max({worst, std::abs(v[0] - 0.7), std::abs(v[1] + 0.2), std::abs(v[2] - 0.1)});
        EXPECT_LT(worst, 1e-3) << "frame " << frame;
        EXPECT_NE(test_read(path).find("property float nz\nproperty float vx\nproperty float vy\nproperty float vz\n"), std::string::npos);
    }
}

TEST(Surface, NoLiquidInsideObstacles) {
    // A pool over a sphere sunk in it: the mesh passes around the solid, never through it.
    Scene s = scene_with(R"({"shape": "box", "min": [0, 0, 0], "max": [1, 0.5, 1]})",
                         R"(, "obstacles": [{"shape": "sphere", "center": [0.5, 0.3, 0.5], "radius": 0.15}])");
    Simulation sim(s);
    const surface::LiquidSurface ls(sim.particles(), s, 0);
    const SurfaceMesh m = ls.mesh();
    EXPECT_TRUE(closed_and_consistent(m));
    const double h = ls.voxel_size();
    size_t inside = 0, on_sphere = 0;
    for (const auto& p : m.positions) {
        const double d = std::sqrt(std::pow(p[0] - 0.5, 2) + std::pow(p[1] - 0.3, 2) + std::pow(p[2] - 0.5, 2)) - 0.15;
        if (d < -0.1 * h) ++inside;
        if (std::abs(d) < 0.5 * h) ++on_sphere;
    }
    EXPECT_EQ(inside, 0u);
    EXPECT_GT(on_sphere, 200u) << "the mesh wraps the sphere";
    EXPECT_GT(ls.phi({0.5, 0.3, 0.5}), 0.0) << "the sphere's centre is not liquid";
    EXPECT_LT(ls.phi({0.1, 0.2, 0.1}), 0.0);
}

// The VDB's cell velocity is held at its active cells by rows (j + n.y·k): on a grid with a
// different count along each axis every active cell is found with its value, no other, and a
// walk over them is one over the cells in cell_index order.
TEST(Surface, CellVelocityFindsEachActiveCellOnAnyGridShape) {
    GridSpec g;
    g.n = {7, 5, 3};
    g.dx = 0.1;
    auto on = [](int i, int j, int k) { return (i * 3 + j * 5 + k * 7) % 4 == 1 || (i == 6 && j == 4 && k == 2); };
    const surface::CellVelocity v = surface::CellVelocity::gather(g, [&](int i, int j, int k, std::array<float, 3>& x) {
        x = {float(i), float(j), float(k)};
        return on(i, j, k);
    });
    ASSERT_TRUE(v.valid());
    size_t count = 0;
    for (int k = 0; k < g.n.z; ++k)
        for (int j = 0; j < g.n.y; ++j)
            for (int i = 0; i < g.n.x; ++i) {
                const std::array<float, 3>* x = v.find(i, j, k);
                ASSERT_EQ(x != nullptr, on(i, j, k)) << i << " " << j << " " << k;
                if (x) EXPECT_EQ(*x, (std::array<float, 3>{float(i), float(j), float(k)}));
                count += on(i, j, k);
            }
    EXPECT_EQ(v.active_count(), count);
    size_t last = 0, walked = 0;
    v.for_each([&](int i, int j, int k, const std::array<float, 3>& x) {
        const size_t c = g.cell_index(i, j, k);
        EXPECT_TRUE(walked == 0 || c > last);
        EXPECT_EQ(x, (std::array<float, 3>{float(i), float(j), float(k)}));
        last = c;
        ++walked;
    });
    EXPECT_EQ(walked, count);
}

TEST(Surface, VdbRoundTripHasTheGridsClassVoxelSizeTransformAndValues) {
    const std::string dir = (std::filesystem::temp_directory_path() / "flipsim_vdb_roundtrip").string();
    std::filesystem::create_directories(dir);
    Scene s = scene_with(R"({"shape": "sphere", "center": [0.5, 0.5, 0.5], "radius": 0.25})", R"(, "gravity": [0, 0, 0])");
    s.domain_min = {-1, 0.5, 2};
    s.domain_max = {0, 1.5, 3};
    s.liquids[0].shape = Shape::sphere({-0.5, 1.0, 2.5}, 0.25);
    Simulation sim(s);
    const surface::LiquidSurface ls(sim.particles(), s, 0);
    const GridSpec g = s.grid();
    const surface::CellVelocity v = surface::CellVelocity::gather(g, [](int i, int j, int k, std::array<float, 3>& x) {
        x = {float(i), float(j) * 0.5f, -float(k)};
        return (i + j + k) % 3 == 0;
    });
    // The sparse field finds each cell's value, and none where the cell is off.
    size_t expected = 0;
    for (int k = 0; k < g.n.z; ++k)
        for (int j = 0; j < g.n.y; ++j)
            for (int i = 0; i < g.n.x; ++i) {
                const std::array<float, 3>* x = v.find(i, j, k);
                ASSERT_EQ(x != nullptr, (i + j + k) % 3 == 0) << i << " " << j << " " << k;
                if (x) EXPECT_EQ(*x, (std::array<float, 3>{float(i), float(j) * 0.5f, -float(k)}));
                expected += (i + j + k) % 3 == 0;
            }
    ASSERT_EQ(v.active_count(), expected);
    const std::string path = dir + "/f.vdb";
    ls.write_vdb(path, &v, 7, 0.25);
    EXPECT_FALSE(std::filesystem::exists(path + ".tmp"));
    const auto grids = surface::inspect_vdb(path);
    ASSERT_EQ(grids.size(), 2u);
    const double h = g.dx / 2;
    EXPECT_EQ(grids[0].name, "surface");
    EXPECT_EQ(grids[0].grid_class, "level set");
    EXPECT_EQ(grids[0].value_type, "float");
    EXPECT_DOUBLE_EQ(grids[0].voxel_size, h);
    for (int a = 0; a < 3; ++a) EXPECT_NEAR(grids[0].origin[size_t(a)], s.domain_min[a] + 0.5 * h, 1e-12);
    EXPECT_EQ(grids[1].name, "v");
    EXPECT_EQ(grids[1].value_type, "vec3s");
    EXPECT_DOUBLE_EQ(grids[1].voxel_size, g.dx);
    for (int a = 0; a < 3; ++a) EXPECT_NEAR(grids[1].origin[size_t(a)], s.domain_min[a] + 0.5 * g.dx, 1e-12);
    EXPECT_EQ(grids[1].active_voxels, v.active_count());
    // Values: φ at voxel centres as the surface reports it, the velocity as given.
    for (auto [i, j, k] : {std::array<int, 3>{32, 32, 32}, {32, 48, 32}, {20, 31, 40}, {0, 0, 0}}) {
        const float phi = surface::vdb_value(path, "surface", i, j, k)[0];
        EXPECT_NEAR(phi, ls.phi({s.domain_min.x + (i + 0.5) * h, s.domain_min.y + (j + 0.5) * h, s.domain_min.z + (k + 0.5) * h}), 1e-6);
    }
    EXPECT_LT(surface::vdb_value(path, "surface", 32, 32, 32)[0], 0.0f);
    EXPECT_GT(surface::vdb_value(path, "surface", 0, 0, 0)[0], 0.0f);
    EXPECT_EQ(surface::vdb_value(path, "v", 3, 3, 3), (std::array<float, 3>{3, 1.5f, -3}));
    surface::CellVelocity back;
    ASSERT_TRUE(surface::read_vdb_velocity(path, g, back));
    EXPECT_EQ(back.row_start, v.row_start);
    EXPECT_EQ(back.i, v.i);
    EXPECT_EQ(back.v, v.v);
    // The tracked surface reads back exactly, the sides of the cells off its band included:
    // the ball's interior, and a pool's, whose deep part touches five domain sides (a flood
    // fill could not tell its side).
    for (const bool pool : {false, true}) {
        Scene sp = scene_with(R"({"shape": "box", "min": [0, 0, 0], "max": [1, 0.6, 1]})");
        Simulation pool_sim(sp);
        const Scene& sc = pool ? sp : s;
        const GridSpec gp = sc.grid();
        const auto tracked = surface::tracked_surface(pool ? pool_sim.surface_phi() : sim.surface_phi(), sc);
        ASSERT_TRUE(tracked);
        const surface::LiquidSurface lp(pool ? pool_sim.particles() : sim.particles(), sc, 0, tracked.get());
        lp.write_vdb(path, &v, 7, 0.25, nullptr, nullptr, tracked.get());
        const auto with = surface::inspect_vdb(path);
        ASSERT_EQ(with.size(), 3u);
        const auto it = std::find_if(with.begin(), with.end(), [](const surface::VdbGridInfo& i) { return i.name == "surface_tracked"; });
        ASSERT_NE(it, with.end());
        EXPECT_EQ(it->grid_class, "level set");
        EXPECT_DOUBLE_EQ(it->voxel_size, gp.dx);
        surface::TrackedSurface t;
        ASSERT_TRUE(surface::read_vdb_tracked(path, gp, t));
        ASSERT_EQ(t.phi.size(), tracked->phi.size());
        size_t deep = 0, band = 0;
        for (size_t c = 0; c < t.phi.count(); ++c) {
            ASSERT_EQ(t.phi[c], tracked->phi[c]) << c;
            band += t.active(c);
            deep += t.phi[c] <= -float(kFar * gp.dx);
        }
        EXPECT_EQ(it->active_voxels, band) << "the band the file holds active is the one active() finds";
        EXPECT_GT(deep, pool ? 10000u : 100u) << "the liquid's interior is off the band";
    }
}

TEST(Surface, FloatKernelSumsAgreeWithTheSolversLevelSet) {
    // At resolution_scale 1 the surface voxels are the cell centres: its gathered float sums
    // must give the solver's particle level set (double, ParticlePhi::sum) to float round-off,
    // beside walls (mirror images) too. Without the sheets' anisotropy, which the solver's
    // level set does not have.
    Scene s = scene_with(R"({"shape": "box", "min": [0, 0, 0], "max": [0.45, 0.3, 1]},
                            {"shape": "sphere", "center": [0.7, 0.7, 0.4], "radius": 0.15})",
                         R"(, "gravity": [0, 0, 0], "output": {"surface": {"resolution_scale": 1, "thin_sheets": false}})");
    Simulation sim(s);
    const surface::LiquidSurface ls(sim.particles(), s, 0);
    Particles p = sim.particles();
    ParticleBins bins;
    BinScratch scratch;
    const GridSpec g = s.grid();
    bin_particles(p, g, bins, scratch);
    const ParticlePhi kernel(g, s.solver.level_set, s.solver.particles_per_cell);
    size_t compared = 0;
    double worst = 0;
    // The reference is the scalar double sum (visit(), mirror images one by one), not the
    // vectorized one, which shares the mesher's way of reaching the images.
    const bool was = simd_enabled();
    set_simd_enabled(false);
    for (int k = 0; k < g.n.z; ++k)
        for (int j = 0; j < g.n.y; ++j)
            for (int i = 0; i < g.n.x; ++i) {
                const Vec3d x = g.cell_center(i, j, k);
                const double ref = kernel.phi(kernel.sum(p, bins, x), x);
                if (std::abs(ref) > 0.45 * g.dx) continue;  // the band both evaluate, unclipped
                worst = std::max(worst, std::abs(ls.phi({x.x, x.y, x.z}) - ref));
                ++compared;
            }
    set_simd_enabled(was);
    std::printf("%zu cells compared: largest difference %.2e dx\n", compared, worst / g.dx);
    EXPECT_GT(compared, 800u);
    EXPECT_LT(worst, 1e-5 * g.dx);
}
