/// @file geometry/mesh_sequence.h
/// A deforming mesh obstacle: one mesh per output frame (`"path": "meshes/blob_{frame:04d}.obj"`),
/// all of one topology, placed like any mesh. Between frames t_k = k/fps and t_{k+1} the
/// obstacle's signed distance is the blend (1 − a) φ_k + a φ_{k+1} of the two frames' distance
/// grids (a = t·fps − k), and its surface moves along its normal at −∂φ/∂t = −(φ_{k+1} − φ_k)·fps,
/// the velocity the liquid sees at the cut faces (free slip: only the normal part counts). The
/// vertices are blended likewise (the preview). Past the last frame it holds still.
#pragma once
#include <array>
#include <memory>
#include <vector>

#include "flipsim/geometry/mesh_sdf.h"

namespace flipsim {

struct MeshSequence {
    double fps = 30;
    std::vector<std::shared_ptr<const SdfGrid>> sdf;  ///< per frame, at the scene's cell size
    std::vector<std::vector<Vec3d>> vertices;         ///< per frame, placed in the world
    std::vector<std::array<uint32_t, 3>> triangles;   ///< shared by all frames
    Vec3d lo, hi;                                     ///< bounds over all frames
    double max_speed = 0;                             ///< fastest vertex between two frames (m/s)

    /// The frame k and blend a of time t (k + 1 valid when a > 0).
    void frame_at(double t, size_t& k, double& a) const;
    double phi(const Vec3d& p, double t) const;
    /// ∂φ/∂t at p over the frame interval holding t (0 past the last frame).
    double dphi_dt(const Vec3d& p, double t) const;
    /// The surface's velocity at p: −∂φ/∂t along the blended SDF's gradient (normal only).
    Vec3d surface_velocity(const Vec3d& p, double t) const;
    std::vector<Vec3d> vertices_at(double t) const;
};

}  // namespace flipsim
