/// @file io/vtk.h
/// ParaView's own formats (output.vtk): VTK XML PolyData (.vtp) a frame and a ParaView data
/// collection (.pvd) listing the frames with their times, so ParaView opens a run as a time
/// series with every array (its PLY reader drops vx vy vz). Little-endian, uncompressed binary
/// data appended after the XML ("raw" encoding, UInt64 block headers), as VTK writes it:
///   vtk/particles_NNNN.vtp  the particle frame's particles in the same order: a vertex each,
///                           point arrays velocity (Float32, 3), and the attributes written to
///                           the PLY: age (Float32), source (Int32), id (UInt32), color (UInt8, 3)
///   vtk/surface_NNNN.vtp    the surface mesh: triangles, point arrays Normals (Float32, 3)
///                           and, with colours, color (UInt8, 3)
///   vtk/particles.pvd, vtk/surface.pvd   frames 0 .. N at times k / fps
#pragma once
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "flipsim/particles/particles.h"

namespace flipsim::io {

/// The .vtp bytes of the particles, with the attributes in `attributes` (ParticleAttribute bits).
std::string encode_particles_vtp(const Particles& p, uint32_t attributes);

/// The .vtp bytes of a triangle mesh (`colors` and `velocities` empty or one per vertex; the
/// velocities as the point array "velocity").
std::string encode_mesh_vtp(const std::vector<std::array<float, 3>>& positions, const std::vector<std::array<float, 3>>& normals,
                            const std::vector<std::array<uint32_t, 3>>& triangles,
                            const std::vector<std::array<uint8_t, 3>>& colors,
                            const std::vector<std::array<float, 3>>& velocities = {});

/// The .pvd bytes listing `<prefix>_NNNN.vtp` for frames 0 .. last at times k / fps.
std::string encode_pvd(const std::string& prefix, int last, double fps);

/// "vtk/particles_0012.vtp", "vtk/surface_0012.vtp"
std::string vtk_frame_name(const std::string& prefix, int frame);

}  // namespace flipsim::io
