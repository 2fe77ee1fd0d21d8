/// @file geometry/rigid_body.h
/// Dynamic rigid bodies (obstacles with `"motion": {"type": "rigid"}`): their mass properties
/// from the shape, their state (centre of mass, orientation, velocities) and the parts of their
/// motion that do not involve the liquid: gravity, the gyroscopic term, the constraints, and
/// contacts with the domain walls and with each other. The liquid acts on them through the
/// pressure solve (stages/bodies.h).
/// Units: SI. The state's angular velocity is rad/s in world axes; the scene's initial
/// angular_velocity is degrees/s, as for the other obstacle motions.
#pragma once
#include <vector>

#include "flipsim/geometry/shapes.h"

namespace flipsim {

/// Unit quaternion w + xi + yj + zk (a rotation).
struct Quat {
    double w = 1, x = 0, y = 0, z = 0;
    Quat operator*(const Quat& o) const {
        return {w * o.w - x * o.x - y * o.y - z * o.z, w * o.x + x * o.w + y * o.z - z * o.y,
                w * o.y - x * o.z + y * o.w + z * o.x, w * o.z + x * o.y - y * o.x + z * o.w};
    }
    bool operator==(const Quat&) const = default;
};
/// The rotation by |r| radians about r/|r|.
Quat quat_from_rotation_vector(const Vec3d& r);
Quat normalized(const Quat& q);
Mat3 rotation_of(const Quat& q);

/// Volume, mass, centre of mass and inertia tensor about it (world axes), of a shape as the
/// scene places it at t = 0.
struct MassProperties {
    double volume = 0;  ///< m³
    double mass = 0;    ///< kg
    Vec3d center;       ///< m
    Mat3 inertia;       ///< kg·m², about `center`
};
/// Exact for boxes, spheres, ellipsoids and cylinders (rotated or not); a mesh is integrated
/// over its signed distance grid at the grid's nodes (the solid the liquid sees).
MassProperties mass_properties(const Shape& s, double density);

/// What the scene says of a body (`motion` of type "rigid").
struct RigidBodySpec {
    double density = 0;                 ///< kg/m³
    Vec3d velocity;                     ///< m/s at t = 0
    Vec3d angular_velocity_degrees;     ///< degrees/s at t = 0, about the centre of mass
    bool fixed_axes[3] = {false, false, false};      ///< no translation along these world axes
    bool fixed_rotation[3] = {false, false, false};  ///< no rotation about these world axes
    double restitution = 0.0;           ///< of its contacts: 0 stops, 1 bounces back fully
    double friction = 0.5;              ///< Coulomb coefficient of its contacts
    MassProperties mass;                ///< from its shape (set_shape)
    /// Points on its surface (t = 0 placement) for the contacts between bodies: a mesh's SDF
    /// grid nodes inside with a neighbour outside (at most about 4000), or a few hundred spread
    /// over an analytic shape.
    std::vector<Vec3d> hull;
    /// Fills mass and hull from the obstacle's shape (and density).
    void set_shape(const Shape& shape);
};

/// Where a body is: centre of mass x, orientation q (from the scene's placement), velocity v
/// and angular velocity w (rad/s, world axes), at time t0. Between updates it moves on with v
/// and w (Motion::at).
struct RigidBodyState {
    double t0 = 0;
    Vec3d x;
    Quat q;
    Vec3d v, w;
    bool operator==(const RigidBodyState&) const = default;
};

RigidBodyState initial_state(const RigidBodySpec& spec);

/// The inverse of the generalised mass matrix restricted to the free directions, as two 3x3
/// blocks: linear (1/m on free axes, 0 on fixed ones) and angular ((E Iᵂ E)⁺ on the free
/// rotation axes, Iᵂ = R I Rᵀ the world inertia at orientation q).
struct InverseMass {
    Mat3 linear, angular;
};
InverseMass inverse_mass(const RigidBodySpec& spec, const Quat& q);

/// Zeroes the constrained components of v and w.
void constrain(const RigidBodySpec& spec, Vec3d& v, Vec3d& w);

/// The gyroscopic change of w over dt (torque-free Euler equations, explicit): Iᵂ ẇ = −w × Iᵂ w.
Vec3d gyroscopic_step(const RigidBodySpec& spec, const RigidBodyState& s, double dt);

/// The body's point farthest along `dir` (world), with the body at state s. `shape` is the
/// obstacle's shape as placed at t = 0 (the spec's mass.center is its centre of mass there).
Vec3d support_point(const Shape& shape, const RigidBodySpec& spec, const RigidBodyState& s, const Vec3d& dir);

/// Contacts: a body that reaches into a domain wall (the box [lo, hi]) is pushed back out and
/// gets the impulse that stops (restitution 0) or reverses its approach at the deepest point,
/// with Coulomb friction along the wall. Returns whether it touched.
bool collide_with_walls(const Shape& shape, const RigidBodySpec& spec, const Vec3d& lo, const Vec3d& hi,
                        RigidBodyState& s);

/// The body's signed distance (< 0 inside) at world point p, with the body at state s.
double body_sdf(const Shape& shape, const RigidBodySpec& spec, const RigidBodyState& s, const Vec3d& p);

/// What a body can hit besides the walls: another body (spec and state given; it is pushed too)
/// or an obstacle of infinite mass (spec null) moving with `velocity` at its surface.
struct ContactOther {
    const Shape* shape = nullptr;
    const RigidBodySpec* spec = nullptr;  ///< null: an obstacle that does not give way
    RigidBodyState* state = nullptr;      ///< the body's, or null
    /// An obstacle's: its SDF at a world point and its velocity there.
    double (*phi)(const void* ctx, const Vec3d& p) = nullptr;
    Vec3d (*velocity)(const void* ctx, const Vec3d& p) = nullptr;
    const void* ctx = nullptr;
};

/// A body against another solid: the deepest of its surface points inside the other (and, for
/// two bodies, of the other's inside it) is pushed out along the other's SDF gradient (the push
/// shared in inverse proportion to the masses), and the approach there is stopped (or reversed
/// by the restitution, the larger of the two) with Coulomb friction (the smaller). Returns
/// whether they touched.
bool collide_with(const Shape& shape, const RigidBodySpec& spec, RigidBodyState& s, const ContactOther& other);

/// An impulse P at world point p: v += P/m, w += I⁻¹ (p − x) × P (on the free directions).
void apply_impulse(const RigidBodySpec& spec, RigidBodyState& s, const Vec3d& p, const Vec3d& P);

}  // namespace flipsim
