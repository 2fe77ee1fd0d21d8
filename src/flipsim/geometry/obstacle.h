/// @file geometry/obstacle.h
/// Obstacles: a shape with a prescribed rigid motion, and their union evaluated over one
/// substep. A motion maps the shape's reference placement (as given in the scene, t = 0) to the
/// world at time t:  x_world = pivot + d(t) + R(t)·(x_ref - pivot).
///   static     d = 0, R = I
///   constant   d = velocity·t, R = rotation by angular_velocity·t (degrees/s about `pivot`)
///   keyframes  d and the Euler angles interpolated linearly between keys, held outside them
///   rigid      moved by gravity and the liquid (geometry/rigid_body.h): from its state at t0
///              it goes on with its velocities, x_world = x + v (t − t0) + R(w (t − t0)) R(q)
///              (x_ref − c), c its centre of mass at t = 0 (the pivot)
#pragma once
#include <vector>

#include "flipsim/geometry/rigid_body.h"
#include "flipsim/geometry/shapes.h"

namespace flipsim {

struct Keyframe {
    double time = 0;
    Vec3d translate;
    Vec3d rotate_degrees;
};

enum class MotionKind { Static, Constant, Keyframes, Rigid };

struct Motion {
    MotionKind kind = MotionKind::Static;
    Vec3d velocity;                  ///< m/s (constant)
    Vec3d angular_velocity_degrees;  ///< degrees/s about the pivot (constant)
    std::vector<Keyframe> keys;      ///< ascending times (keyframes)
    RigidBodySpec rigid;             ///< rigid: what the scene gives
    RigidBodyState body;             ///< rigid: where it is (the simulation updates it)

    RigidTransform at(double t, const Vec3d& pivot) const;
    /// Keyframes: the translation and Euler angles at time t, linear between keys and held
    /// before the first and after the last (at() places the obstacle from them).
    Keyframe key_at(double t) const;
};

struct Obstacle {
    Shape shape;
    Motion motion;
    Vec3d pivot;  ///< rotation centre (the shape's centre unless the scene gives one; a rigid body's centre of mass)
    double friction = 0;  ///< of the liquid on it, [0, 1] (stages/friction.h)
    bool rigid() const { return motion.kind == MotionKind::Rigid; }
    bool deforming() const { return shape.sequence != nullptr; }
    bool moves() const { return motion.kind != MotionKind::Static || deforming(); }
};

/// The obstacles placed over one substep [t0, t0 + dt]: transforms at kSamples + 1 evenly
/// spaced times, so the sweep against tunnelling and the boundary conditions agree on where
/// each solid is.
class SolidStep {
  public:
    static constexpr int kSamples = 8;

    SolidStep() = default;
    SolidStep(const std::vector<Obstacle>& obstacles, double t0, double dt);

    bool empty() const { return placed_.empty(); }

    /// Union SDF at sub-time s (0 = t0, kSamples = t0 + dt). Infinite with no obstacle.
    double phi(const Vec3d& p, int s = kSamples) const;
    /// Outward unit normal of the nearest obstacle at sub-time s (central differences, step h).
    Vec3d normal(const Vec3d& p, double h, int s = kSamples) const;
    /// Velocity over the substep of the material point of the nearest obstacle at p (at s = 0).
    Vec3d velocity(const Vec3d& p) const;
    /// Where the solid carries a point that is at p at sub-time s, by the end of the step.
    Vec3d carry_to_end(const Vec3d& p, int s) const;
    /// False when no obstacle's bounds over the whole step come within `margin` of [lo, hi].
    bool may_touch(const Vec3d& lo, const Vec3d& hi, double margin) const;
    /// Largest speed of any point of any obstacle's bounds over the step.
    double max_speed() const { return max_speed_; }
    /// The index of the obstacle nearest to p (smallest SDF) at sub-time s; -1 with none.
    int nearest_index(const Vec3d& p, int s = kSamples) const { return nearest(p, s); }
    /// Obstacle i's SDF at sub-time s.
    double phi_of(size_t i, const Vec3d& p, int s = kSamples) const { return phi_of(placed_[i], p, s); }
    size_t size() const { return placed_.size(); }
    /// Obstacle i's world bounds over the whole step.
    void bounds(size_t i, Vec3d& lo, Vec3d& hi) const {
        lo = placed_[i].lo;
        hi = placed_[i].hi;
    }
    double dt() const { return dt_; }
    const Obstacle& obstacle(size_t i) const { return *placed_[i].obstacle; }
    bool any_deforming() const;

  private:
    struct Placed {
        const Obstacle* obstacle;
        bool moving;
        RigidTransform at[kSamples + 1];
        Vec3d lo, hi;  ///< world bounds over the step
    };
    double phi_of(const Placed& o, const Vec3d& p, int s) const;
    Vec3d deforming_velocity(const Placed& o, const Vec3d& p) const;
    int nearest(const Vec3d& p, int s) const;

    std::vector<Placed> placed_;
    double t0_ = 0, dt_ = 0, max_speed_ = 0;
};

/// True when some obstacle has a motion (so the solid grid must be rebuilt every substep).
bool any_moving(const std::vector<Obstacle>& obstacles);

/// Largest obstacle speed at time t (over [t, t + h]), for the substep size.
double max_obstacle_speed(const std::vector<Obstacle>& obstacles, double t, double h);

}  // namespace flipsim
