/// @file io/ply.h
/// Particle caches as binary little-endian PLY: one vertex per particle with float properties
/// x y z vx vy vz, and with `affine` (output.particle_attributes ["affine"], APIC runs) then
/// cxx cxy cxz cyx cyy cyz czx czy czz, c_ad = ∂u_a/∂x_d in 1/s; then the attributes asked for,
/// in this order: float age (s), int source, uint id, uchar red green blue (round(255·c), the
/// vertex colours Blender and ParaView read). The reader accepts exactly what the writer
/// writes (for tests, `flipsim mesh` and `render`).
#pragma once
#include <istream>
#include <string>

#include "flipsim/particles/particles.h"

namespace flipsim::io {

/// PLY file bytes for the particles; `comment` lines go into the header.
std::string encode_particles_ply(const Particles& p, const std::string& comment = "", bool affine = false,
                                 uint32_t attributes = 0);
/// The same bytes written to `path` as they are encoded, a chunk at a time (atomically, as
/// write_file_atomic; WriteError on failure): no copy of the whole frame in memory.
void write_particles_ply(const std::string& path, const Particles& p, const std::string& comment = "", bool affine = false,
                         uint32_t attributes = 0);
/// Reads a file written by encode_particles_ply; throws InputError on anything else.
Particles read_particles_ply(const std::string& path);
/// The same from a seekable stream; `path` names it in messages.
Particles read_particles_ply(std::istream& in, const std::string& path);
/// The velocities (vx vy vz) of a file write_particles_ply wrote, into p's velocity channels,
/// read 64 Ki particles at a time (the run's frame copy gets back the velocities it left in its
/// file, runner/run.cpp); throws InputError unless the file holds p.size() particles.
void read_particle_velocities(const std::string& path, Particles& p);

}  // namespace flipsim::io
