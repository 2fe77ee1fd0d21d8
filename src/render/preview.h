/// @file render/preview.h
/// Preview images of a frame, ray traced with Embree 3 (docs/architecture.md §4: presentation side, never
/// in the solver core). What it draws:
///  - the liquid's surface mesh as water: Fresnel-weighted (Schlick, n = 1.33) reflection of
///    the sky and the scene, refraction through the liquid with Beer–Lambert absorption by the
///    distance travelled inside, and the light reaching the floor under it dimmed the same way;
///  - or, without a surface, the particles as small spheres coloured by speed (blue at rest,
///    red at the free-fall speed from the domain's height, sqrt(2 g H));
///  - the obstacles at the frame's time, the tank's floor (a checker of 8 × 8 tiles) and the
///    walls whose inside faces the camera, a ground plane and a sky;
///  - soft shadows from a sun of 4° radius, sampled once per ray.
/// Each pixel's samples come from a hash of (pixel, sample), so the image is the same at any
/// thread count and in any tile order.
#pragma once
#include <memory>

#include "flipsim/particles/particles.h"
#include "flipsim/sim/scene.h"
#include "flipsim/sim/simulation.h"
#include "render/camera.h"
#include "render/image.h"
#include "surface/surface.h"

namespace flipsim::render {

/// What one frame shows besides the tank and the obstacles: a surface mesh or particles.
struct PreviewContent {
    const surface::SurfaceMesh* liquid = nullptr;
    const Particles* particles = nullptr;  ///< drawn only when there is no liquid mesh
    /// The rigid bodies where the frame has them (the state's or bodies.csv's rows); without
    /// them a body is drawn where it started.
    const std::vector<BodyRow>* bodies = nullptr;
    /// Whitewater (whitewater/frame_NNNN.ply): positions and types (0 spray, 1 foam, 2 bubble),
    /// drawn as small spheres: spray and foam white, bubbles faint.
    const std::vector<std::array<float, 3>>* whitewater = nullptr;
    const std::vector<uint8_t>* whitewater_type = nullptr;
};

class PreviewRenderer {
  public:
    /// Reads the obstacles' mesh files once (InputError if one is unreadable) and places the
    /// camera from scene.output.preview.
    explicit PreviewRenderer(const Scene& scene);
    ~PreviewRenderer();
    PreviewRenderer(const PreviewRenderer&) = delete;
    PreviewRenderer& operator=(const PreviewRenderer&) = delete;

    /// The image of a frame at simulated time `time` (obstacles placed at that time).
    Image render(const PreviewContent& content, double time) const;
    const Camera& camera() const;
    /// Camera rays per Embree packet: at construction the widest Embree traces natively on this
    /// processor (16 with AVX-512, 8 with AVX2, else 4), or 1 (one ray at a time). Every width
    /// gives the same hits but for ties between triangles, so tests compare them;
    /// set_packet_width refuses (std::invalid_argument) a width Embree does not trace natively.
    int packet_width() const;
    void set_packet_width(int width);

  private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

/// "preview/frame_0012.png"
std::string preview_frame_name(int frame);

}  // namespace flipsim::render
