#include "surface/frame_outputs.h"

#include <cmath>
#include <cstdio>
#include <filesystem>

#include "flipsim/core/parallel.h"
#include "io/output.h"
#include "surface/mesh_file.h"

namespace flipsim::surface {

std::string surface_frame_name(int frame, MeshFormat format) {
    return io::frame_file_name("surface", frame, std::string(to_string(format)));
}

std::string vdb_frame_name(int frame) { return io::frame_file_name("vdb", frame, "vdb"); }

SurfaceMesh write_surface_frame(const std::string& out_dir, const Particles& p, const Scene& scene, int frame,
                                const CellVelocity* velocity) {
    namespace fs = std::filesystem;
    const OutputSettings& o = scene.output;
    SurfaceMesh m;
    if (!o.surface.enabled && !o.vdb) return m;
    const double time = frame / o.fps;
    const LiquidSurface ls(p, scene, frame);
    if (o.surface.enabled) {
        m = ls.mesh();
        char comment[96];
        std::snprintf(comment, sizeof comment, "flipsim surface frame %d time %.9g", frame, time);
        const std::string bytes = o.surface.format == MeshFormat::Obj ? encode_mesh_obj(m, comment) : encode_mesh_ply(m, comment);
        io::write_file_atomic((fs::path(out_dir) / surface_frame_name(frame, o.surface.format)).string(), bytes);
    }
    if (o.vdb) ls.write_vdb((fs::path(out_dir) / vdb_frame_name(frame)).string(), velocity, frame, time);
    return m;
}

CellVelocity cell_velocity(const MacVelocity& u, const Array3<float>& liquid_phi, const GridSpec& g) {
    CellVelocity c;
    c.grid = g;
    c.v.resize(g.cell_count());
    c.active.resize(g.cell_count());
    parallel_rows(g.n.y, g.n.z, [&](int j, int k) {
        for (int i = 0; i < g.n.x; ++i) {
            const size_t idx = g.cell_index(i, j, k);
            c.v[idx] = {0.5f * (u.u(i, j, k) + u.u(i + 1, j, k)), 0.5f * (u.v(i, j, k) + u.v(i, j + 1, k)),
                        0.5f * (u.w(i, j, k) + u.w(i, j, k + 1))};
            c.active[idx] = liquid_phi(i, j, k) < float(g.dx);
        }
    });
    return c;
}

CellVelocity cell_velocity_from_particles(const Particles& p, const GridSpec& g) {
    CellVelocity c;
    c.grid = g;
    std::vector<double> sum(g.cell_count() * 4, 0.0);
    for (size_t q = 0; q < p.size(); ++q) {
        // Trilinear weights to the 8 cell centres around the particle (serial: the order of the
        // sums is the particles' order, so the result is the same at any thread count).
        const double fx = (p.x[q] - g.origin.x) / g.dx - 0.5, fy = (p.y[q] - g.origin.y) / g.dx - 0.5,
                     fz = (p.z[q] - g.origin.z) / g.dx - 0.5;
        if (!std::isfinite(fx + fy + fz)) continue;
        const int i0 = int(std::floor(fx)), j0 = int(std::floor(fy)), k0 = int(std::floor(fz));
        for (int dk = 0; dk < 2; ++dk)
            for (int dj = 0; dj < 2; ++dj)
                for (int di = 0; di < 2; ++di) {
                    const int i = i0 + di, j = j0 + dj, k = k0 + dk;
                    if (i < 0 || j < 0 || k < 0 || i >= g.n.x || j >= g.n.y || k >= g.n.z) continue;
                    const double w = (di ? fx - i0 : 1 - (fx - i0)) * (dj ? fy - j0 : 1 - (fy - j0)) * (dk ? fz - k0 : 1 - (fz - k0));
                    double* s = &sum[g.cell_index(i, j, k) * 4];
                    s[0] += w; s[1] += w * p.vx[q]; s[2] += w * p.vy[q]; s[3] += w * p.vz[q];
                }
    }
    c.v.resize(g.cell_count());
    c.active.resize(g.cell_count());
    for (size_t idx = 0; idx < g.cell_count(); ++idx) {
        const double* s = &sum[idx * 4];
        c.active[idx] = s[0] > 0;
        c.v[idx] = s[0] > 0 ? std::array<float, 3>{float(s[1] / s[0]), float(s[2] / s[0]), float(s[3] / s[0])}
                            : std::array<float, 3>{0, 0, 0};
    }
    return c;
}

}  // namespace flipsim::surface
