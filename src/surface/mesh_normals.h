/// @file surface/mesh_normals.h
/// Mesh measures for the surface: vertex normals and enclosed volume. Plain C++, no OpenVDB.
#pragma once
#include "surface/surface.h"

namespace flipsim::surface {

/// Area-weighted vertex normals from the triangles (the cross products' sum, in triangle order).
void compute_normals(SurfaceMesh& m);

/// Volume enclosed by the mesh (divergence theorem; positive for outward triangles).
double mesh_volume(const SurfaceMesh& m);

}  // namespace flipsim::surface
