/// @file geometry/mesh_sdf.h
/// Signed distance field of a triangle mesh sampled on a regular node grid covering the mesh's
/// bounds plus a margin. Sign convention (everywhere in flipsim): negative inside, positive
/// outside, |φ| the distance to the nearest triangle.
///
/// Distances are exact within 1.5 cells of the surface and propagated outward by fast sweeping
/// of closest-triangle indices (as in Bridson's makelevelset3), so they are exact distances to
/// some triangle everywhere. The sign comes from the generalized winding number (|w| > ½ is
/// inside): exactly at every node near the surface, and once per connected region of the nodes
/// farther away, which lie wholly on one side of the surface. Where the samples of a region
/// disagree (the mesh has a hole large enough for the region to pass through), every node of
/// that region is evaluated exactly, so broken meshes stay correct, only slower.
#pragma once
#include <vector>

#include "flipsim/geometry/mesh.h"

namespace flipsim {

struct SdfGrid {
    Vec3d origin;  ///< position of node (0,0,0)
    double dx = 1;
    Index3 n;      ///< nodes per axis
    std::vector<float> phi;

    float at(int i, int j, int k) const { return phi[flat_index(n, i, j, k)]; }
    /// Trilinear inside the grid; outside it, the value at the nearest grid point plus the
    /// distance to it (an upper bound on the true distance that keeps the sign).
    double sample(const Vec3d& p) const;
    Vec3d lo() const { return origin; }
    Vec3d hi() const { return origin + Vec3d(n.x - 1, n.y - 1, n.z - 1) * dx; }
};

/// SDF of `mesh` with node spacing dx and `padding` cells of margin around its bounds.
SdfGrid mesh_sdf(const TriangleMesh& mesh, double dx, int padding = 3);

}  // namespace flipsim
