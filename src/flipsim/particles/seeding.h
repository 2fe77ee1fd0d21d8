/// @file particles/seeding.h
/// Fills liquid sources with jittered particles. Each cell is split into s³ sub-cells
/// (s = cbrt(particles_per_cell) when that is an integer) with one particle jittered inside each;
/// otherwise particles are uniform random in the cell. The random numbers come from a counter
/// hash of (seed, cell, particle), so seeding is reproducible and independent of thread count.
#pragma once
#include <cstdint>
#include <optional>
#include <vector>

#include "flipsim/geometry/obstacle.h"
#include "flipsim/grid/array3.h"
#include "flipsim/grid/grid_spec.h"
#include "flipsim/particles/particles.h"

namespace flipsim {

struct LiquidSource {
    Shape shape;
    Vec3d velocity;
    /// A rigid rotation added to `velocity` (rad/s) about `center`, or unset about the shape's
    /// centre (box and sphere centre, a mesh's bounding-box centre, a plane's point).
    Vec3d angular_velocity{};
    std::optional<Vec3d> center{};
    std::optional<Vec3d> color{};  ///< [0, 1]³; unset: kDefaultColor
    double viscosity = 0;          ///< dynamic viscosity, Pa·s (stages/viscosity.h); 0: inviscid

    Vec3d rotation_center() const {
        return center ? *center : (shape.kind == ShapeKind::Plane ? shape.point : shape.center);
    }
    /// velocity + ω × (p - centre): the velocity a particle seeded at p starts with.
    Vec3d velocity_at(const Vec3d& p) const { return velocity + cross(angular_velocity, p - rotation_center()); }
    /// ∇u of velocity_at, row-major (g[3a + d] = ∂u_a/∂x_d).
    void velocity_gradient(float g[9]) const {
        const Vec3d& w = angular_velocity;
        const double m[9] = {0, -w.z, w.y, w.z, 0, -w.x, -w.y, w.x, 0};
        for (int c = 0; c < 9; ++c) g[c] = float(m[c]);
    }
};

struct SeedParams {
    int particles_per_cell = 8;
    uint64_t seed = 1;
    double jitter = 1.0;  ///< 0 = sub-cell centres, 1 = anywhere in the sub-cell
    /// Give the particles APIC's affine channels, holding their source's velocity gradient
    /// (that of the rigid rotation ω × r: ∂u_a/∂x_d = ε_abd ω_b; 0 without one).
    bool affine = false;
    /// ParticleAttribute bits to give the particles: age 0, source = the liquid's index, its
    /// colour (ids are the simulation's to number).
    uint32_t attributes = 0;
    /// Cells to leave without particles: those whose `skip` byte has a bit of `skip_bits`
    /// (the narrow band's deep cells, kBandDeep). The other cells' particles are the same.
    const Array3<uint8_t>* skip = nullptr;
    uint8_t skip_bits = 0xff;
};

/// The colour of liquid that does not give one: a water blue.
inline constexpr double kDefaultColor[3] = {0.1, 0.45, 0.8};

/// Channel c (0 red, 1 green, 2 blue) of the colour a liquid gives its particles.
inline float liquid_color(const LiquidSource& l, int c) { return float(l.color ? (*l.color)[c] : kDefaultColor[c]); }

/// The liquid a point belongs to: the first of `liquids` (in list order) whose shape holds it,
/// as seeding gives a particle there its velocity and source; null where none does.
inline const LiquidSource* liquid_at(const std::vector<LiquidSource>& liquids, const Vec3d& p) {
    for (const LiquidSource& l : liquids)
        if (l.shape.contains(p)) return &l;
    return nullptr;
}

/// Particles inside the union of the sources and outside every obstacle (`solids`, if given,
/// at its first sub-time); a particle takes the velocity of the first source (in list order)
/// that contains it.
Particles seed_liquids(const std::vector<LiquidSource>& sources, const GridSpec& g,
                       const SeedParams& params, const SolidStep* solids = nullptr);

/// How many particles seed_liquids would make, without storing them (for memory estimates).
size_t count_seeded(const std::vector<LiquidSource>& sources, const GridSpec& g, const SeedParams& params,
                    const SolidStep* solids = nullptr);

/// Sub-cells per axis of the stratified seeding rule: s when particles_per_cell = s³, else 0
/// (particles uniform in the cell).
int seed_strata(int particles_per_cell);

/// The q-th seeding candidate of cell (i, j, k) by the rule above (q < particles_per_cell), its
/// jitter drawn from `seed` (params.seed for the initial liquid; sources mix in the substep).
Vec3d seed_candidate(const GridSpec& g, int i, int j, int k, int q, const SeedParams& params, uint64_t seed);

/// The splitmix64 finaliser: a 64-bit mix of a counter.
uint64_t hash_mix(uint64_t z);

/// Uniform double in [0,1) from a counter (splitmix64 finaliser).
double hash_uniform(uint64_t seed, uint64_t a, uint64_t b);

}  // namespace flipsim
