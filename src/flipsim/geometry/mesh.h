/// @file geometry/mesh.h
/// Triangle meshes as plain data (the readers live in src/io/mesh_io.*), their topology check,
/// and the two queries the signed distance field needs: closest distance to a triangle and the
/// generalized winding number (Jacobson, Kavan & Sorkine-Hornung 2013), which tells inside
/// (≈1) from outside (≈0) even when the mesh has small holes or non-manifold edges.
#pragma once
#include <array>
#include <cstdint>
#include <vector>

#include "flipsim/core/types.h"
#include "flipsim/geometry/transform.h"

namespace flipsim {

struct TriangleMesh {
    std::vector<Vec3d> vertices;
    std::vector<std::array<uint32_t, 3>> triangles;
};

struct MeshReport {
    size_t degenerate_triangles = 0;  ///< zero area (repeated or collinear corners)
    size_t boundary_edges = 0;        ///< edges used by one triangle: the mesh is open
    size_t nonmanifold_edges = 0;     ///< edges used by three or more triangles
};

MeshReport inspect_mesh(const TriangleMesh& m);

/// x -> R·(scale ⊙ x) + translate, for every vertex. A mirroring scale (odd number of negative
/// factors) flips the triangles' winding back so the outside stays outside.
void transform_mesh(TriangleMesh& m, const Vec3d& scale, const Mat3& R, const Vec3d& translate);

/// Axis-aligned bounds of the vertices.
void mesh_bounds(const TriangleMesh& m, Vec3d& lo, Vec3d& hi);

/// Distance from p to the triangle (a, b, c).
double point_triangle_distance(const Vec3d& p, const Vec3d& a, const Vec3d& b, const Vec3d& c);

/// Generalized winding number of the mesh at p: Σ solid angles / 4π (Van Oosterom & Strackee).
double winding_number(const TriangleMesh& m, const Vec3d& p);

}  // namespace flipsim
