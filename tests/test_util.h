/// @file tests/test_util.h
/// Small helpers shared by the tests.
#pragma once
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <algorithm>
#include <array>
#include <cmath>
#include <vector>
#include <sstream>
#include <string>

#include <sys/wait.h>
#include <unistd.h>

#include "flipsim/geometry/mesh.h"
#include "flipsim/geometry/transform.h"
#include "flipsim/grid/array3.h"
#include "flipsim/grid/grid_spec.h"
#include "flipsim/grid/mac_grid.h"
#include "flipsim/particles/particles.h"

namespace flipsim::test {

inline GridSpec grid(int nx, int ny, int nz, double dx, Vec3d origin = {0, 0, 0}) {
    GridSpec g;
    g.n = {nx, ny, nz};
    g.dx = dx;
    g.origin = origin;
    return g;
}

/// Fills every face of `vel` with component `axis` of f(face centre).
template <class F>
MacVelocity fill_faces(const GridSpec& g, F&& f) {
    MacVelocity v(g);
    for (int a = 0; a < 3; ++a) {
        const Index3 s = g.face_size(a);
        for (int k = 0; k < s.z; ++k)
            for (int j = 0; j < s.y; ++j)
                for (int i = 0; i < s.x; ++i) v[a](i, j, k) = float(f(g.face_center(a, i, j, k))[a]);
    }
    return v;
}

/// f(cell centre) at every cell, e.g. a level set.
template <class F>
Array3<float> cell_field(const GridSpec& g, F&& f) {
    Array3<float> a(g.n);
    for (int k = 0; k < g.n.z; ++k)
        for (int j = 0; j < g.n.y; ++j)
            for (int i = 0; i < g.n.x; ++i) a(i, j, k) = float(f(g.cell_center(i, j, k)));
    return a;
}

/// A fresh empty folder under the system temp dir.
inline std::string temp_dir(const std::string& name) {
    namespace fs = std::filesystem;
    const fs::path p = fs::temp_directory_path() / ("flipsim_test_" + name);
    fs::remove_all(p);
    fs::create_directories(p);
    return p.string();
}

inline std::string read_text(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
}

inline void write_text(const std::string& path, const std::string& text) {
    std::ofstream(path, std::ios::binary) << text;
}

#ifdef FLIPSIM_BIN
/// The `flipsim` binary's exit code and stderr for one command line (stdout discarded).
struct CliResult {
    int code;
    std::string err;
};
inline CliResult run_flipsim(const std::string& args) {
    namespace fs = std::filesystem;
    // One stderr file per call: ctest runs tests in parallel processes.
    static int calls = 0;
    const std::string errfile = (fs::temp_directory_path() / ("flipsim_cli_stderr_" + std::to_string(getpid()) + "_" +
                                                              std::to_string(calls++) + ".txt")).string();
    const int status = std::system((std::string(FLIPSIM_BIN) + " " + args + " >/dev/null 2>" + errfile).c_str());
    CliResult r{WIFEXITED(status) ? WEXITSTATUS(status) : -1, read_text(errfile)};
    fs::remove(errfile);
    return r;
}
#endif

/// A closed, outward-wound icosphere: an icosahedron subdivided `levels` times, projected onto
/// the sphere of radius r about c.
inline TriangleMesh icosphere(Vec3d c, double r, int levels) {
    const double t = (1.0 + std::sqrt(5.0)) / 2.0;
    TriangleMesh m;
    m.vertices = {{-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0}, {0, -1, t}, {0, 1, t},
                  {0, -1, -t}, {0, 1, -t}, {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}};
    m.triangles = {{0, 11, 5}, {0, 5, 1}, {0, 1, 7}, {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
                   {11, 10, 2}, {10, 7, 6}, {7, 1, 8}, {3, 9, 4}, {3, 4, 2}, {3, 2, 6}, {3, 6, 8},
                   {3, 8, 9}, {4, 9, 5}, {2, 4, 11}, {6, 2, 10}, {8, 6, 7}, {9, 8, 1}};
    for (auto& v : m.vertices) v = v / length(v);
    for (int l = 0; l < levels; ++l) {
        std::vector<std::array<uint32_t, 3>> next;
        std::map<std::pair<uint32_t, uint32_t>, uint32_t> mids;
        auto mid = [&](uint32_t a, uint32_t b) {
            const auto key = std::minmax(a, b);
            auto it = mids.find(key);
            if (it != mids.end()) return it->second;
            const Vec3d p = (m.vertices[a] + m.vertices[b]) * 0.5;
            m.vertices.push_back(p / length(p));
            return mids[key] = uint32_t(m.vertices.size() - 1);
        };
        for (const auto& tr : m.triangles) {
            const uint32_t a = mid(tr[0], tr[1]), b = mid(tr[1], tr[2]), cc = mid(tr[2], tr[0]);
            next.push_back({tr[0], a, cc});
            next.push_back({tr[1], b, a});
            next.push_back({tr[2], cc, b});
            next.push_back({a, b, cc});
        }
        m.triangles = std::move(next);
    }
    for (auto& v : m.vertices) v = c + v * r;
    return m;
}

/// A UV sphere (the same topology at any radius) written as an OBJ file; returns its volume as a
/// polyhedron (the deforming-obstacle tests).
inline double write_ball_obj(const std::string& path, double r, Vec3d c, int rings = 16, int segs = 32) {
    std::vector<Vec3d> v{c + Vec3d(0, r, 0)};
    std::vector<std::array<int, 3>> f;
    for (int i = 1; i < rings; ++i)
        for (int j = 0; j < segs; ++j) {
            constexpr double pi = 3.14159265358979323846;
            const double th = pi * i / rings, ph = 2 * pi * j / segs;
            v.push_back(c + Vec3d(std::sin(th) * std::cos(ph), std::cos(th), std::sin(th) * std::sin(ph)) * r);
        }
    v.push_back(c - Vec3d(0, r, 0));
    const int last = int(v.size());
    for (int j = 0; j < segs; ++j) f.push_back({1, 2 + (j + 1) % segs, 2 + j});
    for (int i = 0; i < rings - 2; ++i)
        for (int j = 0; j < segs; ++j) {
            const int a = 2 + i * segs + j, b = 2 + i * segs + (j + 1) % segs;
            f.push_back({a, b, b + segs});
            f.push_back({a, b + segs, a + segs});
        }
    for (int j = 0; j < segs; ++j) f.push_back({2 + (rings - 2) * segs + j, 2 + (rings - 2) * segs + (j + 1) % segs, last});
    std::string text;
    char line[128];
    for (const Vec3d& p : v) { std::snprintf(line, sizeof line, "v %.9f %.9f %.9f\n", p.x, p.y, p.z); text += line; }
    double vol = 0;
    for (const auto& t : f) {
        std::snprintf(line, sizeof line, "f %d %d %d\n", t[0], t[1], t[2]);
        text += line;
        const Vec3d a = v[size_t(t[0] - 1)], b = v[size_t(t[1] - 1)], d = v[size_t(t[2] - 1)];
        vol += dot(a, cross(b, d)) / 6;
    }
    std::filesystem::create_directories(std::filesystem::path(path).parent_path());
    test::write_text(path, text);
    return std::abs(vol);
}

/// Σ m v over the particles (each of mass m): the liquid's momentum.
inline Vec3d momentum(const Particles& p, double m) {
    Vec3d s;
    for (size_t i = 0; i < p.size(); ++i) s += Vec3d(p.vx[i], p.vy[i], p.vz[i]) * m;
    return s;
}

/// The mean height of a level set's surface (its lowest zero crossing upward in each column,
/// interpolated between the cell centres) over the columns whose centres lie at least `radius`
/// from the vertical line through `axis` (x, z): a tank's level away from what stands in it.
inline double mean_surface_height(const Array3<float>& phi, const GridSpec& g, double axis_x, double axis_z, double radius) {
    double s = 0;
    int n = 0;
    for (int k = 0; k < g.n.z; ++k)
        for (int i = 0; i < g.n.x; ++i) {
            const Vec3d c = g.cell_center(i, 0, k);
            if (std::hypot(c.x - axis_x, c.z - axis_z) < radius) continue;
            for (int j = 0; j + 1 < g.n.y; ++j)
                if (phi(i, j, k) < 0 && phi(i, j + 1, k) >= 0) {
                    s += g.cell_center(i, j, k).y + g.dx * phi(i, j, k) / (phi(i, j, k) - phi(i, j + 1, k));
                    ++n;
                    break;
                }
        }
    return n > 0 ? s / n : 0.0;
}

}  // namespace flipsim::test
