/// @file render/camera.h
/// A pinhole camera for the previews. Without a position and target in the scene it frames
/// the whole domain from a three-quarter view: 35° round from the front, 25° above, with the
/// domain's eight corners inside the image and a margin.
#pragma once
#include "flipsim/core/types.h"
#include "flipsim/sim/scene.h"

namespace flipsim::render {

struct Camera {
    Vec3d position, target;
    Vec3d forward, right, up;  ///< orthonormal; up is against gravity (or +y without gravity)
    double fov_degrees = 40;
    int width = 640, height = 360;

    /// From output.preview's camera keys and the domain (the automatic view where unset).
    static Camera for_scene(const Scene& scene);
    /// Unit direction of the ray through image point (px, py): px in [0, width), py in
    /// [0, height) from the top, pixel centres at +0.5. It is unit(corner + px·step_x + py·step_y)
    /// with the vectors of image_plane, which the renderer uses in float.
    Vec3d ray_direction(double px, double py) const;
    void image_plane(Vec3d& corner, Vec3d& step_x, Vec3d& step_y) const;
    /// Image point of a world point in front of the camera; false behind it.
    bool project(const Vec3d& p, double& px, double& py) const;
};

/// The direction "up" for a scene: against gravity, or +y when gravity is zero.
Vec3d scene_up(const Scene& scene);
/// Two unit horizontal directions (perpendicular to up and to each other): the domain's axis
/// closest to horizontal first, so the automatic view and the sun agree for any gravity.
void horizontal_axes(const Vec3d& up, Vec3d& a, Vec3d& b);

}  // namespace flipsim::render
