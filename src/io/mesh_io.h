/// @file io/mesh_io.h
/// Triangle mesh files: Wavefront OBJ, PLY (ascii, binary little- and big-endian) and STL
/// (ascii and binary), chosen by the file extension. Polygons are fanned into triangles.
/// Every problem is an InputError naming the file and, for text formats, the line:
/// unreadable file, parse errors, indices out of range, NaN/Inf coordinates, no triangles.
/// These readers are hand-written (each well under 150 lines) because the only OBJ library in
/// Debian (tinyobjloader) accepts out-of-range indices with a warning and gives no line for bad
/// coordinates, and Debian has no small PLY library.
#pragma once
#include <string>
#include <vector>

#include "flipsim/geometry/mesh.h"

namespace flipsim::io {

TriangleMesh read_mesh(const std::string& path);
/// The same for a file's bytes already in memory; `path` gives the format and names the file
/// in messages.
TriangleMesh parse_mesh(const std::string& path, const std::string& bytes);

/// Human-readable warnings for a mesh that loads but is degenerate, open or non-manifold.
std::vector<std::string> mesh_warnings(const std::string& path, const MeshReport& r);

}  // namespace flipsim::io
