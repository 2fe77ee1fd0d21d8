/// @file surface/particle_vdb.h
/// Particle caches as OpenVDB Points (output.particle_format "vdb"), which Houdini, Blender's
/// OpenVDB tools and OpenVDB's own readers load: one points grid "particles" on the
/// simulation's cells (voxel size dx, voxel centres at the cell centres), its attributes
///   P       position, 16-bit fixed point within the voxel (error at most dx / 2¹⁷)
///   v       velocity, m/s: float, or half with output.particle_velocity "half"
///   affine  APIC's velocity gradient (Mat3s, [a][d] = ∂u_a/∂x_d, 1/s), with "affine" asked for
///   age (float, s), source (int32), id (int64), Cd (Vec3f colour in [0, 1]), as asked for,
/// Blosc-compressed (zip where OpenVDB was built without Blosc), file metadata "frame" and
/// "time". Points are stored voxel by voxel: the order differs from the simulation's, so what
/// the run meshes and draws is the file's particles (write_particles_vdb returns them), and
/// `flipsim mesh` / `flipsim render` reading the file get the same bytes.
#pragma once
#include <string>

#include "flipsim/grid/grid_spec.h"
#include "flipsim/particles/particles.h"
#include "flipsim/sim/scene.h"

namespace flipsim::surface {

/// Writes `path` atomically (path.tmp and a rename; WriteError on failure) and returns the
/// particles as a reader of the file gets them: positions decoded, in the file's order, the
/// channels `affine` and `attributes` (ParticleAttribute bits) carried.
Particles write_particles_vdb(const std::string& path, const Particles& p, const GridSpec& grid, bool half_velocity, bool affine,
                              uint32_t attributes, int frame, double time);

/// Reads a file written by write_particles_vdb; InputError naming the file on anything else.
Particles read_particles_vdb(const std::string& path);

/// The particle frame `frame` of a run folder in the run's format (io::particle_frame_name);
/// InputError naming the file when it is missing or broken.
Particles read_particle_frame(const std::string& out_dir, int frame, ParticleFormat format);

}  // namespace flipsim::surface
