/// @file surface/frame_outputs.h
/// One frame's surface outputs, the same for `flipsim run` and `flipsim mesh`:
/// surface/frame_NNNN.{ply,obj} and vdb/frame_NNNN.vdb, each written atomically.
#pragma once
#include <memory>
#include <string>

#include "flipsim/grid/mac_grid.h"
#include "surface/surface.h"

namespace flipsim::surface {

std::string surface_frame_name(int frame, MeshFormat format);  ///< "surface/frame_0012.ply"
std::string vdb_frame_name(int frame);                          ///< "vdb/frame_0012.vdb"

/// Writes what scene.output asks for (surface mesh if output.surface.enabled, VDB if
/// output.vdb, vtk/surface_NNNN.vtp with the mesh if output.vtk) into out_dir, whose surface/,
/// vdb/ and vtk/ folders must exist. `velocity` may be null (the VDB then has no "v" grid).
/// Particles with the colour attribute colour the mesh's vertices (surface_colors) and give
/// the VDB a "color" grid. Throws std::runtime_error on a write failure. Returns the mesh it
/// wrote (empty when output.surface.enabled is false), for the preview.
/// With output.vdb_pressure the VDB also gets the grid "p" from `pressure` (empty without one:
/// frame 0 has had no projection).
/// With `tracked` (the solver's tracked surface, tracked_surface()), the surface takes it where
/// the liquid is resolved (surface.h), and the VDB holds it as "surface_tracked"; without
/// output.vdb it goes to surface/frame_NNNN.tracked.vdb, so `flipsim mesh` finds it either way.
SurfaceMesh write_surface_frame(const std::string& out_dir, const Particles& p, const Scene& scene, int frame,
                         const CellVelocity* velocity, const CellScalar* pressure = nullptr,
                         const TrackedSurface* tracked = nullptr);

std::string tracked_frame_name(int frame);  ///< "surface/frame_0012.tracked.vdb"

/// The tracked surface for the outputs: `phi` (Simulation::surface_phi, SimulationState::surface)
/// with its band (|φ| < kFar·dx) active. Null for a scene that does not track its surface
/// (solver.level_set.surface_tolerance 0: the pressure's surface is the particles' then).
std::shared_ptr<TrackedSurface> tracked_surface(const Array3<float>& phi, const Scene& scene);

/// The simulation's grid velocity averaged from faces to cell centres, active in the cells
/// with liquid_phi < dx (the liquid and the layer around it).
CellVelocity cell_velocity(const MacVelocity& u, const Array3<float>& liquid_phi, const GridSpec& g);
/// Without the simulation's grid: the particles' velocities averaged into cell centres with
/// trilinear weights, active where a particle is within a cell.
CellVelocity cell_velocity_from_particles(const Particles& p, const GridSpec& g);
/// The same for the particles' colours (each as the particle cache stores it, color_byte),
/// for the VDB's "color" grid.
CellVelocity cell_color_from_particles(const Particles& p, const GridSpec& g);
/// Each vertex's velocity: `v` trilinear at the vertex over the active cells around it (the
/// weights of the others dropped, the rest renormalised), 0 where none is active.
std::vector<std::array<float, 3>> vertex_velocities(const SurfaceMesh& m, const CellVelocity& v);
/// Each vertex's colour: the particles' colours (as the cache stores them) within `radius` of
/// it, weighted by (1 - d²/radius²)³, or the nearest cell's particles' beyond; the default
/// colour where there are none at all.
std::vector<std::array<uint8_t, 3>> surface_colors(const SurfaceMesh& m, const Particles& p, const GridSpec& g, double radius);

}  // namespace flipsim::surface
