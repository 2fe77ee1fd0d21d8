#include "surface/frame_outputs.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>

#include "flipsim/core/parallel.h"
#include "flipsim/stages/level_set.h"
#include "io/output.h"
#include "io/vtk.h"
#include "surface/mesh_file.h"

namespace flipsim::surface {

std::string surface_frame_name(int frame, MeshFormat format) {
    return io::frame_file_name("surface", frame, std::string(to_string(format)));
}

std::string vdb_frame_name(int frame) { return io::frame_file_name("vdb", frame, "vdb"); }
std::string tracked_frame_name(int frame) { return io::frame_file_name("surface", frame, "tracked.vdb"); }

std::shared_ptr<TrackedSurface> tracked_surface(const Array3<float>& phi, const Scene& scene) {
    const GridSpec g = scene.grid();
    if (!(scene.solver.level_set.surface_tolerance > 0) || phi.size() != g.n) return nullptr;
    auto t = std::make_shared<TrackedSurface>();
    t->grid = g;
    t->phi = phi;
    const float far = t->band_edge();
    for (size_t c = 0; c < phi.count(); ++c)
        if (!(std::abs(t->phi[c]) < far)) t->phi[c] = std::copysign(float(kFar * g.dx), t->phi[c]);  // as it reads back from the VDB
    return t;
}

SurfaceMesh write_surface_frame(const std::string& out_dir, const Particles& p, const Scene& scene, int frame,
                                const CellVelocity* velocity, const CellScalar* pressure, const TrackedSurface* tracked) {
    namespace fs = std::filesystem;
    const OutputSettings& o = scene.output;
    SurfaceMesh m;
    if (!o.surface.enabled && !o.vdb) return m;
    const double time = frame / o.fps;
    const LiquidSurface ls(p, scene, frame, tracked);
    const bool colored = p.has(kAttrColor);
    if (o.surface.enabled) {
        m = ls.mesh();
        if (colored) m.colors = surface_colors(m, p, scene.grid(), o.surface.kernel_radius * scene.grid().dx);
        // The vertices' velocity for motion blur: the VDB's grid velocity where there is one
        // (the simulation's, which `flipsim mesh` reads back), else the particles' averaged
        // into the cells (what `flipsim mesh` computes again from the same bytes).
        m.velocities = vertex_velocities(m, velocity ? *velocity : cell_velocity_from_particles(p, scene.grid()));
        char comment[96];
        std::snprintf(comment, sizeof comment, "flipsim surface frame %d time %.9g", frame, time);
        write_mesh_file((fs::path(out_dir) / surface_frame_name(frame, o.surface.format)).string(), m, o.surface.format, comment);
        if (o.vtk)
            io::write_file_atomic((fs::path(out_dir) / io::vtk_frame_name("surface", frame)).string(),
                                  io::encode_mesh_vtp(m.positions, m.normals, m.triangles, m.colors, m.velocities));
    }
    if (o.vdb) {
        const CellVelocity color = colored ? cell_color_from_particles(p, scene.grid()) : CellVelocity{};
        CellScalar none;
        if (o.vdb_pressure && !pressure) {
            none.grid = scene.grid();
            none.v.assign(none.grid.cell_count(), 0.0f);
            none.active.assign(none.grid.cell_count(), 0);
        }
        ls.write_vdb((fs::path(out_dir) / vdb_frame_name(frame)).string(), velocity, frame, time, colored ? &color : nullptr,
                     o.vdb_pressure ? (pressure ? pressure : &none) : nullptr, tracked);
    } else if (tracked) {
        write_tracked_vdb((fs::path(out_dir) / tracked_frame_name(frame)).string(), *tracked, frame, time);
    }
    return m;
}

CellVelocity cell_velocity(const MacVelocity& u, const Array3<float>& liquid_phi, const GridSpec& g) {
    return CellVelocity::gather(g, [&](int i, int j, int k, std::array<float, 3>& v) {
        if (!(liquid_phi(i, j, k) < float(g.dx))) return false;
        v = {0.5f * (u.u(i, j, k) + u.u(i + 1, j, k)), 0.5f * (u.v(i, j, k) + u.v(i, j + 1, k)),
             0.5f * (u.w(i, j, k) + u.w(i, j, k + 1))};
        return true;
    });
}

namespace {
/// Trilinear averages of a per-particle vector (value(q, out[3])) at the cell centres.
template <class Value>
CellVelocity cell_average(const Particles& p, const GridSpec& g, Value&& value) {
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
                    double v[3];
                    value(q, v);
                    s[0] += w; s[1] += w * v[0]; s[2] += w * v[1]; s[3] += w * v[2];
                }
    }
    return CellVelocity::gather(g, [&](int i, int j, int k, std::array<float, 3>& v) {
        const double* s = &sum[g.cell_index(i, j, k) * 4];
        if (!(s[0] > 0)) return false;
        v = {float(s[1] / s[0]), float(s[2] / s[0]), float(s[3] / s[0])};
        return true;
    });
}
}  // namespace

CellVelocity cell_velocity_from_particles(const Particles& p, const GridSpec& g) {
    return cell_average(p, g, [&](size_t q, double v[3]) { v[0] = p.vx[q], v[1] = p.vy[q], v[2] = p.vz[q]; });
}

CellVelocity cell_color_from_particles(const Particles& p, const GridSpec& g) {
    return cell_average(p, g, [&](size_t q, double v[3]) {
        for (int c = 0; c < 3; ++c) v[c] = color_of_byte(color_byte(p.color[c][q]));
    });
}

std::vector<std::array<uint8_t, 3>> surface_colors(const SurfaceMesh& m, const Particles& p, const GridSpec& g, double radius) {
    // The particles by cell (a stable counting sort), then for each vertex the cells its
    // radius reaches, in a fixed order: the same colours at any thread count.
    const size_t cells = g.cell_count();
    std::vector<uint32_t> start(cells + 1, 0), order(p.size());
    std::vector<uint32_t> cell_of(p.size());
    for (size_t q = 0; q < p.size(); ++q) {
        const Index3 c = g.cell_of(p.position(q));
        cell_of[q] = uint32_t(g.cell_index(c.x, c.y, c.z));
        ++start[cell_of[q] + 1];
    }
    for (size_t c = 0; c < cells; ++c) start[c + 1] += start[c];
    {
        std::vector<uint32_t> at(start.begin(), start.end() - 1);
        for (size_t q = 0; q < p.size(); ++q) order[at[cell_of[q]]++] = uint32_t(q);
    }
    std::vector<std::array<float, 3>> rgb(p.size());
    for (size_t q = 0; q < p.size(); ++q)
        for (int c = 0; c < 3; ++c) rgb[q][size_t(c)] = color_of_byte(color_byte(p.color[c][q]));
    const int reach = std::max(1, int(std::ceil(radius / g.dx)));
    const double r2 = radius * radius;
    std::vector<std::array<uint8_t, 3>> out(m.positions.size());
    parallel_for_each(m.positions.size(), [&](size_t v) {
        const Vec3d x(m.positions[v][0], m.positions[v][1], m.positions[v][2]);
        const Index3 c0 = g.cell_of(x);
        double sum[3] = {0, 0, 0}, wsum = 0, best = 1e300;
        std::array<float, 3> nearest{float(kDefaultColor[0]), float(kDefaultColor[1]), float(kDefaultColor[2])};
        for (int dk = -reach; dk <= reach; ++dk)
            for (int dj = -reach; dj <= reach; ++dj)
                for (int di = -reach; di <= reach; ++di) {
                    const int i = c0.x + di, j = c0.y + dj, k = c0.z + dk;
                    if (i < 0 || j < 0 || k < 0 || i >= g.n.x || j >= g.n.y || k >= g.n.z) continue;
                    const size_t c = g.cell_index(i, j, k);
                    for (uint32_t s = start[c]; s < start[c + 1]; ++s) {
                        const uint32_t q = order[s];
                        const Vec3d d = p.position(q) - x;
                        const double d2 = dot(d, d);
                        if (d2 < best) best = d2, nearest = rgb[q];
                        if (d2 >= r2) continue;
                        const double t = 1 - d2 / r2, w = t * t * t;
                        wsum += w;
                        for (int a = 0; a < 3; ++a) sum[a] += w * rgb[q][size_t(a)];
                    }
                }
        for (int a = 0; a < 3; ++a) out[v][size_t(a)] = color_byte(wsum > 0 ? float(sum[a] / wsum) : nearest[size_t(a)]);
    }, 1024);
    return out;
}

std::vector<std::array<float, 3>> vertex_velocities(const SurfaceMesh& m, const CellVelocity& v) {
    const GridSpec& g = v.grid;
    std::vector<std::array<float, 3>> out(m.positions.size(), {0, 0, 0});
    if (!v.valid()) return out;
    parallel_for_each(m.positions.size(), [&](size_t q) {
        const auto& x = m.positions[q];
        double f[3];
        int b[3];
        for (int a = 0; a < 3; ++a) {
            f[a] = (double(x[size_t(a)]) - g.origin[a]) / g.dx - 0.5;
            b[a] = int(std::floor(f[a]));
            f[a] -= b[a];
        }
        double sum[3] = {0, 0, 0}, wsum = 0;
        for (int c = 0; c < 8; ++c) {
            const int i = b[0] + (c & 1), j = b[1] + ((c >> 1) & 1), k = b[2] + ((c >> 2) & 1);
            if (i < 0 || j < 0 || k < 0 || i >= g.n.x || j >= g.n.y || k >= g.n.z) continue;
            const std::array<float, 3>* value = v.find(i, j, k);
            if (!value) continue;
            const double w = ((c & 1) ? f[0] : 1 - f[0]) * (((c >> 1) & 1) ? f[1] : 1 - f[1]) * (((c >> 2) & 1) ? f[2] : 1 - f[2]);
            wsum += w;
            for (int a = 0; a < 3; ++a) sum[a] += w * (*value)[size_t(a)];
        }
        if (wsum > 0)
            for (int a = 0; a < 3; ++a) out[q][size_t(a)] = float(sum[a] / wsum);
    }, 4096);
    return out;
}

}  // namespace flipsim::surface
