/// @file surface/mesh_file.h
/// Surface meshes as files: binary little-endian PLY (vertex x y z nx ny nz, then vx vy vz when
/// the mesh has velocities, as float; uchar red green blue with colours; faces as
/// `list uchar int vertex_indices` triangles) or Wavefront OBJ (v, vn, f a//a b//b c//c; no
/// velocities: OBJ has no place for them).
/// The bytes depend only on the mesh, so a re-mesh of the same input gives the same file.
#pragma once
#include <istream>
#include <string>

#include "surface/surface.h"

namespace flipsim::surface {

std::string encode_mesh_ply(const SurfaceMesh& m, const std::string& comment = "");
std::string encode_mesh_obj(const SurfaceMesh& m, const std::string& comment = "");
/// The same bytes written to `path` as they are encoded, in pieces of about 1 MiB (atomically:
/// io::AtomicFile), so the run never holds a whole encoded mesh; throws WriteError.
void write_mesh_file(const std::string& path, const SurfaceMesh& m, MeshFormat format, const std::string& comment = "");
/// Reads a PLY written by encode_mesh_ply (tests and tools); throws InputError on anything else.
SurfaceMesh read_mesh_ply(const std::string& path);
/// Reads an OBJ written by encode_mesh_obj (v, vn, f a//a b//b c//c), giving back the exact
/// floats (they are written in shortest round-trip form); throws InputError naming the line.
SurfaceMesh read_mesh_obj(const std::string& path);
/// The same from a seekable stream; `path` names it in messages.
SurfaceMesh read_mesh_ply(std::istream& in, const std::string& path);
SurfaceMesh read_mesh_obj(std::istream& in, const std::string& path);

}  // namespace flipsim::surface
