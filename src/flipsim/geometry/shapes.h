/// @file geometry/shapes.h
/// Shapes for liquid sources and obstacles: analytic primitives (box, sphere, cylinder, plane)
/// and meshes (through their signed distance grid, mesh_sdf.h).
/// Signed distance convention: negative inside, positive outside. A plane's inside is the side
/// its normal points away from (a floor with normal +y is solid below).
#pragma once
#include <cmath>
#include <memory>
#include <string>

#include "flipsim/core/types.h"
#include "flipsim/geometry/mesh_sdf.h"
#include "flipsim/geometry/mesh_sequence.h"
#include "flipsim/geometry/transform.h"

namespace flipsim {

enum class ShapeKind { Box, Sphere, Cylinder, Plane, Mesh, Ellipsoid };

/// Where a mesh shape came from, kept so the resolved scene can be written back.
struct MeshPlacement {
    std::string path;            ///< absolute path of the mesh file
    Vec3d scale{1, 1, 1};
    Vec3d rotate_degrees;        ///< applied after scaling, about the mesh's own origin
    Vec3d translate;
};

struct Shape {
    ShapeKind kind = ShapeKind::Box;
    Vec3d min, max;              ///< box corners (before rotation)
    Vec3d center;                ///< sphere / cylinder centre
    double radius = 0;           ///< sphere / cylinder radius
    Vec3d radii;                 ///< ellipsoid semi-axes (before rotation)
    double height = 0;           ///< cylinder length along its axis
    int axis = 1;                ///< cylinder axis before rotation: 0 x, 1 y, 2 z
    Vec3d point, normal;         ///< plane through `point`; solid on the -normal side
    Vec3d rotate_degrees;        ///< box / cylinder rotation about its centre
    Mat3 rotation;               ///< rotation_xyz_degrees(rotate_degrees)
    bool rotated = false;
    std::shared_ptr<const SdfGrid> mesh;  ///< mesh kind: its SDF, already placed in the world (a sequence's frame 0)
    std::shared_ptr<const MeshSequence> sequence;  ///< a deforming mesh's frames (geometry/mesh_sequence.h), else null
    MeshPlacement placement;

    static Shape box(Vec3d lo, Vec3d hi) { Shape s; s.kind = ShapeKind::Box; s.min = lo; s.max = hi; s.center = (lo + hi) * 0.5; return s; }
    static Shape sphere(Vec3d c, double r) { Shape s; s.kind = ShapeKind::Sphere; s.center = c; s.radius = r; return s; }
    static Shape ellipsoid(Vec3d c, Vec3d r) { Shape s; s.kind = ShapeKind::Ellipsoid; s.center = c; s.radii = r; return s; }
    static Shape cylinder(Vec3d c, double r, double h, int axis) {
        Shape s; s.kind = ShapeKind::Cylinder; s.center = c; s.radius = r; s.height = h; s.axis = axis; return s;
    }
    /// A normal of unit length within round-off is kept as it is, so that a resolved scene
    /// read back (scene.json, a resume) gives the same bits (normalizing again would not).
    static Shape plane(Vec3d p, Vec3d n) {
        Shape s; s.kind = ShapeKind::Plane; s.point = p;
        const double l = length(n);
        s.normal = std::abs(l - 1.0) < 1e-12 ? n : n / l;
        return s;
    }
    static Shape from_mesh(std::shared_ptr<const SdfGrid> sdf, MeshPlacement where) {
        Shape s; s.kind = ShapeKind::Mesh; s.mesh = std::move(sdf); s.placement = std::move(where); return s;
    }
    /// Rotates a box, cylinder or ellipsoid about its centre (Euler degrees, transform.h).
    void set_rotation(const Vec3d& degrees) {
        rotate_degrees = degrees;
        rotation = rotation_xyz_degrees(degrees);
        rotated = !rotation.is_identity();
    }

    /// Signed distance to the surface, < 0 inside. Exact for sphere, plane, box and cylinder;
    /// for an ellipsoid k₀(k₀ − 1)/k₁ (k₀ = |d/r|, k₁ = |d/r²|), exact on the surface and within
    /// the axis ratio of the distance near it; trilinear in the mesh's SDF grid for meshes.
    double sdf(const Vec3d& p) const;
    bool contains(const Vec3d& p) const;
    /// Axis-aligned world bounds (infinite for a plane).
    void bounds(Vec3d& lo, Vec3d& hi) const;
};

}  // namespace flipsim
