/// @file surface/surface.h
/// The liquid's surface for output: a narrow-band level set at `resolution_scale` × the
/// simulation resolution, built from the particles, and a closed triangle mesh of it.
/// OpenVDB does the sparse storage, the smoothing, the meshing and the .vdb files; it stays in
/// surface.cpp, so nothing else includes its headers (docs/architecture.md §4: heavy headers off the core).
///
/// The level set, at the centre x of each surface voxel:
///  1. the particle level set's formula (stages/level_set.h, Zhu & Bridson 2005) with the
///     surface settings' R and r. It averages particle positions, so jittered particles at rest
///     give a smooth surface rather than one bump per particle; it is evaluated only in the cells
///     around a change of particle occupancy, the rest is ±(band) by occupancy. Given the
///     solver's tracked surface, blended with it where the liquid is resolved: jittered
///     particles leave waves of about 0.3 dx on any kernel average, the tracked surface is flat
///     where the liquid is (docs/method.md "The output surface"). Where the particles lie in a
///     plane (a sheet a layer or two thick) the mean's offset along it counts less, so the
///     sheet does not tear into beads (surface/sheets.h, output.surface.thin_sheets);
///  2. clipped against the domain box and the obstacles at the frame's time t = frame / fps:
///     φ = max(φ, d_box(x), -φ_solid(x)), so the mesh closes on walls and never enters a solid;
///  3. `smoothing` iterations of mean-curvature flow, then (with preserve_volume) an offset
///     by ΔV / area that gives the volume back, then the clip again;
///  4. meshed with OpenVDB's volumeToMesh at φ = 0; quads are split into triangles, normals are
///     area-weighted face normals, pointing out of the liquid.
/// It reads only the particle positions (as float, as the particle cache stores them) and the
/// scene, so `flipsim mesh` rebuilds exactly what the run wrote, at any thread count.
#pragma once
#include <array>
#include <cmath>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "flipsim/core/parallel.h"
#include "flipsim/grid/array3.h"
#include "flipsim/grid/grid_spec.h"
#include "flipsim/particles/particles.h"
#include "flipsim/sim/scene.h"

namespace flipsim::surface {

struct SurfaceMesh {
    std::vector<std::array<float, 3>> positions, normals;  ///< world space (m); unit normals
    std::vector<std::array<uint32_t, 3>> triangles;        ///< counter-clockwise seen from outside
    std::vector<std::array<uint8_t, 3>> colors;            ///< per vertex, with the colour attribute (else empty)
    std::vector<std::array<float, 3>> velocities;          ///< per vertex (m/s), for motion blur (empty: none)
};

/// A vector field at the simulation's cell centres, held at its active cells only: the `v`
/// (and `color`) grid of the .vdb, the liquid and one layer around it, a third of a splash's
/// cells. 16 B an active cell, where a dense field cost 13 B every cell (217 MB at 256³).
/// Row (j, k)'s active cells are entries [row_start[r], row_start[r + 1]) with r = j + n.y·k,
/// ascending in i: the order of cell_index, so a walk over the entries is one over the cells.
struct CellVelocity {
    GridSpec grid;
    std::vector<uint32_t> i;                ///< each active cell's x index
    std::vector<std::array<float, 3>> v;    ///< its value
    std::vector<uint64_t> row_start;        ///< n.y·n.z + 1 entries; empty: no field at all

    bool valid() const { return row_start.size() == size_t(grid.n.y) * size_t(grid.n.z) + 1; }
    size_t active_count() const { return v.size(); }
    /// The value at cell (i, j, k) (in the grid), null where the cell is not active.
    const std::array<float, 3>* find(int ci, int cj, int ck) const;
    /// Calls f(i, j, k, value) for each active cell, in cell_index order.
    template <class F>
    void for_each(F&& f) const {
        for (int k = 0; k < grid.n.z; ++k)
            for (int j = 0; j < grid.n.y; ++j) {
                const size_t r = size_t(j) + size_t(grid.n.y) * size_t(k);
                for (uint64_t e = row_start[r]; e < row_start[r + 1]; ++e) f(int(i[e]), j, k, v[e]);
            }
    }
    /// The field of the cells where value(i, j, k, out) returns true (called twice a cell, from
    /// any thread: it must be a pure function of the cell); the same field at any thread count.
    template <class F>
    static CellVelocity gather(const GridSpec& g, F&& value);
};

/// One value per simulation cell (the pressure in Pa), and which cells the VDB holds.
struct CellScalar {
    GridSpec grid;
    std::vector<float> v;
    std::vector<uint8_t> active;
};

/// The solver's tracked surface (stages/surface.h) at the simulation's cell centres: the field
/// that is exactly flat where the liquid is calm. Its band (|φ| < kFar·dx) is what the VDB
/// holds active; the other cells hold ±kFar·dx by their side, exactly.
struct TrackedSurface {
    GridSpec grid;
    Array3<float> phi;
    /// Whether cell c (cell_index) is on the band.
    bool active(size_t c) const { return std::abs(phi[c]) < band_edge(); }
    /// Below this |φ| a cell is on the band: kFar·dx less a margin (the off-band value is kFar·dx).
    float band_edge() const;
};

template <class F>
CellVelocity CellVelocity::gather(const GridSpec& g, F&& value) {
    CellVelocity c;
    c.grid = g;
    const size_t rows = size_t(g.n.y) * size_t(g.n.z);
    c.row_start.assign(rows + 1, 0);
    // Count each row's active cells, then fill each row's entries in place.
    parallel_rows(g.n.y, g.n.z, [&](int j, int k) {
        std::array<float, 3> x;
        uint64_t count = 0;
        for (int i = 0; i < g.n.x; ++i) count += value(i, j, k, x) ? 1 : 0;
        c.row_start[size_t(j) + size_t(g.n.y) * size_t(k) + 1] = count;
    });
    for (size_t r = 0; r < rows; ++r) c.row_start[r + 1] += c.row_start[r];
    c.i.resize(c.row_start[rows]);
    c.v.resize(c.row_start[rows]);
    parallel_rows(g.n.y, g.n.z, [&](int j, int k) {
        uint64_t e = c.row_start[size_t(j) + size_t(g.n.y) * size_t(k)];
        std::array<float, 3> x;
        for (int i = 0; i < g.n.x; ++i)
            if (value(i, j, k, x)) c.i[e] = uint32_t(i), c.v[e] = x, ++e;
    });
    return c;
}

/// Its voxel (I, J, K) has its centre at domain min + (I + ½, J + ½, K + ½)·h, h = dx / scale,
/// for I in [-1, n.x·s] (one voxel outside the domain on each side, so the mesh closes there).
class LiquidSurface {
  public:
    /// Builds the level set of one frame (steps 1–3 above). With `tracked` (the frame's tracked
    /// surface, on the scene's grid), step 1 takes it where the liquid is resolved (blend()).
    LiquidSurface(const Particles& p, const Scene& scene, int frame, const TrackedSurface* tracked = nullptr);
    ~LiquidSurface();
    LiquidSurface(const LiquidSurface&) = delete;
    LiquidSurface& operator=(const LiquidSurface&) = delete;

    /// Step 4.
    SurfaceMesh mesh() const;
    /// φ at a world point (trilinear; the band's half-width outside the narrow band).
    double phi(const std::array<double, 3>& x) const;
    double voxel_size() const;
    /// Writes `path` (via path.tmp and a rename) with the grid "surface" and, given a velocity,
    /// the grid "v". Throws std::runtime_error on a write failure.
    /// With `color`, also a vec3s grid "color" of the liquid's colour (r, g, b in [0, 1]).
    /// With `pressure`, a float grid "p" (Pa, cell centres, its active cells).
    /// With `tracked`, a float grid "surface_tracked" (m, cell centres, its band active).
    void write_vdb(const std::string& path, const CellVelocity* velocity, int frame, double time,
                   const CellVelocity* color = nullptr, const CellScalar* pressure = nullptr,
                   const TrackedSurface* tracked = nullptr) const;

  private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

/// The `v` grid of a .vdb written by write_vdb, if the file has one that matches `grid`.
/// Used by `flipsim mesh`, which keeps the simulation's velocity when it rebuilds a VDB.
bool read_vdb_velocity(const std::string& path, const GridSpec& grid, CellVelocity& out);
/// The `p` grid of such a .vdb, the same way (what `flipsim mesh` keeps of the pressure).
bool read_vdb_pressure(const std::string& path, const GridSpec& grid, CellScalar& out);

/// The `surface_tracked` grid of such a .vdb (or of one write_tracked_vdb wrote): what
/// `flipsim mesh` needs of the solver to rebuild the surface the run wrote.
bool read_vdb_tracked(const std::string& path, const GridSpec& grid, TrackedSurface& out);
/// The `surface` grid of such a .vdb sampled (trilinear) at `grid`'s cell centres, every cell
/// (the background ± by side beyond its band): the level set on the simulation's cells when
/// the file has no surface_tracked.
bool read_vdb_surface_at_cells(const std::string& path, const GridSpec& grid, CellScalar& out);
/// A .vdb holding only the grid "surface_tracked" (atomically; runs without output.vdb keep it
/// beside the mesh). Throws WriteError.
void write_tracked_vdb(const std::string& path, const TrackedSurface& tracked, int frame, double time);

/// Grid names, class, voxel size and voxel counts of a .vdb (for tests and tools).
struct VdbGridInfo {
    std::string name, grid_class, value_type;
    double voxel_size = 0;
    std::array<double, 3> origin{};  ///< world position of voxel (0,0,0)'s centre
    size_t active_voxels = 0;
};
std::vector<VdbGridInfo> inspect_vdb(const std::string& path);
/// Value of grid `name` at voxel (i, j, k) (float grids: x only).
std::array<float, 3> vdb_value(const std::string& path, const std::string& name, int i, int j, int k);

}  // namespace flipsim::surface
