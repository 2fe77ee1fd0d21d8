/// @file whitewater/whitewater.h
/// Whitewater: diffuse particles of spray, foam and bubbles (Ihmsen, Akinci, Akinci & Teschner
/// 2012, "Unified spray, foam and bubbles for particle-based fluids"), made after the fact from
/// what the run wrote each frame: the liquid's velocity and its surface on the simulation's
/// cells. Between two frames the two frames' fields are interpolated linearly in time and the
/// diffuse particles step at their own fixed time step (settings.time_step), so they depend on
/// the frame rate only through that interpolation.
///
/// Each step:
///  1. Emission, per cell within 1.5 cells of the surface (Ihmsen §4 on the grid instead of
///     per particle): the potentials Φ_ta of trapped air (the vorticity |∇×u|), Φ_wc of wave
///     crests (the surface's curvature κ = ∇·n where it is convex and moves outward,
///     n̂·û ≥ 0.6) and Φ_k of kinetic energy (|u|²/2), each clamped to [0, 1] between its min and
///     max, give n = Φ_k (k_ta Φ_ta + k_wc Φ_wc) Δt new particles (the fraction by a hash of the
///     cell, step and frame), at random points of the cell inside the liquid moved ahead along
///     the flow by up to a step's travel (Ihmsen's cylinder), with the liquid's velocity.
///  2. Classification by the surface's level set φ at the particle: bubble below one cell
///     (φ < −dx); foam turns to spray half a cell above the surface (φ > dx/2) and spray back to
///     foam when it lands (φ ≤ 0), so foam the interpolated fields lift a hair does not flicker.
///  3. Motion: spray is ballistic (v += g Δt); foam moves with the liquid (v = u); bubbles rise
///     and are dragged toward the liquid's velocity, v += −k_b g Δt + k_d (u − v) (Ihmsen eq. 9).
///     x += v Δt.
///  4. Foam ages (life −= Δt; spray and bubbles keep theirs, as in Ihmsen); a particle is
///     removed when its life is spent, when it leaves the domain or enters an obstacle.
/// No emission beyond settings.max_particles. Everything is a function of the fields and the
/// particles in their order, so the same inputs give the same particles at any thread count.
#pragma once
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "flipsim/sim/scene.h"

namespace flipsim::whitewater {

enum Type : uint8_t { kSpray = 0, kFoam = 1, kBubble = 2 };

/// The diffuse particles, one channel per property (the PLY's order).
struct Diffuse {
    std::vector<float> x, y, z, vx, vy, vz, life;
    std::vector<uint8_t> type;
    size_t size() const { return x.size(); }
    void push(const std::array<float, 3>& p, const std::array<float, 3>& v, Type t, float l);
};

/// One frame's liquid on the simulation's cells: its velocity (m/s, cell centres; `active`
/// where the VDB holds it: the liquid and a layer around it) and its surface's level set
/// (m, negative in the liquid; ±3 dx far from the surface).
struct Fields {
    GridSpec grid;
    std::vector<std::array<float, 3>> v;
    std::vector<uint8_t> active;
    std::vector<float> phi;
};

struct Counts {
    size_t spray = 0, foam = 0, bubbles = 0;
};
Counts count(const Diffuse& d);

/// Steps `d` from frame `frame` − 1 (fields a, time t0) to frame `frame` (fields b, t1).
void advance(const Scene& scene, const Fields& a, const Fields& b, double t0, double t1, int frame, Diffuse& d);

}  // namespace flipsim::whitewater
