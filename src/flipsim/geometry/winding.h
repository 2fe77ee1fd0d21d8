/// @file geometry/winding.h
/// Fast generalized winding number (Barill, Dickson, Schmidt, Levin & Jacobson 2018, "Fast
/// winding numbers for soups and clouds"): a bounding-volume hierarchy over the triangles, each
/// node holding the dipole expansion of its triangles about their area-weighted centre. A query
/// sums the solid angles of the triangles near it exactly (mesh.h's winding_number) and takes a
/// node whose triangles all lie within a ball of radius r as its expansion once the query is
/// more than β·r from its centre. The expansion keeps the dipole term and its first two corrections
/// and the next (Barill et al.'s orders 1, 2 and 3), so the cost per query falls from O(triangles) to about
/// O(log triangles) with the same inside/outside answer: open, self-intersecting and
/// non-manifold meshes included, as the winding number is defined for any triangle soup.
#pragma once
#include <vector>

#include "flipsim/geometry/mesh.h"

namespace flipsim {

class FastWindingNumber {
public:
    /// Builds the hierarchy (the mesh must outlive the object). beta is the accuracy control,
    /// the error falling about as beta⁻⁴: a sphere of 20,480 triangles gives at most 5e-3 of a
    /// full turn at beta 2, 7e-4 at 3 (the default) and 1e-5 at 8.
    explicit FastWindingNumber(const TriangleMesh& mesh, double beta = 3.0);
    /// The winding number at p (≈1 inside a closed mesh, ≈0 outside). Deterministic: the
    /// traversal and the summation order depend on p and the mesh only.
    double operator()(const Vec3d& p) const;

private:
    struct Node {
        Vec3d center;   ///< area-weighted centroid of the node's triangles
        double radius2; ///< squared radius about center of a ball holding every corner
        Vec3d normal;   ///< Σ area · unit normal of its triangles
        float m[9];     ///< first moment: Σ_t ∫ (x − center)_a n_b dA, row-major [a][b]
        float q[18];    ///< second moment: Σ_t ∫ (x − center)_a (x − center)_b n_c dA, [ab][c] over the 6 pairs a ≤ b
        int first = 0, count = 0;  ///< its triangles, order_[first, first + count)
        int child = -1;            ///< first of two children (adjacent), -1 for a leaf
    };
    void build(int id, int first, int count);
    double exact(const Node& n, const Vec3d& p) const;
    double far_field(const Node& n, const Vec3d& r, double d2) const;

    const TriangleMesh& mesh_;
    double beta2_;
    std::vector<int> order_;        ///< triangle indices, grouped by leaf
    std::vector<Vec3d> centroid_;   ///< per triangle
    std::vector<Vec3d> area_normal_;///< per triangle: area · unit normal
    std::vector<Node> nodes_;
};

}  // namespace flipsim
