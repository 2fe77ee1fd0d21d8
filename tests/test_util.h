/// @file tests/test_util.h
/// Small helpers shared by the tests.
#pragma once
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "flipsim/grid/grid_spec.h"
#include "flipsim/grid/mac_grid.h"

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

}  // namespace flipsim::test
